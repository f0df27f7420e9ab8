// LagrangianTurbulence: the vertical air velocity u_z carried by each airborne grain, from the
// 1-D Gaussian Lagrangian stochastic model of Wilson & Sawford (1996) (docs/model.md §6,
// "Text S1.3" reconstructed), with σ_w constant in z so that the drift correction vanishes:
//   u_z ← a u_z + σ_w sqrt(1 − a²) ξ, a = exp(−Δt/T_L,p)  [§6, exact Ornstein–Uhlenbeck step]
//   σ_w = 1.3 u*                                          [§6, ASSUMPTION]
//   T_L = 0.5 max(ζ, max(z0, R)) / σ_w, ζ = z − h         [§6 Wilson 1981; floor §6]
//   T_L,p = T_L / sqrt(1 + (β |U − V| / σ_w)²), β = 1     [§6 crossing trajectories,
//                                                          Sawford & Guest 1991]
// The exact step keeps ⟨u_z²⟩ = σ_w² for any Δt, and, with σ_w constant, leaves a well-mixed
// tracer distribution well mixed for any T_L(z) (Thomson 1987 criterion).
//
// Random numbers are counter-based: the normal deviate for (grain, draw counter) is a pure
// function of the seed, the grain index and the counter (SplitMix64 finaliser chain, then
// Box–Muller), so results do not depend on the OpenMP thread count or on the order in which
// grains are visited. All member functions are const and thread-safe.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace saltus::solver {

inline constexpr double kVerticalTurbulenceRatio = 1.3;   // σ_w / u* [§6]
inline constexpr double kLagrangianTimeFactor = 0.5;      // T_L σ_w / ζ [§6, Wilson 1981]
inline constexpr double kCrossingTrajectoriesBeta = 1.0;  // β [§6, COMSALT beta_time]

// SplitMix64 finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mix.
constexpr std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// A standard normal deviate that depends only on (seed, stream, counter).
inline double counter_normal(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter) {
  const std::uint64_t a = mix64(seed ^ mix64(stream * 0xd1b54a32d192ed03ull ^ mix64(counter)));
  const std::uint64_t b = mix64(a ^ 0x8bb84b93962eacc9ull);
  constexpr double kTo01 = 0x1.0p-53;
  const double u1 = (static_cast<double>(a >> 11) + 1.0) * kTo01;  // (0, 1]
  const double u2 = static_cast<double>(b >> 11) * kTo01;          // [0, 1)
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

class LagrangianTurbulence {
 public:
  LagrangianTurbulence(double shear_velocity, double roughness_length, std::uint64_t seed)
      : sigma_(kVerticalTurbulenceRatio * shear_velocity), z0_(roughness_length), seed_(seed) {}

  double sigma() const { return sigma_; }  // σ_w (m/s)
  // σ_w = 1.3 u* for a new u* (wind.schedule); the grains' u_z relax to it through the OU step.
  void set_shear_velocity(double shear_velocity) {
    sigma_ = kVerticalTurbulenceRatio * shear_velocity;
  }
  double roughness_length() const { return z0_; }

  // T_L at height ζ above the bed for a grain of radius R (s); floored at max(z0, R) [§6].
  double lagrangian_time(double height_above_bed, double radius) const {
    return kLagrangianTimeFactor * std::max(height_above_bed, std::max(z0_, radius)) / sigma_;
  }
  // T_L,p for a grain slipping at |U − V| (crossing-trajectories effect).
  double particle_time(double lagrangian_time, double slip_speed) const {
    const double r = kCrossingTrajectoriesBeta * slip_speed / sigma_;
    return lagrangian_time / std::sqrt(1.0 + r * r);
  }

  // u_z ~ N(0, σ_w²): the draw when a grain becomes airborne [§6].
  double draw(std::uint64_t grain, std::uint64_t counter) const {
    return sigma_ * counter_normal(seed_, grain, counter);
  }
  // One exact OU step of length Δt with time scale T (T_L,p) [§6].
  double step(double vertical_velocity, double time_scale, double time_step, std::uint64_t grain,
              std::uint64_t counter) const {
    // a = 1 + e with e = expm1(−Δt/T); 1 − a² = −e (2 + e), accurate for Δt ≪ T.
    const double e = std::expm1(-time_step / time_scale);
    const double a = 1.0 + e;
    const double spread = std::sqrt(-e * (2.0 + e));
    return a * vertical_velocity + sigma_ * spread * counter_normal(seed_, grain, counter);
  }

 private:
  double sigma_;
  double z0_;
  std::uint64_t seed_;
};

}  // namespace saltus::solver
