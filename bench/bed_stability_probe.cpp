// Does a settled cohesive bed stand under its own weight? (docs/validation-splash.md,
// "Weak beds and their own weight".)
//
//   bed_stability_probe CONFIG.json [--time 0.02] [--freeze-rotation]
//
// CONFIG is a splash or saltation job config with a DEM bed. The probe builds its settled
// bed as the scenes do (bed_scene.cpp), reports the loads its bonds carry at the start
// (elastic normal force, tension negative, and the elastic shear force), then runs it with
// no impact, no wind, the active set and multirate off (every grain integrated every step)
// for --time seconds and reports the bonds that broke, when, and the loads again.
// --freeze-rotation holds every grain's spin at zero during that run, as the settling does.
//
// Prints one JSON document (bench/results/bed_stability.json holds the runs behind
// docs/validation-splash.md).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "solver/config/job_config.hpp"
#include "solver/dem/dem_system.hpp"
#include "solver/scenes/bed_scene.hpp"

using namespace saltus::solver;

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, q * (v.size() - 1) + 0.5))];
}

// The elastic loads of every intact bond: the largest of tension and shear, per bond.
nlohmann::json bond_loads(DemSystem& system, double cohesion) {
  system.refresh_forces();
  const NeighborList& list = system.neighbors();
  const Particles& p = system.particles();
  std::vector<double> tension, shear, load;
  for (std::size_t k = 0; k < list.size(); ++k) {
    if (!(list.state[k].flags & kBonded)) continue;
    const std::uint32_t i = list.first[k], j = list.second[k];
    const Vec3 d = p.position[j] + list.shift[k] - p.position[i];
    const double overlap = p.radius[i] + p.radius[j] - norm(d);
    const double fn = list.stiffness[k] * overlap;  // < 0: the bond is in tension
    const double fs = norm(list.state[k].shear_force);
    tension.push_back(std::max(0.0, -fn));
    shear.push_back(fs);
    load.push_back(std::max(-fn, fs));
  }
  auto over = [&](double f) {
    return static_cast<double>(std::count_if(load.begin(), load.end(),
                                             [&](double x) { return x >= f; })) /
           std::max<std::size_t>(1, load.size());
  };
  nlohmann::json share = nlohmann::json::object();
  for (const char* f : {"1e-8", "1e-7", "1e-6", "1e-5", "1e-4", "1e-3"}) share[f] = over(std::stod(f));
  return {{"bonds", load.size()},
          {"tension_N", {{"median", percentile(tension, 0.5)}, {"p99", percentile(tension, 0.99)},
                         {"max", percentile(tension, 1.0)}}},
          {"shear_N", {{"median", percentile(shear, 0.5)}, {"p99", percentile(shear, 0.99)},
                       {"max", percentile(shear, 1.0)}}},
          {"share_loaded_beyond_N", share},
          {"share_beyond_cohesion", over(cohesion)}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"the loads of a settled bed's bonds, and whether it stands under its own weight"};
  std::string config_path;
  double time = 0.02;
  bool freeze = false;
  app.add_option("config", config_path, "job config (JSON)")->required();
  app.add_option("--time", time, "seconds to run the bed without impact")->check(CLI::PositiveNumber);
  app.add_flag("--freeze-rotation", freeze, "hold every grain's spin at zero during the run");
  CLI11_PARSE(app, argc, argv);
  spdlog::set_default_logger(spdlog::stderr_color_mt("stderr"));  // stdout holds the JSON

  std::ifstream in(config_path);
  if (!in) {
    std::cerr << "cannot read " << config_path << "\n";
    return 2;
  }
  JobConfig c = job_config_from_json(nlohmann::json::parse(in));
  SettledBed bed = build_settled_bed(c, c.numerics.threads > 0 ? c.numerics.threads : 1);
  DemSystem& system = *bed.system;
  const double weight = bed.mean_grain_mass * c.gravity;
  nlohmann::json out = {{"config", nlohmann::json::parse(std::ifstream(config_path))},
                        {"cohesion_N", c.material.cohesion},
                        {"grain_weight_N", weight},
                        {"porosity", bed.porosity},
                        {"bonds_broken_by_weight", bed.bonds_broken_by_weight},
                        {"mean_bond_stiffness_N_per_m", bed.mean_bond_stiffness},
                        {"coordination_number", bed.coordination_number},
                        {"freeze_rotation", freeze},
                        {"time_s", time},
                        {"start", bond_loads(system, c.material.cohesion)}};

  system.set_freeze_rotation(freeze);
  system.record_bond_breaks(true);
  system.take_bond_breaks();
  const auto steps = static_cast<std::int64_t>(std::ceil(time / system.time_step()));
  system.run(steps);
  const auto breaks = system.take_bond_breaks();
  std::vector<double> times;
  for (const auto& b : breaks) times.push_back(b.time);
  std::sort(times.begin(), times.end());
  out["broken"] = {{"count", breaks.size()},
                   {"share", static_cast<double>(breaks.size()) /
                                 std::max<double>(1.0, out["start"]["bonds"].get<double>())},
                   {"first_s", times.empty() ? nlohmann::json() : nlohmann::json(times.front())},
                   {"median_s", times.empty() ? nlohmann::json() : nlohmann::json(percentile(times, 0.5))}};
  out["end"] = bond_loads(system, c.material.cohesion);
  std::cout << out.dump(1) << "\n";
  return 0;
}
