#include "solver/scenes/splash_scene.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

#include "solver/scenes/bed_scene.hpp"
#include "solver/bed/bed_surface.hpp"
#include "solver/scenes/bed_wear.hpp"
#include "solver/core/checkpoint.hpp"
#include "solver/core/errors.hpp"
#include "solver/scenes/scene_setup.hpp"
#include "solver/fits/statistics.hpp"
#include "solver/fits/thresholds.hpp"

namespace saltus::solver {

namespace {

constexpr double kDegree = std::numbers::pi / 180.0;

struct GrainTrack {
  Vec3 liftoff_velocity;
  double liftoff_time = 0.0;
  double liftoff_height = 0.0;  // its bottom above h when it lost its last contact (m)
  bool in_contact = true;
  bool splashed = false;
};

class SplashRun {
 public:
  SplashRun(const JobConfig& c, RunContext& context, const SplashCriterion& criterion,
            std::uint64_t impact_stream, const BedWear& wear)
      : c_(c), context_(context), criterion_(criterion), impact_stream_(impact_stream),
        wear_(wear) {
    if (!(criterion.height > 0.0) || !std::isfinite(criterion.height))
      throw ConfigError(std::vector<FieldError>{{"/calibration/liftoff_height", "must be a finite number > 0"}});
  }

  nlohmann::json run() {
    const auto start = std::chrono::steady_clock::now();
    bed_ = build_worn_bed(
        c_, wear_, context_.threads, [&](double f) { report(0.2 * f, true); },
        context_.bed_cache);
    const double bed_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    DemSystem& settled = *bed_.system;
    impactor_ = settled.add_particle(
        {0.5 * c_.bed.length, 0.5 * c_.bed.width, bed_.height + 40 * c_.impactor.diameter},
        0.5 * c_.impactor.diameter, c_.material.density, kImpactor);
    settled.particles().set_fixed(impactor_, true);  // parked until its impact starts
    settled.rebuild_neighbors();
    settled.refresh_forces();
    if (c_.numerics.active_set) {
      // The settled bed sleeps; the impact wakes what it reaches (active_set.hpp).
      ActiveSetSettings active;
      active.enabled = true;
      settled.set_active_set(active);
      settled.sleep_resting_grains();
    }
    if (c_.numerics.multirate) settled.set_multirate(c_.numerics.multirate_max_ratio);
    grains_ = static_cast<std::int64_t>(settled.particles().size());
    surface_ = bed_.height;
    top_ = surface_;
    for (std::size_t i = 0; i < settled.particles().size(); ++i)
      if (i != impactor_)
        top_ = std::max(top_, settled.particles().position[i].z + settled.particles().radius[i]);
    threshold_ = surface_ + criterion_.height * c_.material.diameter_mean;

    if (context_.sink)
      context_.sink->begin(
          describe_run(c_, settled.particles(),
                       {c_.bed.length, c_.bed.width, surface_ + 60 * c_.material.diameter_mean},
                       settled.time_step()));

    std::mt19937_64 rng(impact_seed());
    std::vector<SplashImpactResult> results;
    // Checkpoints fall between realizations: the settled bed is rebuilt from the seed (it
    // is deterministic), finished impacts come back from the checkpoint, and the impact
    // points they drew are drawn again so the random stream continues where it was.
    if (context_.resume && context_.checkpoints) {
      if (auto state = context_.checkpoints->load()) {
        for (const auto& r : state->header.at("impacts")) results.push_back(impact_from_json(r));
        global_step_ = state->header.at("step").get<std::int64_t>();
        simulated_ = state->header.at("time").get<double>();
        total_steps_ = state->header.at("total_steps").get<std::int64_t>();
        const auto& h = state->header;
        awake_steps_ = h.value("awake_steps", 0.0);
        wake_events_ = h.value("wake_events", std::int64_t{0});
        rebuilds_ = h.value("neighbor_rebuilds", std::int64_t{0});
        reanchors_ = h.value("neighbor_reanchors", std::int64_t{0});
        flights_ = h.value("flights", std::int64_t{0});
        flight_steps_saved_ = h.value("flight_steps_saved", std::int64_t{0});
        for (std::size_t r = 0; r < results.size(); ++r) draw_impact_point(rng);
      }
    }
    for (int r = static_cast<int>(results.size()); r < c_.realizations; ++r) {
      DemSystem system = settled;  // the settled bed, again
      results.push_back(impact(system, r, rng));
      if (context_.sink) {
        context_.sink->bond_breaks(results.back().breaks);
        results.back().breaks.clear();  // the sink has them; the summary needs the counts
        context_.sink->splash(results.back().splashed, {results.back().rebound});
        context_.sink->flush();
      }
      if (context_.checkpoints && r + 1 < c_.realizations) save_checkpoint(results);
      report(0.2 + 0.8 * static_cast<double>(r + 1) / c_.realizations);
      if (context_.stop_requested && context_.stop_requested->load() && r + 1 < c_.realizations)
        throw RunStopped();
    }
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return summarize(results, wall, bed_seconds);
  }

 private:
  void report(double fraction, bool bed_phase = false) {
    if (context_.on_progress)
      context_.on_progress({fraction, simulated_, global_step_, bed_phase});
  }

  // The seed of the impact points: the job's for stream 0, else a splitmix64 scramble of
  // the stream into it (neighbouring streams give unrelated sequences).
  std::uint64_t impact_seed() const {
    const std::uint64_t base = c_.seed ^ 0x5a17u;
    if (impact_stream_ == 0) return base;
    std::uint64_t z = base + impact_stream_ * 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }

  Vec3 draw_impact_point(std::mt19937_64& rng) const {
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    const double x = c_.bed.length * uniform(rng);
    return {x, c_.bed.width * uniform(rng), surface_};
  }

  void save_checkpoint(const std::vector<SplashImpactResult>& results) const {
    SolverState state;
    nlohmann::json impacts = nlohmann::json::array();
    for (const auto& r : results) impacts.push_back(impact_to_json(r));
    state.header = {{"scene", "splash"},
                    {"step", global_step_},
                    {"time", simulated_},
                    {"total_steps", total_steps_},
                    {"awake_steps", awake_steps_},
                    {"wake_events", wake_events_},
                    {"neighbor_rebuilds", rebuilds_},
                    {"neighbor_reanchors", reanchors_},
                    {"flights", flights_},
                    {"flight_steps_saved", flight_steps_saved_},
                    {"splash_realizations", results.size()},
                    {"impacts", impacts},
                    {"config", to_json(c_)}};
    context_.checkpoints->save(state);
  }

  static nlohmann::json impact_to_json(const SplashImpactResult& r) {
    nlohmann::json grains = nlohmann::json::array();
    for (const auto& g : r.splashed) grains.push_back({g.diameter, g.speed, g.angle_deg, g.time});
    return {{"realization", r.realization},
            {"splashed", grains},
            {"rebound",
             {r.rebound.rebounded, r.rebound.speed, r.rebound.angle_deg,
              r.rebound.vertical_restitution, r.rebound.contact_height}},
            {"tension", r.bonds_broken_tension},
            {"shear", r.bonds_broken_shear},
            {"near", r.bonds_broken_near},
            {"broke_bond", r.splashed_broke_bond},
            {"duration", r.duration},
            {"steps", r.steps}};
  }

  static SplashImpactResult impact_from_json(const nlohmann::json& j) {
    SplashImpactResult r;
    r.realization = j.at("realization").get<int>();
    for (const auto& g : j.at("splashed"))
      r.splashed.push_back({r.realization, g[0].get<double>(), g[1].get<double>(),
                            g[2].get<double>(), g[3].get<double>()});
    const auto& b = j.at("rebound");
    r.rebound = {r.realization, b[0].get<bool>(), b[1].get<double>(), b[2].get<double>(),
                 b[3].get<double>(), b.size() > 4 ? b[4].get<double>() : 0.0};
    r.bonds_broken_tension = j.at("tension").get<std::int64_t>();
    r.bonds_broken_shear = j.at("shear").get<std::int64_t>();
    r.bonds_broken_near = j.value("near", std::int64_t{0});
    r.splashed_broke_bond = j.value("broke_bond", std::vector<std::uint8_t>{});
    r.splashed_broke_bond.resize(r.splashed.size(), 0);
    r.duration = j.at("duration").get<double>();
    r.steps = j.at("steps").get<std::int64_t>();
    return r;
  }

  SplashImpactResult impact(DemSystem& system, int realization, std::mt19937_64& rng) {
    auto& p = system.particles();
    const double theta = c_.impactor.angle_deg * kDegree, speed = c_.impactor.speed;
    const double ri = 0.5 * c_.impactor.diameter;
    // Aim at a random point of the surface, from clear of the highest grain on that line.
    const Vec3 target = draw_impact_point(rng);
    const Vec3 start = impactor_start(target, theta, c_.impactor.diameter, top_);
    p.set_fixed(impactor_, false);
    p.position[impactor_] = start;
    p.velocity[impactor_] = {speed * std::cos(theta), 0.0, -speed * std::sin(theta)};
    // Topspin about +y rolls it along +x (ω × (−R ẑ) = −R ω_y x̂ at its bottom).
    p.angular_velocity[impactor_] = {0.0, c_.impactor.spin_ratio * speed * std::cos(theta) / ri, 0.0};
    system.invalidate_neighbors();
    system.refresh_forces();
    system.take_bond_breaks();  // none before the impact starts
    system.record_bond_breaks(true);
    const BondCounts bonds_before = system.bonds();
    const std::int64_t rebuilds_before = system.neighbor_rebuilds(),
                       reanchors_before = system.neighbor_reanchors(),
                       flights_before = system.flights(), saved_before = system.flight_steps_saved();

    SplashImpactResult result;
    result.realization = realization;
    std::vector<GrainTrack> track(p.size());
    // Per splashed grain (the order of result.splashed): its id and when it rose to the line.
    std::vector<std::uint32_t> splashed_ids;
    std::vector<double> splashed_at;
    bool impactor_touched = false, impactor_resolved = false;
    double contact_height = 0.0;
    Vec3 impact_point = target;
    Vec3 impactor_liftoff;
    const double dt = system.time_step();
    const auto max_steps = static_cast<std::int64_t>(std::ceil(c_.numerics.duration / dt));
    const auto output_every =
        std::max<std::int64_t>(1, std::llround(c_.numerics.output_interval / dt));
    const auto snapshot_every =
        std::max<std::int64_t>(1, std::llround(c_.output.snapshot_interval / dt));
    // The end of the event is looked for every 0.1 ms of simulated time (a pass over the
    // grains, cheap next to 1,500 steps): the output interval is too coarse a clock for it.
    // A multirate flyer is then seen where its flight began; still air without wind only
    // takes energy from it, so its energy bound there is conservative.
    const auto quiet_every = std::max<std::int64_t>(1, std::llround(1e-4 / dt));
    const double slow = 0.05 * std::sqrt(c_.gravity * c_.material.diameter_mean);
    const double d_mean = c_.material.diameter_mean;
    // Frames of the first realization: its initial state, every snapshot interval, and its
    // final state.
    const bool frames = context_.sink && realization == 0 && c_.output.snapshots;
    std::int64_t last_frame = -1;
    if (frames) {
      context_.sink->frame(global_step_, simulated_, p, {});
      last_frame = global_step_;
    }
    std::int64_t s = 0;
    for (; s < max_steps; ++s) {
      system.step();
      ++global_step_;
      simulated_ += dt;
      const auto& contacts = system.contact_count();
      const double t = system.time();
      awake_steps_ += static_cast<double>(system.awake_count_cached());
      // Only moving grains change their track: the awake list (ascending) when the active
      // set keeps one, else every grain.
      const std::vector<std::uint32_t>* moving = system.moving_grains();
      const std::size_t tracked = moving ? moving->size() : p.size();
      for (std::size_t m = 0; m < tracked; ++m) {
        const std::size_t i = moving ? (*moving)[m] : m;
        if (p.flags[i] & (kFixed | kAsleep)) continue;  // a sleeping grain's track is unchanged
        const bool touching = contacts[i] > 0;
        GrainTrack& g = track[i];
        if (g.in_contact && !touching) {
          g.liftoff_velocity = p.velocity[i];
          g.liftoff_time = t;
          g.liftoff_height = p.position[i].z - p.radius[i] - surface_;
        }
        g.in_contact = touching;
        if (i == impactor_) continue;
        if (!g.splashed && !touching && p.position[i].z - p.radius[i] >= threshold_) {
          g.splashed = true;
          const Vec3& v = g.liftoff_velocity;
          result.splashed.push_back({realization, 2 * p.radius[i], norm(v),
                                     std::atan2(v.z, std::hypot(v.x, v.y)) / kDegree,
                                     g.liftoff_time, g.liftoff_height, v.x});
          splashed_ids.push_back(static_cast<std::uint32_t>(i));
          splashed_at.push_back(t);
        }
      }
      // The impactor: first contact, then the rebound or rest.
      const GrainTrack& it = track[impactor_];
      if (contacts[impactor_] > 0 && !impactor_touched) {
        impactor_touched = true;
        contact_height = p.position[impactor_].z - ri - surface_;
        impact_point = p.position[impactor_];
      }
      if (impactor_touched && !impactor_resolved) {
        // A rebound leaves its last contact rising. An impactor that clips a grain standing
        // above the line and flies on downward strikes the bed again: not yet a rebound.
        if (!it.in_contact && p.position[impactor_].z - ri >= threshold_ &&
            it.liftoff_velocity.z > 0.0) {
          impactor_liftoff = it.liftoff_velocity;
          result.rebound = {
              realization, true, norm(impactor_liftoff),
              std::atan2(impactor_liftoff.z, std::hypot(impactor_liftoff.x, impactor_liftoff.y)) /
                  kDegree,
              impactor_liftoff.z / (speed * std::sin(theta)), contact_height, it.liftoff_height,
              impactor_liftoff.x};
          impactor_resolved = true;
          // Park it far above the bed so that it cannot strike again through the periodic box.
          p.position[impactor_].z = surface_ + 50 * d_mean;
          p.set_fixed(impactor_, true);
          system.invalidate_neighbors();
        } else if (it.in_contact && norm(p.velocity[impactor_]) < slow) {
          result.rebound = {realization, false, 0.0, 0.0, 0.0, contact_height};
          impactor_resolved = true;
        }
      }
      const bool frame = frames && s > 0 && s % snapshot_every == 0;  // s = 0: the initial frame
      if (frame || s % output_every == 0) system.land_all_flyers();  // multirate
      if (frame) {
        context_.sink->frame(global_step_, simulated_, p, {});
        last_frame = global_step_;
      }
      if (s % output_every == 0) observe(system, result, bonds_before);
      if (s % quiet_every == 0 && impactor_resolved && quiet(system, track)) break;
    }
    if (frames && last_frame != global_step_) {
      system.land_all_flyers();  // the bonds and the result rows do not depend on it
      context_.sink->frame(global_step_, simulated_, p, {});
    }
    // Still moving at the end of numerics.duration (rolling on the bed, or not yet down):
    // no rebound, in this realization's own row.
    if (!impactor_resolved) result.rebound = {realization, false, 0.0, 0.0, 0.0, contact_height};
    result.steps = s;
    result.duration = static_cast<double>(s) * dt;
    const BondCounts after = system.bonds();
    result.bonds_broken_tension = after.broken_tension - bonds_before.broken_tension;
    result.bonds_broken_shear = after.broken_shear - bonds_before.broken_shear;
    record_breaks(system.take_bond_breaks(), impact_point, splashed_ids, splashed_at, result);
    system.record_bond_breaks(false);
    total_steps_ += s;
    wake_events_ += system.wake_events();
    rebuilds_ += system.neighbor_rebuilds() - rebuilds_before;
    reanchors_ += system.neighbor_reanchors() - reanchors_before;
    flights_ += system.flights() - flights_before;
    flight_steps_saved_ += system.flight_steps_saved() - saved_before;
    return result;
  }

  // The impact's broken bonds as rows, the count near the impact point, and which ejecta
  // lost a bond before they rose to the line.
  void record_breaks(const std::vector<BondBreakRecord>& breaks, const Vec3& impact_point,
                     const std::vector<std::uint32_t>& splashed_ids,
                     const std::vector<double>& splashed_at, SplashImpactResult& result) const {
    const double radius = kBondBreakRadius * c_.material.diameter_mean;
    const PeriodicBox box{c_.bed.length, c_.bed.width};
    result.splashed_broke_bond.assign(splashed_ids.size(), 0);
    for (const auto& b : breaks) {
      result.breaks.push_back({result.realization, b.first, b.second, b.position, b.time,
                               static_cast<std::uint8_t>(b.mode)});
      const Vec3 off = box.separation(impact_point, b.position);
      if (off.x * off.x + off.y * off.y <= radius * radius) ++result.bonds_broken_near;
      for (std::size_t k = 0; k < splashed_ids.size(); ++k)
        if ((b.first == splashed_ids[k] || b.second == splashed_ids[k]) && b.time <= splashed_at[k])
          result.splashed_broke_bond[k] = 1;
    }
  }

  // Nothing more can be splashed: no grain that is not yet splashed has the kinetic energy
  // to lift its bottom to h + <d> (1/2 |v|^2 < g (h + <d> - (z - R))). Slow flow and creep
  // inside the crater do not keep the event open; a grain can only be launched by a faster
  // neighbour, which this test sees.
  bool quiet(const DemSystem& system, const std::vector<GrainTrack>& track) const {
    const auto& p = system.particles();
    const double g = c_.gravity;
    const double slow2 = 0.01 * g * c_.material.diameter_mean;  // grains already above the line
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.is_fixed(i) || i == impactor_ || track[i].splashed) continue;
      const double climb = threshold_ - (p.position[i].z - p.radius[i]);
      const double energy = 0.5 * norm2(p.velocity[i]);
      if (climb > 0.0 ? energy >= g * climb : energy >= slow2) return false;
    }
    return true;
  }

  void observe(const DemSystem& system, const SplashImpactResult& result,
               const BondCounts& before) {
    if (!context_.sink) return;
    const auto& p = system.particles();
    const auto& contacts = system.contact_count();
    std::int64_t airborne = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (!p.is_fixed(i) && contacts[i] == 0 && p.position[i].z > surface_) ++airborne;
    const BondCounts b = system.bonds();
    ObservableRow row;
    row.step = global_step_;
    row.time = simulated_;
    row.values = {
        {"kinetic_energy", p.kinetic_energy()},
        {"airborne_count", static_cast<double>(airborne)},
        {"bonds_broken_tension", static_cast<double>(b.broken_tension - before.broken_tension)},
        {"bonds_broken_shear", static_cast<double>(b.broken_shear - before.broken_shear)},
        {"splashed_count", static_cast<double>(result.splashed.size())},
        {"realization", static_cast<double>(result.realization)}};
    context_.sink->observables(row);
  }

  nlohmann::json summarize(const std::vector<SplashImpactResult>& results, double wall,
                           double bed_seconds) const {
    const double vi = c_.impactor.speed;
    const double mean_mass = bed_.mean_grain_mass;
    const double impactor_mass = bed_.system->particles().mass[impactor_];
    const double froude =
        impact_froude_number(impactor_mass, vi, mean_mass, c_.material.diameter_mean, c_.gravity);
    std::vector<double> counts, per_froude, speed_ratio, restitution, ejecta_energy;
    std::int64_t rebounds = 0, tension = 0, shear = 0;
    for (const auto& r : results) {
      counts.push_back(static_cast<double>(r.splashed.size()));
      per_froude.push_back(static_cast<double>(r.splashed.size()) / froude);
      double energy = 0.0;
      for (const auto& g : r.splashed) {
        speed_ratio.push_back(g.speed / vi);
        energy += 0.5 * c_.material.density * std::numbers::pi / 6.0 * std::pow(g.diameter, 3) *
                  g.speed * g.speed;
      }
      ejecta_energy.push_back(energy);
      if (r.rebound.rebounded) {
        ++rebounds;
        restitution.push_back(r.rebound.speed / vi);
      }
      tension += r.bonds_broken_tension;
      shear += r.bonds_broken_shear;
    }
    auto stat = [](const std::vector<double>& v) {
      const MeanAndError m = mean_and_standard_error(v);
      return nlohmann::json{
          {"mean", v.empty() ? 0.0 : m.mean}, {"stderr", m.standard_error}, {"count", v.size()}};
    };
    const Histogram h = histogram(speed_ratio, uniform_edges(0.0, 1.0, 40));
    const double n = static_cast<double>(results.size());
    const double eta =
        fragmentation_number(mean_mass, bed_.mean_bond_stiffness, vi, c_.material.cohesion);
    nlohmann::json s =
        common_summary(total_steps_, bed_.system->time_step(), grains_, wall - bed_seconds, eta);
    s["splashed_count"] = stat(counts);
    s["splashed_per_froude"] = stat(per_froude);
    s["splash_speed_ratio"] = stat(speed_ratio);
    s["rebound_restitution"] = stat(restitution);
    s["rebound_probability"] = n > 0 ? static_cast<double>(rebounds) / n : 0.0;
    s["froude_number"] = froude;
    s["splash_speed_histogram"] = {{"edges", h.edges}, {"counts", h.counts}, {"above", h.above}};
    s["bonds_broken"] = {{"tension", n > 0 ? static_cast<double>(tension) / n : 0.0},
                         {"shear", n > 0 ? static_cast<double>(shear) / n : 0.0},
                         {"per", "impact"}};
    s["ejecta_kinetic_energy"] = stat(ejecta_energy);
    s["bond_break_correlation"] = bond_break_correlation(results, ejecta_energy, stat);
    s["realizations"] = results.size();
    s["bed"] = {{"porosity", bed_.porosity},
                {"height", bed_.height},
                {"coordination_number", bed_.coordination_number},
                {"bonds", bed_.bonds},
                {"bonds_broken_by_weight", bed_.bonds_broken_by_weight},
                {"seconds", bed_seconds},
                {"shared_by_realizations", true}};
    s["simulated_time"] = simulated_;
    s["active_set"] = {
        {"enabled", c_.numerics.active_set},
        {"awake_fraction",
         total_steps_ > 0 ? awake_steps_ / (static_cast<double>(total_steps_) * grains_) : 1.0},
        {"wake_events", wake_events_}};
    s["neighbor_list"] = {{"rebuilds", rebuilds_}, {"reanchored_grains", reanchors_}};
    s["multirate"] = {{"enabled", c_.numerics.multirate},
                      {"flights", flights_},
                      {"flight_steps_saved", flight_steps_saved_}};
    s["splash_criterion"] = splash_criterion_text(criterion_);
    add_bed_cache_summary(s, bed_);
    return s;
  }

  // P7's mechanism (docs/validation-splash.md): per impact, Spearman's rho of the bonds
  // broken near the impact point against N_s and against the ejecta's kinetic energy (its
  // two-sided p from z = rho sqrt(n - 1)); per ejectum, the speeds V_s/V_i of those that
  // lost a bond in the impact against those that did not.
  template <class Stat>
  nlohmann::json bond_break_correlation(const std::vector<SplashImpactResult>& results,
                                        const std::vector<double>& ejecta_energy,
                                        const Stat& stat) const {
    std::vector<double> near, counts;
    std::vector<double> with_bond, without_bond;
    for (const auto& r : results) {
      near.push_back(static_cast<double>(r.bonds_broken_near));
      counts.push_back(static_cast<double>(r.splashed.size()));
      for (std::size_t k = 0; k < r.splashed.size(); ++k) {
        const bool lost = k < r.splashed_broke_bond.size() && r.splashed_broke_bond[k];
        (lost ? with_bond : without_bond).push_back(r.splashed[k].speed / c_.impactor.speed);
      }
    }
    auto spearman = [&](const std::vector<double>& y) {
      const auto rho = spearman_rank_correlation(near, y);
      if (!rho) return nlohmann::json{{"rho", nullptr}, {"p", nullptr}, {"n", near.size()}};
      const double z = *rho * std::sqrt(static_cast<double>(near.size()) - 1.0);
      return nlohmann::json{
          {"rho", *rho}, {"p", std::erfc(std::abs(z) / std::sqrt(2.0))}, {"n", near.size()}};
    };
    auto ejecta = [&](const std::vector<double>& speeds) {
      const auto slow = std::count_if(speeds.begin(), speeds.end(), [](double v) { return v < 0.2; });
      return nlohmann::json{
          {"count", speeds.size()},
          {"speed_ratio", stat(speeds)},
          {"fraction_below_0_2", speeds.empty() ? nlohmann::json(nullptr)
                                                : nlohmann::json(static_cast<double>(slow) /
                                                                 static_cast<double>(speeds.size()))}};
    };
    return {{"radius", kBondBreakRadius * c_.material.diameter_mean},
            {"near_impact", stat(near)},
            {"spearman_near_vs_splashed_count", spearman(counts)},
            {"spearman_near_vs_ejecta_energy", spearman(ejecta_energy)},
            {"ejecta_that_lost_a_bond", ejecta(with_bond)},
            {"ejecta_that_lost_no_bond", ejecta(without_bond)}};
  }

  const JobConfig& c_;
  RunContext& context_;
  SplashCriterion criterion_;
  std::uint64_t impact_stream_ = 0;
  BedWear wear_;
  SettledBed bed_;
  std::size_t impactor_ = 0;
  std::int64_t grains_ = 0;
  double surface_ = 0.0, threshold_ = 0.0;
  double top_ = 0.0;  // highest grain top of the settled bed (m)
  std::int64_t global_step_ = 0, total_steps_ = 0;
  double simulated_ = 0.0;
  double awake_steps_ = 0.0;  // sum over steps of the grains that moved
  std::int64_t wake_events_ = 0;
  std::int64_t rebuilds_ = 0, reanchors_ = 0, flights_ = 0, flight_steps_saved_ = 0;
};

}  // namespace

nlohmann::json run_splash_scene(const JobConfig& config, RunContext& context) {
  return run_splash_scene(config, context, SplashCriterion{});
}

nlohmann::json run_splash_scene(const JobConfig& config, RunContext& context,
                                const SplashCriterion& criterion,
                                std::uint64_t impact_stream, const BedWear& wear) {
  SplashRun run(config, context, criterion, impact_stream, wear);
  return run.run();
}

Vec3 impactor_start(const Vec3& target, double angle_rad, double diameter, double top) {
  // Grains stand up to 2 <d> above h: start clear of the highest top, on the same line.
  const double ri = 0.5 * diameter;
  const double rise = std::max(diameter + ri, top + ri + 0.1 * ri - target.z);
  return {target.x - rise / std::tan(angle_rad), target.y, target.z + rise};
}

std::string splash_criterion_text(const SplashCriterion& criterion) {
  if (criterion.height == 1.0) return "bottom of the grain reaches h + <d>";
  std::ostringstream text;
  text << "bottom of the grain reaches h + " << criterion.height << " <d>";
  return text.str();
}

}  // namespace saltus::solver
