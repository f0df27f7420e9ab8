// The fitted part of a saltation summary, computed from the observable series that both bed
// models of the saltation scene record (saltation_scene.cpp with the DEM bed,
// splash_function_saltation.cpp with the splash-function bed), so that the two report the
// same quantities the same way (docs/model.md §7):
//  * eq. (6) fitted to Q(X), X = ∫ V_p dt: saturated_mass_flux (Q_s), saturation_length
//    (L_s), saturation_length_scaled, fit {x0, r_squared, points, converged, ...};
//  * impact_threshold (u_tau,it, mean u_tau,0 over the saturated window) and its validity;
//  * the Shao & Lu and Clifton fluid thresholds of the job's grain and cohesion, and the
//    ratios u_tau,it / u*_ft;
//  * cloud_velocity: mean V_p over the saturated window (the last half of the run when the
//    window is not valid), which the caller turns into η_f. V_p is the saltation cloud's
//    (SaltationSeries::cloud_velocity); fit.airborne_cloud repeats the fit with every
//    airborne grain's mean velocity (airborne_velocity), the broader definition of V_p;
//  * airborne_profile: where the airborne grains fly, over the same window: mass per area,
//    streamwise flux and mean streamwise velocity per band of the grain's bottom height
//    above h (AirborneProfile::kEdges, in <d>). Both bed models count a grain airborne by
//    their own rule (no contact and bottom above h; the splash function: every grain it
//    launched), so the profile shows, for instance, the low hops below h + <d>.
//  * with a wind.schedule, everything above, and the impact statistics, come from the run's
//    first constant-u* part only (constant_shear_until, wind_profile.hpp): eq. (6) describes
//    the approach to saturation at one u*. The key wind_schedule adds the knots, that
//    window, and, when the schedule later lowers u*, the lowest u* that sustained transport
//    (docs/model.md, "The wind schedule"):
//      sustained at t  ⇔  the mean Q over the centred window [t − T/2, t + T/2] is at
//                         least f Q_s,  T = max(L_s / V_p, 10 output intervals),
//      lowest sustained u* = u*(t_last), t_last the last sustained time after u* first
//      falls; f = kSustainedFluxFraction, and the same for the fractions of
//      kSustainedFluxFractions to show how much the choice matters. The flux lags u* by
//      about the saturation time T_s = L_s / V_p, so a ramp of rate r puts the value up to
//      r T_s (lag_bound) below the steady one.
// Pure function; no I/O.
#pragma once

#include <array>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/config/job_config.hpp"
#include "solver/splash/impact_statistics.hpp"

namespace saltus::solver {

// One output row's airborne grains by the height of their bottom above h.
struct AirborneProfile {
  static constexpr std::array<double, 10> kEdges = {
      0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, std::numeric_limits<double>::infinity()};
  static constexpr std::size_t kBands = kEdges.size() - 1;
  std::array<double, kBands> mass{};      // kg (sums; per area in the summary)
  std::array<double, kBands> momentum{};  // kg m/s, streamwise
  // A grain whose bottom is `bottom_d` <d> above h (below h counts in the first band).
  void add(double bottom_d, double mass_kg, double velocity_x);
};

// One entry per output time.
struct SaltationSeries {
  std::vector<double> time;            // s
  std::vector<double> flux;            // Q, all moving grains (kg m^-1 s^-1)
  std::vector<double> flux_air;        // Q of airborne grains only
  std::vector<double> shear;           // u_tau,0 (m/s)
  std::vector<double> height;          // h (m)
  // V_p (m/s): the mass-weighted mean V_x of the saltation cloud, the saltating grains (those
  // whose flight lifted their bottom to h + <d>, as impact_statistics.hpp counts them).
  std::vector<double> cloud_velocity;
  // The same over every airborne grain (the bed model's own rule, as airborne_mass): the
  // broader V_p, which also counts the low hops below h + <d> (docs/model.md §7).
  std::vector<double> airborne_velocity;
  std::vector<double> airborne_mass;   // kg/m²
  // u* of the row's wind window (m/s): wind.shear_velocity, or wind.schedule's u*(t). May
  // be empty (a series of a checkpoint from before it): then u* is the config's at each time.
  std::vector<double> shear_velocity;
  std::vector<AirborneProfile> profile;  // may be empty: no airborne_profile key
  double area = 0.0;                     // L_x L_y (m²), for the profile
};

// The fraction f of Q_s below which transport counts as no longer sustained, and the
// fractions the summary also reports for its sensitivity.
inline constexpr double kSustainedFluxFraction = 0.05;
inline constexpr std::array<double, 3> kSustainedFluxFractions = {0.01, 0.05, 0.2};

struct SaltationFitSummary {
  nlohmann::json keys;          // the summary keys listed in the header
  double cloud_velocity = 0.0;  // the summary's cloud_velocity (m/s)
  bool saturated = false;       // the impact-threshold (saturated) window is valid
  std::size_t saturated_from = 0;  // index of its first sample
  // The last output time of the rows the fits used (s): with a wind.schedule that changes
  // u* within the run, the end of its first constant-u* part; +inf when they used the
  // whole run.
  double fitted_until = std::numeric_limits<double>::infinity();
};

SaltationFitSummary saltation_fit_summary(const SaltationSeries& series, const JobConfig& config);

// The output rows that the summary's per-impact statistics count, those with
// from < time <= to (s): from the saturated window's first sample, or half the fitted part's
// time when the window is not valid, to the fitted part's end (fitted_until), so that under
// a wind.schedule they describe the same constant u* as the fits.
struct ImpactWindow {
  double from = 0.0;
  double to = std::numeric_limits<double>::infinity();
};
ImpactWindow impact_window(const SaltationSeries& series, const SaltationFitSummary& fitted);

// The summary's impact_statistics key over impact_window (impact_statistics.hpp); when the
// fits end before the run, its window also gives their end as fit_window_end.
nlohmann::json impact_statistics_summary(const ImpactStatistics& impacts,
                                         const SaltationSeries& series,
                                         const SaltationFitSummary& fitted, double area);

}  // namespace saltus::solver
