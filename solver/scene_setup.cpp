#include "solver/scene_setup.hpp"

#include "solver/time_step.hpp"

namespace saltus::solver {

DemSettings dem_settings(const JobConfig& c, const PeriodicBox& box, int threads) {
  DemSettings s;
  s.box = box;
  s.stiffness.youngs_modulus = c.material.youngs_modulus;
  s.stiffness.stiffness_ratio = c.material.stiffness_ratio;
  s.restitution = c.material.restitution;
  s.friction = c.material.friction;
  s.cohesion = c.material.cohesion;
  s.gravity = c.gravity;
  s.time_step = job_time_step(c);
  s.skin = 0.1 * c.material.diameter_mean;
  s.threads = threads;
  return s;
}

}  // namespace saltus::solver
