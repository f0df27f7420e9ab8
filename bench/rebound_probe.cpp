// Where the loose-bed rebound loses its horizontal speed (docs/validation-splash.md,
// "Loose-bed rebound against Beladjine et al. (2007)"): the splash scene's impacts, on the
// same settled bed and at the same impact points, with the impactor's contact impulses
// split by the grain it touches and by direction.
//
//   rebound_probe CONFIG.json [--impacts 12] [--out FILE]
//
// CONFIG is a splash job config (scene "splash"). Each impact runs twice from the same
// settled bed: once as the splash scene runs it ("mobile": every bed grain free), once with
// every bed grain held fixed ("frozen"), so the rebound off the same surface geometry is
// seen with and without the bed taking up momentum. The active set and multirate are off:
// every grain is integrated every step.
//
// Per step, the impactor's change of momentum less gravity is the sum of its contact
// impulses. While it touches one grain, that impulse is split along the centre-to-centre
// normal n (from the grain to the impactor) and across it; steps with several contacts go
// to a shared bucket. The impulses are reported in units of the impactor's incoming
// horizontal momentum m V_i cos(theta_i), so the x parts of normal, tangential and shared
// impulse, plus 1, give the horizontal restitution e_x = V_r,x / V_i,x.
//
// Prints one JSON document: the config's impact, then per mode the means and standard
// errors over the impacts of e, e_x, e_z, the rebound angle, the impulse parts, the number
// of grains the impactor touched, and the elevation of the first contact's normal.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "solver/config/job_config.hpp"
#include "solver/dem/dem_system.hpp"
#include "solver/scenes/bed_scene.hpp"
#include "solver/scenes/splash_scene.hpp"

using namespace saltus::solver;

namespace {

constexpr double kDegree = M_PI / 180.0;

struct ImpactProbe {
  bool rebounded = false;
  double e = 0, e_x = 0, e_z = 0, angle_deg = 0;
  double normal_x = 0, tangential_x = 0, shared_x = 0;  // impulse x parts / (m V_i cos th)
  double normal_z = 0, tangential_z = 0, shared_z = 0;  // impulse z parts / (m V_i sin th)
  double grains_touched = 0;
  double first_normal_elevation_deg = 0;  // of n at the first contact, from the horizontal
};

struct Stat {
  std::vector<double> v;
  nlohmann::json json() const {
    const double n = static_cast<double>(v.size());
    double m = 0, s = 0;
    for (double x : v) m += x;
    m /= n;
    for (double x : v) s += (x - m) * (x - m);
    return {{"mean", m}, {"stderr", v.size() > 1 ? std::sqrt(s / (n - 1) / n) : 0.0}};
  }
};

ImpactProbe run_impact(const DemSystem& settled, std::size_t impactor, const JobConfig& c,
                       const Vec3& target, double surface, double top, bool frozen) {
  DemSystem system = settled;
  auto& p = system.particles();
  if (frozen)
    for (std::size_t i = 0; i < p.size(); ++i)
      if (i != impactor) p.set_fixed(i, true);
  const double theta = c.impactor.angle_deg * kDegree, speed = c.impactor.speed;
  const double ri = 0.5 * c.impactor.diameter;
  const double mass = p.mass[impactor];
  p.set_fixed(impactor, false);
  p.position[impactor] = impactor_start(target, theta, c.impactor.diameter, top);
  p.velocity[impactor] = {speed * std::cos(theta), 0.0, -speed * std::sin(theta)};
  p.angular_velocity[impactor] = {0.0, 0.0, 0.0};
  system.invalidate_neighbors();
  system.refresh_forces();

  const PeriodicBox box{c.bed.length, c.bed.width};
  const double threshold = surface + c.material.diameter_mean;
  const double dt = system.time_step();
  const double px = mass * speed * std::cos(theta), pz = mass * speed * std::sin(theta);
  const auto max_steps = static_cast<std::int64_t>(std::ceil(c.numerics.duration / dt));
  const double slow = 0.05 * std::sqrt(c.gravity * c.material.diameter_mean);
  ImpactProbe r;
  std::set<std::size_t> touched;
  bool in_contact = false, ever = false;
  Vec3 liftoff{};
  for (std::int64_t s = 0; s < max_steps; ++s) {
    const Vec3 before = p.velocity[impactor];
    system.step();
    Vec3 impulse = (p.velocity[impactor] - before) * mass;
    impulse.z += mass * c.gravity * dt;
    std::vector<std::size_t> now;
    for (std::size_t j = 0; j < p.size(); ++j) {
      if (j == impactor) continue;
      const Vec3 d = box.separation(p.position[j], p.position[impactor]);
      const double reach = p.radius[j] + ri;
      if (d.x * d.x + d.y * d.y + d.z * d.z < reach * reach) now.push_back(j);
    }
    if (now.size() == 1) {
      Vec3 n = box.separation(p.position[now[0]], p.position[impactor]);
      n = n * (1.0 / norm(n));
      const double jn = impulse.x * n.x + impulse.y * n.y + impulse.z * n.z;
      r.normal_x += jn * n.x / px;
      r.normal_z += jn * n.z / pz;
      r.tangential_x += (impulse.x - jn * n.x) / px;
      r.tangential_z += (impulse.z - jn * n.z) / pz;
    } else if (now.size() > 1) {
      r.shared_x += impulse.x / px;
      r.shared_z += impulse.z / pz;
    }
    if (!now.empty() && !ever) {
      Vec3 n = box.separation(p.position[now[0]], p.position[impactor]);
      r.first_normal_elevation_deg = std::asin(n.z / norm(n)) / kDegree;
      ever = true;
    }
    for (auto j : now) touched.insert(j);
    const bool touching = !now.empty();
    if (in_contact && !touching) liftoff = p.velocity[impactor];
    in_contact = touching;
    // The splash scene's rebound: out of contact, bottom at h + <d> or above, having left its
    // last contact rising.
    if (ever && !touching && p.position[impactor].z - ri >= threshold && liftoff.z > 0.0) {
      r.rebounded = true;
      r.e = norm(liftoff) / speed;
      r.e_x = liftoff.x / (speed * std::cos(theta));
      r.e_z = liftoff.z / (speed * std::sin(theta));
      r.angle_deg = std::atan2(liftoff.z, std::hypot(liftoff.x, liftoff.y)) / kDegree;
      break;
    }
    if (ever && touching && norm(p.velocity[impactor]) < slow) break;  // at rest: no rebound
  }
  r.grains_touched = static_cast<double>(touched.size());
  return r;
}

nlohmann::json summarize(const std::vector<ImpactProbe>& impacts) {
  Stat e, ex, ez, angle, nx, tx, sx, nz, tz, sz, touched, elevation;
  int rebounds = 0;
  for (const auto& r : impacts) {
    touched.v.push_back(r.grains_touched);
    elevation.v.push_back(r.first_normal_elevation_deg);
    if (!r.rebounded) continue;
    ++rebounds;
    e.v.push_back(r.e), ex.v.push_back(r.e_x), ez.v.push_back(r.e_z);
    angle.v.push_back(r.angle_deg);
    nx.v.push_back(r.normal_x), tx.v.push_back(r.tangential_x), sx.v.push_back(r.shared_x);
    nz.v.push_back(r.normal_z), tz.v.push_back(r.tangential_z), sz.v.push_back(r.shared_z);
  }
  nlohmann::json out = {{"impacts", impacts.size()}, {"rebounds", rebounds},
                        {"grains_touched", touched.json()},
                        {"first_normal_elevation_deg", elevation.json()}};
  if (rebounds > 0)
    out.update({{"e", e.json()}, {"e_x", ex.json()}, {"e_z", ez.json()},
                {"rebound_angle_deg", angle.json()},
                {"impulse_x", {{"normal", nx.json()}, {"tangential", tx.json()}, {"shared", sx.json()}}},
                {"impulse_z", {{"normal", nz.json()}, {"tangential", tz.json()}, {"shared", sz.json()}}}});
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rebound_probe: the splash impactor's contact impulses, mobile and frozen bed"};
  std::string config_path, out_path;
  int impacts = 12;
  bool level = false;
  app.add_option("config", config_path, "splash job config (JSON)")->required()->check(CLI::ExistingFile);
  app.add_option("--impacts", impacts, "impact points")->check(CLI::Range(1, 10000));
  app.add_option("--out", out_path, "write the JSON here as well");
  app.add_flag("--level", level,
               "level the surface as a ruler would: every grain whose top is above h is lifted "
               "100 <d> clear of the bed and held fixed");
  CLI11_PARSE(app, argc, argv);

  std::ifstream in(config_path);
  JobConfig c = job_config_from_json(nlohmann::json::parse(in));
  if (c.scene != Scene::kSplash) {
    std::cerr << "rebound_probe: the config's scene must be splash\n";
    return 2;
  }
  c.numerics.active_set = false;
  c.numerics.multirate = false;
  SettledBed bed = build_settled_bed(c, c.numerics.threads > 0 ? c.numerics.threads : 1);
  DemSystem& settled = *bed.system;
  std::size_t levelled = 0;
  if (level) {
    // The ruler at h: a grain whose top is above it is taken away (moved up, rigidly, so
    // that the removed grains keep clear of one another, and fixed). The grains left rest on
    // the ones below them, so the bed needs no new settling.
    auto& p = settled.particles();
    for (std::size_t i = 0; i < p.size(); ++i)
      if (!p.is_fixed(i) && p.position[i].z + p.radius[i] > bed.height) {
        p.position[i].z += 100 * c.material.diameter_mean;
        p.velocity[i] = {0.0, 0.0, 0.0};
        p.set_fixed(i, true);
        ++levelled;
      }
  }
  const std::size_t impactor = settled.add_particle(
      {0.5 * c.bed.length, 0.5 * c.bed.width, bed.height + 40 * c.impactor.diameter},
      0.5 * c.impactor.diameter, c.material.density, kImpactor);
  settled.particles().set_fixed(impactor, true);
  settled.rebuild_neighbors();
  settled.refresh_forces();
  double top = bed.height;
  for (std::size_t i = 0; i < settled.particles().size(); ++i)
    if (i != impactor && settled.particles().position[i].z < bed.height + 50 * c.material.diameter_mean)
      top = std::max(top, settled.particles().position[i].z + settled.particles().radius[i]);

  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<ImpactProbe> mobile, frozen;
  for (int k = 0; k < impacts; ++k) {
    const Vec3 target{c.bed.length * uniform(rng), c.bed.width * uniform(rng), bed.height};
    mobile.push_back(run_impact(settled, impactor, c, target, bed.height, top, false));
    frozen.push_back(run_impact(settled, impactor, c, target, bed.height, top, true));
    std::fprintf(stderr, "impact %d: mobile e %.3f e_x %.3f e_z %.3f | frozen e %.3f e_x %.3f e_z %.3f\n",
                 k, mobile.back().e, mobile.back().e_x, mobile.back().e_z, frozen.back().e,
                 frozen.back().e_x, frozen.back().e_z);
  }
  const nlohmann::json out = {
      {"impact", {{"speed", c.impactor.speed}, {"angle_deg", c.impactor.angle_deg},
                  {"diameter", c.impactor.diameter}}},
      {"material", {{"diameter_mean", c.material.diameter_mean},
                    {"diameter_std", c.material.diameter_std},
                    {"restitution", c.material.restitution}, {"friction", c.material.friction}}},
      {"bed_porosity", bed.porosity},
      {"levelled", level},
      {"grains_removed_by_levelling", levelled},
      {"seed", c.seed},
      {"mobile", summarize(mobile)},
      {"frozen", summarize(frozen)}};
  std::cout << out.dump(1) << "\n";
  if (!out_path.empty()) std::ofstream(out_path) << out.dump(1) << "\n";
  return 0;
}
