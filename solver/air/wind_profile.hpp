// WindProfile: the horizontally averaged streamwise wind U_x(ζ), ζ = z − h the height above the
// bed surface, with the grains' feedback (docs/model.md §5).
//
// * Grid [§5]: N nodes uniform in ln ζ from ζ_0 = z0 to ζ_top (default max(0.1 m, 2 × the
//   highest grain), grown by extend_top()). Uniform spacing in ln ζ makes the lookup of a
//   height O(1): one logarithm, no search.
// * Modified law of the wall [PAPER eq. 4]: dU_x/dζ = u*/(κ ζ) · (1 − τ_p(ζ)/(ρ_f u*²)),
//   U_x(z0) = 0. Mixing-length closure [CODE: COMSALT wind_profile.m]:
//   dU_x/dζ = u*/(κ ζ) · sign(1 − r) sqrt|1 − r|, r = τ_p/(ρ_f u*²).
//   Integrated in ln ζ, where the integrand is u* f(r)/κ, with the trapezoidal rule.
// * U_x ≥ 0 [CODE: COMSALT calc_windspeed.m, max(0, …)]: where τ_p > ρ_f u*² makes the
//   gradient negative, the running integral is clipped at 0 node by node, so the air stops
//   there and the profile above restarts from rest with the local fluid stress
//   [ASSUMPTION: clipping the integral rather than its result, so that an overloaded layer
//   near the bed cannot stop the wind aloft]. U_x = 0 for ζ ≤ z0.
// * Above ζ_top, τ_p = 0: U_x = U_x(ζ_top) + (u*/κ) ln(ζ/ζ_top) [CODE: COMSALT calc_windspeed.m].
// * Interpolation linear in ln ζ (exact for the clear-air log law).
//
// τ_p itself is supplied by the caller at the nodes (AirModel bins the drag of the airborne
// grains; §5). Not thread-safe for writing; lookups are const and may run concurrently.
#pragma once

#include <cstdint>
#include <vector>

namespace saltus::solver {

inline constexpr double kVonKarman = 0.4;  // κ [PAPER]

// The closure of the fluid stress in the law of the wall (below).
enum class WindClosure { kLinear, kMixingLength };

// One knot of a wind schedule: u* at time t.
struct WindKnot {
  double time = 0.0;              // t (s of simulated time, >= 0)
  double shear_velocity = 0.25;   // u* (m/s)
};

// The wind of a job (the config's "wind" object, docs/api.md).
struct WindConfig {
  double shear_velocity = 0.25;  // u* (m/s) when there is no schedule
  double air_density = 1.2;      // kg/m^3
  double air_viscosity = 1.8e-5; // Pa s
  bool turbulence = true;
  WindClosure closure = WindClosure::kLinear;
  // wind.schedule (docs/model.md §5, "The wind schedule"): u*(t) piecewise-linear through
  // the knots (times strictly increasing), constant before the first and after the last;
  // empty = shear_velocity at all times, and shear_velocity is not used otherwise.
  std::vector<WindKnot> schedule;
};

// u*(t) of the wind (m/s): the schedule's, or shear_velocity without one.
double shear_velocity_at(const WindConfig& wind, double time);
// The largest u* the run meets (m/s): what time steps and estimates must allow for.
double peak_shear_velocity(const WindConfig& wind);
// The end of the run's first constant-u* part (s): the time of the first knot after which
// u* changes; +infinity without a schedule or when it never changes. Eq. (6) is fitted over
// [0, this] only (saltation_summary.hpp).
double constant_shear_until(const WindConfig& wind);

struct WindProfileParams {
  double shear_velocity = 0.25;             // u* (m/s), outer shear velocity
  double air_density = 1.2;                 // ρ_f (kg/m³)
  double roughness_length = 2.0e-4 / 30.0;  // z0 = <d>/30 (m) [§5]
  WindClosure closure = WindClosure::kLinear;
  int nodes = 200;          // [§5]
  double top_height = 0.1;  // ζ_top (m above the bed)
};

class WindProfile {
 public:
  // Starts with the clear-air log law, U_x = (u*/κ) ln(ζ/z0) [§5].
  explicit WindProfile(const WindProfileParams& params);

  struct Lookup {
    double velocity = 0.0;  // U_x (m/s)
    int cell = -1;          // j with ζ_j < ζ ≤ ζ_{j+1}; -1 at or below z0; N-1 above the top
  };
  // U_x at height ζ above the bed, and the grid cell holding it.
  Lookup lookup(double height_above_bed) const;
  double velocity_at(double height_above_bed) const { return lookup(height_above_bed).velocity; }

  // Sets u* for the next solve() and for the clear-air continuation above the top; the
  // profile itself changes at the next solve() (eq. 4 has no time derivative: the profile
  // follows u*(t) at each update).
  void set_shear_velocity(double shear_velocity);

  // Integrates eq. (4) for τ_p given at the nodes (Pa; size node_count()).
  void solve(const std::vector<double>& particle_stress_at_nodes);
  // τ_p = 0 everywhere: the log law.
  void reset_to_log_law();
  // Raises ζ_top to `top_height` (no-op if lower), keeping N nodes; τ_p is carried to the new
  // nodes by linear interpolation in ln ζ (the top value continued above the old top) and the
  // profile re-solved.
  void extend_top(double top_height);

  int node_count() const { return static_cast<int>(height_.size()); }
  double roughness_length() const { return z0_; }
  double top_height() const { return height_.back(); }
  double log_spacing() const { return log_step_; }
  const std::vector<double>& heights() const { return height_; }     // ζ_j (m above the bed)
  const std::vector<double>& velocity() const { return velocity_; }  // U_x at the nodes (m/s, ≥ 0)
  const std::vector<double>& particle_stress() const { return stress_; }  // τ_p at the nodes (Pa)
  // dU_x/dζ at node j from the closure (s⁻¹), before clipping.
  double gradient_at_node(int j) const;
  const WindProfileParams& params() const { return params_; }

 private:
  double integrand(double stress) const;  // dU/d ln ζ (m/s)
  void build_grid(double top_height);

  WindProfileParams params_;
  double z0_;
  double log_z0_;
  double log_step_ = 0.0;
  double inv_log_step_ = 0.0;
  double log_slope_;  // u*/κ (m/s)
  std::vector<double> height_;
  std::vector<double> stress_;
  double log_top_ = 0.0;
  std::vector<double> velocity_;
  std::vector<double> scratch_;
};

}  // namespace saltus::solver
