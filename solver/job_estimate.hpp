// Cost estimates of a job before it runs, for the daemon's limits (maximum particles and
// particle-steps per job) and for ETAs: grains from the bed volume, solid fraction and
// mean grain volume; steps from the duration and the time step.
#pragma once

#include <cstdint>

#include "solver/job_config.hpp"

namespace saltus::solver {

struct JobEstimate {
  std::int64_t particles = 0;
  std::int64_t steps = 0;
  double particle_steps = 0.0;  // particles x steps x realizations
};

JobEstimate estimate_job(const JobConfig& config);

}  // namespace saltus::solver
