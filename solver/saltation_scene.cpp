#include "solver/saltation_scene.hpp"

#include <chrono>
#include <cmath>
#include <numbers>

#include "solver/air_model.hpp"
#include "solver/bed_scene.hpp"
#include "solver/errors.hpp"
#include "solver/saltation_summary.hpp"
#include "solver/scene_setup.hpp"
#include "solver/splash_function_saltation.hpp"
#include "solver/thresholds.hpp"

namespace saltus::solver {

nlohmann::json run_saltation_scene(const JobConfig& c, RunContext& context) {
  if (c.bed_model == BedModel::kSplashFunction) return run_splash_function_saltation(c, context);
  const auto start = std::chrono::steady_clock::now();
  SettledBed bed = build_settled_bed(
      c, context.threads,
      [&](double f) {
        if (context.on_progress) context.on_progress({0.1 * f, 0.0, 0});
      },
      context.bed_cache);
  DemSystem& dem = *bed.system;
  const double area = c.bed.length * c.bed.width;
  const double d = c.material.diameter_mean;

  // The trigger: one grain of the impactor config striking the bed at x = 0.
  const double theta = c.impactor.angle_deg * std::numbers::pi / 180.0;
  const std::size_t trigger =
      dem.add_particle({0.0, 0.5 * c.bed.width, bed.height + 1.5 * c.impactor.diameter},
                       0.5 * c.impactor.diameter, c.material.density, 0);
  dem.particles().velocity[trigger] = {c.impactor.speed * std::cos(theta), 0.0,
                                       -c.impactor.speed * std::sin(theta)};
  dem.rebuild_neighbors();
  dem.refresh_forces();

  AirModelOptions options;
  options.initial_bed_height = bed.height;
  options.threads = context.threads;
  AirModel air(c, c.bed.length, c.bed.width, c.seed, options);
  AirExternalForces air_forces(air, dem);
  dem.set_external_forces(&air_forces);

  // A fixed grid for the wind_profile observable: log-spaced from z0 to 0.1 m above the bed.
  std::vector<double> wind_z;
  const double z0 = d / 30.0;
  for (int k = 0; k < 60; ++k) wind_z.push_back(z0 * std::pow(0.1 / z0, k / 59.0));

  const auto& p = dem.particles();
  if (context.sink) {
    RunDescription desc = describe_run(c, p, {c.bed.length, c.bed.width, 0.1}, dem.time_step());
    desc.wind_z = wind_z;
    context.sink->begin(desc);
  }

  const double dt = dem.time_step();
  const auto total = static_cast<std::int64_t>(std::ceil(c.numerics.duration / dt));
  const auto output_every =
      std::max<std::int64_t>(1, std::llround(c.numerics.output_interval / dt));
  const auto snapshot_every =
      std::max<std::int64_t>(1, std::llround(c.output.snapshot_interval / dt));
  SaltationSeries series;
  std::vector<double> profile;
  const auto loop_start = std::chrono::steady_clock::now();
  for (std::int64_t s = 1; s <= total; ++s) {
    dem.step();
    if (context.sink && c.output.snapshots && s % snapshot_every == 0)
      context.sink->frame(s, dem.time(), p, {});
    if (s % output_every != 0 && s != total) continue;
    const auto& airborne = air_forces.airborne();
    double momentum = 0.0, momentum_air = 0.0, mass_air = 0.0;
    std::int64_t count_air = 0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.is_fixed(i)) continue;
      const double mv = p.mass[i] * p.velocity[i].x;
      momentum += mv;
      if (i < airborne.size() && airborne[i]) {
        momentum_air += mv;
        mass_air += p.mass[i];
        ++count_air;
      }
    }
    const double t = dem.time();
    series.time.push_back(t);
    series.flux.push_back(momentum / area);  // Q = sum m V_x / (L_x L_y)
    series.flux_air.push_back(momentum_air / area);
    series.shear.push_back(air.surface_shear_velocity());
    series.height.push_back(air.bed_height());
    series.cloud_velocity.push_back(mass_air > 0 ? momentum_air / mass_air : 0.0);
    series.airborne_mass.push_back(mass_air / area);
    if (context.sink) {
      const BondCounts b = dem.bonds();
      const MomentumBudget m = air.momentum();
      ObservableRow row;
      row.step = s;
      row.time = t;
      row.values = {{"kinetic_energy", p.kinetic_energy()},
                    {"airborne_count", static_cast<double>(count_air)},
                    {"bonds_broken_tension", static_cast<double>(b.broken_tension)},
                    {"bonds_broken_shear", static_cast<double>(b.broken_shear)},
                    {"mass_flux", series.flux.back()},
                    {"mass_flux_airborne", series.flux_air.back()},
                    {"surface_shear_velocity", series.shear.back()},
                    {"bed_height", series.height.back()},
                    {"cloud_velocity", series.cloud_velocity.back()},
                    {"airborne_mass", series.airborne_mass.back()},
                    {"air_momentum_loss", m.air_loss_per_area},
                    {"grain_momentum_gain", m.grain_gain_per_area}};
      air.sample_wind(wind_z, profile);
      row.wind_profile = profile;
      context.sink->observables(row);
      context.sink->flush();
    }
    if (context.on_progress)
      context.on_progress({0.1 + 0.9 * static_cast<double>(s) / static_cast<double>(total), t, s});
    if (context.stop_requested && context.stop_requested->load()) throw RunStopped();
  }
  const double loop_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - loop_start).count();

  // Fits (eq. 6) and thresholds (§7.4-7.6), shared with the splash-function bed.
  const SaltationFitSummary fitted = saltation_fit_summary(series, c);
  const double eta = fragmentation_number(bed.mean_grain_mass, bed.mean_bond_stiffness,
                                          fitted.cloud_velocity, c.material.cohesion);

  const auto n = static_cast<std::int64_t>(p.size());
  nlohmann::json s = common_summary(total, dt, n, loop_seconds, eta);
  s.update(fitted.keys);
  s["bed_model"] = "dem";
  const MomentumBudget m = air.momentum();
  s["momentum_budget"] = {{"air_loss_per_area", m.air_loss_per_area},
                          {"grain_gain_per_area", m.grain_gain_per_area}};
  s["simulated_time"] = dem.time();
  s["bed"] = {{"porosity", bed.porosity}, {"height", bed.height}, {"bonds", bed.bonds}};
  s["wall_seconds_bed"] = std::chrono::duration<double>(loop_start - start).count();
  add_bed_cache_summary(s, bed);
  return s;
}

}  // namespace saltus::solver
