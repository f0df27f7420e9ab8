#include "solver/scenes/job_estimate.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "solver/scenes/bed_wear.hpp"
#include "solver/scenes/settling_scene.hpp"
#include "solver/scenes/splash_function_saltation.hpp"
#include "solver/config/scene_registry.hpp"
#include "solver/config/time_step.hpp"

namespace saltus::solver {

namespace {

// Grains of a settled bed of the job's box: its volume at the solid fraction the bed will
// reach, over the mean grain volume.
std::int64_t bed_grains(const JobConfig& c) {
  const double d = c.material.diameter_mean;
  const double s = c.material.diameter_std / d;
  // <d^3> of a lognormal = <d>^3 (1 + s^2)^3 (docs/model.md, size distribution).
  const double mean_volume = std::numbers::pi / 6.0 * d * d * d * std::pow(1.0 + s * s, 3);
  // Only bonds hold a packing looser than rolling deposition's (bed_builder.hpp): a
  // cohesionless bed packs at kRollingSolidFraction whatever bed.porosity asks.
  const double solid = c.material.cohesion > 0.0
                           ? std::min(1.0 - c.bed.porosity, kRollingSolidFraction)
                           : kRollingSolidFraction;
  const double volume = c.bed.length * c.bed.width * c.bed.height * solid;
  return static_cast<std::int64_t>(std::ceil(volume / mean_volume)) + 1;
}

std::int64_t steps_over(double simulated, double time_step) {
  return static_cast<std::int64_t>(std::ceil(simulated / time_step));
}

JobEstimate estimate(std::int64_t particles, std::int64_t steps, double runs) {
  return {particles, steps, static_cast<double>(particles) * static_cast<double>(steps) * runs};
}

// A splash impact ends early: it counts for kImpactLengthEstimate at most.
std::int64_t impact_steps(const JobConfig& c) {
  return steps_over(std::min(c.numerics.duration, kImpactLengthEstimate), job_time_step(c));
}

}  // namespace

JobEstimate estimate_collision(const JobConfig& c) {
  const std::int64_t grains = c.collision.target == CollisionTarget::kWall ? 1 : 2;
  return estimate(grains, steps_over(c.numerics.duration, job_time_step(c)), 1.0);
}

// Settling has no contacts: its step follows the drag response time.
JobEstimate estimate_settling(const JobConfig& c) {
  return estimate(1, steps_over(c.numerics.duration, settling_time_step(c)), 1.0);
}

JobEstimate estimate_bed(const JobConfig& c) {
  return estimate(bed_grains(c), steps_over(c.numerics.duration, job_time_step(c)), 1.0);
}

JobEstimate estimate_splash(const JobConfig& c) {
  return estimate(bed_grains(c), impact_steps(c), c.realizations);
}

JobEstimate estimate_splash_calibration(const JobConfig& c) {
  const std::int64_t steps = impact_steps(c);
  double runs = static_cast<double>(c.realizations) *
                static_cast<double>(c.calibration.speeds.size() * c.calibration.angles_deg.size());
  // each bed's wear impacts, at their own length
  const double wear = std::min(kMaxWearImpactTime, kWearImpactLengthEstimate);
  runs += static_cast<double>(c.calibration.beds) * c.calibration.wear_impacts *
          std::ceil(wear / job_time_step(c)) / static_cast<double>(std::max<std::int64_t>(1, steps));
  return estimate(bed_grains(c), steps, runs);
}

JobEstimate estimate_saltation(const JobConfig& c) {
  if (c.bed_model == BedModel::kDem)
    return estimate(bed_grains(c), steps_over(c.numerics.duration, job_time_step(c)), 1.0);
  // A splash-function bed simulates airborne grains only, at its own step: about 6e5 per m^2
  // of bed at u* = 0.25 m/s (measured: 673 over the default 700 x 40 <d> box after 2 s),
  // scaled with u*^2 like the transport rate (the schedule's largest u*: an upper bound).
  const double u = peak_shear_velocity(c.wind) / 0.25;
  const auto grains = std::max<std::int64_t>(
      1, static_cast<std::int64_t>(std::ceil(6e5 * u * u * c.bed.length * c.bed.width)));
  return estimate(grains, steps_over(c.numerics.duration, splash_function_time_step(c)),
                  1.0 + c.splash_function.uncertainty_tables);
}

JobEstimate estimate_job(const JobConfig& c) { return scene_row(c.scene).estimate(c); }

}  // namespace saltus::solver
