#include "solver/scenes/saltation_summary.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>

#include "solver/fits/saturation_fit.hpp"
#include "solver/fits/thresholds.hpp"

namespace saltus::solver {

namespace {

nlohmann::json finite_or_null(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}

double mean_from(const std::vector<double>& v, std::size_t from) {
  if (v.size() <= from) return 0.0;
  double sum = 0.0;
  for (std::size_t k = from; k < v.size(); ++k) sum += v[k];
  return sum / static_cast<double>(v.size() - from);
}

}  // namespace

void AirborneProfile::add(double bottom_d, double mass_kg, double velocity_x) {
  std::size_t band = 0;
  while (band + 1 < kBands && bottom_d >= kEdges[band + 1]) ++band;
  mass[band] += mass_kg;
  momentum[band] += mass_kg * velocity_x;
}

namespace {

SaltationFitSummary fit_summary(const SaltationSeries& series, const JobConfig& c) {
  const double d = c.material.diameter_mean;
  const SaturationFit fit = fit_saturation(series.time, series.flux, series.cloud_velocity);
  const ImpactThreshold it =
      impact_threshold(series.time, series.shear, series.flux, fit.saturated_mass_flux);
  GrainInAir grain{d, c.material.density, c.wind.air_density, c.gravity};
  const FluidThresholds fluid = fluid_thresholds(grain, c.material.cohesion);
  const std::size_t from = it.valid ? it.window_begin : series.time.size() / 2;
  const double vp = mean_from(series.cloud_velocity, from);

  SaltationFitSummary out;
  out.cloud_velocity = vp;
  out.saturated = it.valid;
  out.saturated_from = it.window_begin;
  nlohmann::json& s = out.keys;
  // u_tau,it exists only over a saturated window (docs/model.md §7.5): without one the
  // threshold and its ratios are null and impact_threshold_reason says why.
  s["impact_threshold"] = it.valid ? nlohmann::json(it.impact_threshold) : nlohmann::json(nullptr);
  s["impact_threshold_valid"] = it.valid;
  s["impact_threshold_reason"] =
      it.valid ? nlohmann::json(nullptr) : nlohmann::json(it.failure_reason);
  s["fluid_threshold"] = {{"shao_lu", fluid.shao_lu}, {"clifton", fluid.clifton}};
  const auto ratio = [&](double fluid_threshold) {
    return it.valid ? nlohmann::json(threshold_ratio(it.impact_threshold, fluid_threshold))
                    : nlohmann::json(nullptr);
  };
  s["threshold_ratio"] = {{"shao_lu", ratio(fluid.shao_lu)}, {"clifton", ratio(fluid.clifton)}};
  // Q_s and L_s are the fit's only when it converged; otherwise they are null at the top
  // level and fit.failure_reason says why (the unconverged estimates stay in fit).
  const auto converged_or_null = [&](double x) {
    return fit.converged ? finite_or_null(x) : nlohmann::json(nullptr);
  };
  s["saturated_mass_flux"] = converged_or_null(fit.saturated_mass_flux);
  s["saturation_length"] = converged_or_null(fit.saturation_length);
  s["saturation_length_scaled"] = converged_or_null(
      scaled_saturation_length(fit.saturation_length, c.material.density, c.wind.air_density, d));
  s["fit"] = {{"saturated_mass_flux", finite_or_null(fit.saturated_mass_flux)},
              {"saturation_length", finite_or_null(fit.saturation_length)},
              {"x0", fit.offset},
              {"r_squared", fit.r_squared},
              {"points", fit.points},
              {"converged", fit.converged},
              {"failure_reason", fit.failure_reason},
              {"saturated_mass_flux_error", finite_or_null(fit.saturated_mass_flux_error)},
              {"saturation_length_error", finite_or_null(fit.saturation_length_error)}};
  s["cloud_velocity"] = vp;
  // Eq. (6) again with X from every airborne grain's mean velocity (the low hops below
  // h + <d> included), the broader definition of V_p, for comparison (docs/model.md §7).
  if (series.airborne_velocity.size() == series.time.size()) {
    const SaturationFit airborne =
        fit_saturation(series.time, series.flux, series.airborne_velocity);
    s["fit"]["airborne_cloud"] = {
        {"cloud_velocity", mean_from(series.airborne_velocity, from)},
        {"saturated_mass_flux", airborne.saturated_mass_flux},
        {"saturation_length", airborne.saturation_length},
        {"x0", airborne.offset},
        {"converged", airborne.converged}};
  }
  // The samples of impact_window's window: from its first time on.
  const std::size_t first = static_cast<std::size_t>(
      std::lower_bound(series.time.begin(), series.time.end(), impact_window(series, out).from) -
      series.time.begin());
  if (series.profile.size() == series.time.size() && series.area > 0.0 &&
      series.profile.size() > first) {
    std::array<double, AirborneProfile::kBands> mass{}, momentum{};
    for (std::size_t k = first; k < series.profile.size(); ++k)
      for (std::size_t b = 0; b < AirborneProfile::kBands; ++b) {
        mass[b] += series.profile[k].mass[b];
        momentum[b] += series.profile[k].momentum[b];
      }
    const double rows = static_cast<double>(series.profile.size() - first);
    nlohmann::json edges = nlohmann::json::array(), per_area = nlohmann::json::array(),
                   flux = nlohmann::json::array(), velocity = nlohmann::json::array();
    for (const double e : AirborneProfile::kEdges) edges.push_back(finite_or_null(e));
    for (std::size_t b = 0; b < AirborneProfile::kBands; ++b) {
      per_area.push_back(mass[b] / rows / series.area);
      flux.push_back(momentum[b] / rows / series.area);
      velocity.push_back(mass[b] > 0.0 ? nlohmann::json(momentum[b] / mass[b]) : nlohmann::json(nullptr));
    }
    s["airborne_profile"] = {{"bottom_height_edges_d", edges},
                             {"mass_per_area", per_area},
                             {"mass_flux", flux},
                             {"velocity", velocity}};
  }
  return out;
}

// The first `count` rows of a series.
SaltationSeries head_of(const SaltationSeries& series, std::size_t count) {
  SaltationSeries out;
  const auto cut = [count](const auto& column) {
    using Column = std::decay_t<decltype(column)>;
    return column.size() > count ? Column(column.begin(), column.begin() + static_cast<std::ptrdiff_t>(count))
                                 : column;
  };
  out.time = cut(series.time);
  out.flux = cut(series.flux);
  out.flux_air = cut(series.flux_air);
  out.shear = cut(series.shear);
  out.height = cut(series.height);
  out.cloud_velocity = cut(series.cloud_velocity);
  out.airborne_velocity = cut(series.airborne_velocity);
  out.airborne_mass = cut(series.airborne_mass);
  out.shear_velocity = cut(series.shear_velocity);
  out.profile = cut(series.profile);
  out.area = series.area;
  return out;
}

// The summary's wind_schedule key (saltation_summary.hpp): the knots, the fit window and the
// lowest sustained u* of a schedule that lowers u* after it.
nlohmann::json schedule_summary(const SaltationSeries& series, const JobConfig& c,
                                const SaltationFitSummary& head, double fit_end) {
  const WindConfig& wind = c.wind;
  nlohmann::json knots = nlohmann::json::array();
  for (const WindKnot& k : wind.schedule)
    knots.push_back({{"time", k.time}, {"shear_velocity", k.shear_velocity}});
  nlohmann::json out = {{"knots", knots},
                        {"constant_until", finite_or_null(constant_shear_until(wind))},
                        {"fit_window_end", finite_or_null(fit_end)}};
  const auto u_at = [&](std::size_t k) {
    return k < series.shear_velocity.size() ? series.shear_velocity[k]
                                            : shear_velocity_at(wind, series.time[k]);
  };
  // Where u* first falls: the first knot after which it decreases.
  double ramp_start = std::numeric_limits<double>::infinity();
  double ramp_rate = 0.0;
  for (std::size_t j = 0; j + 1 < wind.schedule.size(); ++j) {
    const WindKnot& a = wind.schedule[j];
    const WindKnot& b = wind.schedule[j + 1];
    if (b.shear_velocity < a.shear_velocity) {
      ramp_start = a.time;
      ramp_rate = (a.shear_velocity - b.shear_velocity) / (b.time - a.time);
      break;
    }
  }
  nlohmann::json sustained = {{"flux_fraction", kSustainedFluxFraction}};
  const bool lowers = std::isfinite(ramp_start) && !series.time.empty() &&
                      series.time.back() > ramp_start;
  const nlohmann::json& keys = head.keys;
  const bool fitted = keys.contains("saturated_mass_flux") && keys["saturated_mass_flux"].is_number() &&
                      keys["saturation_length"].is_number() && head.cloud_velocity > 0.0;
  if (!lowers) {
    sustained["reason"] = "the schedule does not lower u* within the run";
  } else if (!fitted) {
    sustained["reason"] =
        "no converged eq. (6) fit over the constant part before the ramp: no Q_s to compare the "
        "flux with (lengthen the constant part until the run saturates)";
  } else {
    const double q_s = keys["saturated_mass_flux"].get<double>();
    const double l_s = keys["saturation_length"].get<double>();
    const double t_s = l_s / head.cloud_velocity;
    const double interval = c.numerics.output_interval;
    const double averaging = std::max(t_s, 10.0 * interval);
    // Centred means of Q over [t − T/2, t + T/2] at every row (prefix sums): a trailing
    // mean would add a lag of its own to the flux's.
    const std::size_t n = series.time.size();
    std::vector<double> prefix(n + 1, 0.0);
    for (std::size_t k = 0; k < n; ++k) prefix[k + 1] = prefix[k] + series.flux[k];
    std::vector<double> centred(n, 0.0);
    std::size_t lo = 0, hi = 0;
    for (std::size_t k = 0; k < n; ++k) {
      while (series.time[k] - series.time[lo] > 0.5 * averaging) ++lo;
      while (hi < n && series.time[hi] - series.time[k] <= 0.5 * averaging) ++hi;
      centred[k] = (prefix[hi] - prefix[lo]) / static_cast<double>(hi - lo);
    }
    const auto lowest_for = [&](double fraction) {
      nlohmann::json r = {{"flux_fraction", fraction}};
      std::size_t last = n;
      bool ceased = false;
      for (std::size_t k = 0; k < n; ++k) {
        if (series.time[k] < ramp_start) continue;
        if (centred[k] >= fraction * q_s)
          last = k;
        else
          ceased = true;
      }
      // Ceased: the centred mean fell below f Q_s after the last sustained row and stayed.
      ceased = ceased && last + 1 < n;
      if (last == n) {
        r["lowest_shear_velocity"] = nullptr;
        r["time"] = nullptr;
        r["ceased"] = true;
        r["reason"] = "the flux was below the fraction from the start of the ramp";
        return r;
      }
      r["lowest_shear_velocity"] = u_at(last);
      r["time"] = series.time[last];
      r["ceased"] = ceased;
      if (!ceased)
        r["reason"] =
            "transport outlived the run: the lowest u* reached is an upper bound of the value";
      return r;
    };
    sustained = lowest_for(kSustainedFluxFraction);
    nlohmann::json others = nlohmann::json::array();
    for (double f : kSustainedFluxFractions) others.push_back(lowest_for(f));
    sustained["by_fraction"] = others;
    sustained["reference_flux"] = q_s;
    sustained["saturation_time"] = t_s;
    sustained["averaging_time"] = averaging;
    sustained["ramp_start"] = ramp_start;
    sustained["ramp_rate"] = ramp_rate;
    sustained["lag_bound"] = ramp_rate * t_s;
    GrainInAir grain{c.material.diameter_mean, c.material.density, c.wind.air_density, c.gravity};
    const FluidThresholds fluid = fluid_thresholds(grain, c.material.cohesion);
    if (sustained["lowest_shear_velocity"].is_number()) {
      const double u = sustained["lowest_shear_velocity"].get<double>();
      sustained["fluid_threshold_ratio"] = {{"shao_lu", u / fluid.shao_lu},
                                            {"clifton", u / fluid.clifton}};
    }
  }
  out["lowest_sustained"] = sustained;
  return out;
}

}  // namespace

SaltationFitSummary saltation_fit_summary(const SaltationSeries& series, const JobConfig& c) {
  if (c.wind.schedule.empty()) return fit_summary(series, c);
  // Eq. (6) and u_tau,it over the first constant-u* part only.
  const double until = constant_shear_until(c.wind);
  const std::size_t count = static_cast<std::size_t>(
      std::upper_bound(series.time.begin(), series.time.end(), until) - series.time.begin());
  const bool whole = count >= series.time.size();
  SaltationFitSummary out = whole ? fit_summary(series, c) : fit_summary(head_of(series, count), c);
  const double fit_end = count > 0 ? series.time[count - 1] : 0.0;
  if (!whole) out.fitted_until = fit_end;
  out.keys["wind_schedule"] = schedule_summary(series, c, out, fit_end);
  return out;
}

ImpactWindow impact_window(const SaltationSeries& series, const SaltationFitSummary& fitted) {
  ImpactWindow window;
  window.to = fitted.fitted_until;
  if (series.time.empty()) return window;
  if (fitted.saturated && fitted.saturated_from < series.time.size())
    window.from = series.time[fitted.saturated_from];
  else
    window.from =
        0.5 * (std::isfinite(fitted.fitted_until) ? fitted.fitted_until : series.time.back());
  return window;
}

nlohmann::json impact_statistics_summary(const ImpactStatistics& impacts,
                                         const SaltationSeries& series,
                                         const SaltationFitSummary& fitted, double area) {
  const ImpactWindow window = impact_window(series, fitted);
  nlohmann::json out = impacts.summary(window.from, area, window.to);
  if (std::isfinite(window.to)) out["window"]["fit_window_end"] = window.to;
  return out;
}

}  // namespace saltus::solver
