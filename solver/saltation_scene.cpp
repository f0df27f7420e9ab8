#include "solver/saltation_scene.hpp"

#include <chrono>
#include <cmath>
#include <numbers>

#include "solver/air_model.hpp"
#include "solver/bed_scene.hpp"
#include "solver/errors.hpp"
#include "solver/saturation_fit.hpp"
#include "solver/scene_setup.hpp"
#include "solver/thresholds.hpp"

namespace saltus::solver {

namespace {

struct Series {
  std::vector<double> time, flux, flux_air, shear, height, cloud_velocity, airborne_mass;
};

}  // namespace

nlohmann::json run_saltation_scene(const JobConfig& c, RunContext& context) {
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
  Series series;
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

  // Fits (eq. 6) and thresholds (§7.4-7.6).
  const SaturationFit fit = fit_saturation(series.time, series.flux, series.cloud_velocity);
  const ImpactThreshold it =
      impact_threshold(series.time, series.shear, series.flux, fit.saturated_mass_flux);
  GrainInAir grain{d, c.material.density, c.wind.air_density, c.gravity};
  const FluidThresholds fluid = fluid_thresholds(grain, c.material.cohesion);
  // Mean speed of the saltating cloud over the saturated window (from the impact-threshold
  // window when valid, else the last half of the run).
  const std::size_t from = it.valid ? it.window_begin : series.time.size() / 2;
  double vp = 0.0;
  for (std::size_t k = from; k < series.cloud_velocity.size(); ++k) vp += series.cloud_velocity[k];
  vp = series.cloud_velocity.size() > from
           ? vp / static_cast<double>(series.cloud_velocity.size() - from)
           : 0.0;
  const double eta =
      fragmentation_number(bed.mean_grain_mass, bed.mean_bond_stiffness, vp, c.material.cohesion);

  const auto n = static_cast<std::int64_t>(p.size());
  nlohmann::json s = common_summary(total, dt, n, loop_seconds, eta);
  s["impact_threshold"] = it.impact_threshold;
  s["impact_threshold_valid"] = it.valid;
  s["fluid_threshold"] = {{"shao_lu", fluid.shao_lu}, {"clifton", fluid.clifton}};
  s["threshold_ratio"] = {{"shao_lu", threshold_ratio(it.impact_threshold, fluid.shao_lu)},
                          {"clifton", threshold_ratio(it.impact_threshold, fluid.clifton)}};
  s["saturated_mass_flux"] = fit.saturated_mass_flux;
  s["saturation_length"] = fit.saturation_length;
  s["saturation_length_scaled"] =
      scaled_saturation_length(fit.saturation_length, c.material.density, c.wind.air_density, d);
  s["fit"] = {{"x0", fit.offset},
              {"r_squared", fit.r_squared},
              {"points", fit.points},
              {"converged", fit.converged},
              {"failure_reason", fit.failure_reason},
              {"saturated_mass_flux_error", std::isfinite(fit.saturated_mass_flux_error)
                                                ? nlohmann::json(fit.saturated_mass_flux_error)
                                                : nlohmann::json(nullptr)},
              {"saturation_length_error", std::isfinite(fit.saturation_length_error)
                                              ? nlohmann::json(fit.saturation_length_error)
                                              : nlohmann::json(nullptr)}};
  s["cloud_velocity"] = vp;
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
