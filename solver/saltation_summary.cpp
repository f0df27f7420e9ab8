#include "solver/saltation_summary.hpp"

#include <cmath>

#include "solver/saturation_fit.hpp"
#include "solver/thresholds.hpp"

namespace saltus::solver {

namespace {

nlohmann::json finite_or_null(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}

}  // namespace

SaltationFitSummary saltation_fit_summary(const SaltationSeries& series, const JobConfig& c) {
  const double d = c.material.diameter_mean;
  const SaturationFit fit = fit_saturation(series.time, series.flux, series.cloud_velocity);
  const ImpactThreshold it =
      impact_threshold(series.time, series.shear, series.flux, fit.saturated_mass_flux);
  GrainInAir grain{d, c.material.density, c.wind.air_density, c.gravity};
  const FluidThresholds fluid = fluid_thresholds(grain, c.material.cohesion);
  const std::size_t from = it.valid ? it.window_begin : series.time.size() / 2;
  double vp = 0.0;
  for (std::size_t k = from; k < series.cloud_velocity.size(); ++k) vp += series.cloud_velocity[k];
  vp = series.cloud_velocity.size() > from
           ? vp / static_cast<double>(series.cloud_velocity.size() - from)
           : 0.0;

  SaltationFitSummary out;
  out.cloud_velocity = vp;
  out.saturated = it.valid;
  out.saturated_from = it.window_begin;
  nlohmann::json& s = out.keys;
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
              {"saturated_mass_flux_error", finite_or_null(fit.saturated_mass_flux_error)},
              {"saturation_length_error", finite_or_null(fit.saturation_length_error)}};
  s["cloud_velocity"] = vp;
  return out;
}

double impact_window_start(const SaltationSeries& series, const SaltationFitSummary& fitted) {
  if (series.time.empty()) return 0.0;
  if (fitted.saturated && fitted.saturated_from < series.time.size())
    return series.time[fitted.saturated_from];
  return 0.5 * series.time.back();
}

}  // namespace saltus::solver
