// Velocity Verlet for the grains (docs/model.md §3): the first half kick and drift, the
// full-step velocity the dashpots see, and the second half kick, for translation and
// rotation (J = m d^2 / 10). DemSystem runs them over the grains; the vector forms, eight
// or four grains at a time and the same operations bit for bit, are in pair_kernel.hpp.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "solver/core/vec3.hpp"
#include "solver/dem/particles.hpp"

namespace saltus::solver {

// The grain arrays the kick reads and writes (DemSystem::kick_and_drift_over).
struct KickArgs {
  Vec3* position = nullptr;
  Vec3* velocity = nullptr;
  Vec3* angular_velocity = nullptr;
  const Vec3* force = nullptr;
  const Vec3* torque = nullptr;
  const double* inv_mass = nullptr;
  const double* inv_inertia = nullptr;
  const std::uint8_t* flags = nullptr;
  const Vec3* reference_position = nullptr;  // at the last rebuild
  Vec3* predicted_velocity = nullptr;
  Vec3* predicted_angular_velocity = nullptr;
  double time_step = 0.0;
  double gravity = 0.0;
  bool freeze_rotation = false;
};

// The full-step velocity the dashpots see, v^{n+1/2} + (dt/2) a^n (gravity on free grains
// only): second order, where the bare half-step velocity would bias the restitution by a
// few per cent at 25 steps per contact. Shared by both force paths and the free-flight
// landing, so they stay bit-identical.
[[gnu::always_inline]] inline Vec3 full_step_velocity(const Vec3& v, const Vec3& f, double inv_mass,
                                                      double half, double g) {
  Vec3 u = v + (half * inv_mass) * f;
  if (inv_mass > 0.0) u.z -= half * g;
  return u;
}

// The second half kick; false if the result is not finite.
[[gnu::always_inline]] inline bool second_half_kick(Vec3& v, Vec3& w, const Vec3& f, const Vec3& t,
                                                    double inv_mass, double inv_inertia,
                                                    double half, double g, bool freeze) {
  v += (half * inv_mass) * f;
  v.z -= half * g;
  if (!freeze) w += (half * inv_inertia) * t;
  return std::isfinite(v.x + v.y + v.z + w.x + w.y + w.z);
}

// The first half kick and drift of grain i (unless it is fixed, asleep or in flight),
// raising moved2 to its squared displacement since the last rebuild, then, with `predict`,
// its full-step velocities for the dashpots: kick_grains' scalar form.
[[gnu::always_inline]] inline void kick_grain(const KickArgs& a, std::ptrdiff_t i, bool predict,
                                              double& moved2) {
  const double dt = a.time_step, half = 0.5 * dt;
  Vec3& v = a.velocity[i];
  Vec3& w = a.angular_velocity[i];
  if (!(a.flags[i] & (kFixed | kAsleep | kFlying))) {
    v += (half * a.inv_mass[i]) * a.force[i];
    v.z -= half * a.gravity;
    if (!a.freeze_rotation) w += (half * a.inv_inertia[i]) * a.torque[i];
    a.position[i] += dt * v;
    moved2 = std::max(moved2, norm2(a.position[i] - a.reference_position[i]));
  }
  if (predict) {
    // The same expressions as DemSystem::predict_velocities().
    a.predicted_velocity[i] = full_step_velocity(v, a.force[i], a.inv_mass[i], half, a.gravity);
    a.predicted_angular_velocity[i] = w + (half * a.inv_inertia[i]) * a.torque[i];
  }
}

}  // namespace saltus::solver
