// The mapping from a job config to the DEM settings every scene starts from.
#pragma once

#include "solver/dem_system.hpp"
#include "solver/job_config.hpp"

namespace saltus::solver {

// Contact law, gravity, time step (explicit or t_c,min / contact_steps) and threads of a job.
DemSettings dem_settings(const JobConfig& config, const PeriodicBox& box, int threads);

}  // namespace saltus::solver
