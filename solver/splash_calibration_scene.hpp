// Scene `splash_calibration` (issue 7 item 3; physics.md §7.2, §10.4): the DEM splash runs
// that calibrate the splash function of the saltation scene's `splash_function` bed model.
//
// For every point of the grid calibration.angles_deg × calibration.speeds (impact angle
// θ_i below the horizontal, impact speed V_i) it runs the `splash` scene (splash_scene.hpp,
// unchanged: same bed from the job's material, cohesion, bed and seed; `realizations`
// impacts per point at random points of the surface; the impactor of `impactor.diameter`)
// and turns each DEM impact into one row of the calibration table (SplashCalibration,
// splash_function.hpp): rebound (speed and elevation angle at its last loss of contact),
// and every splashed grain (speed, elevation angle, diameter). The summary carries the
// table as `calibration`, the JSON document a saltation job embeds as
// `splash_function.calibration`, and per point the pooled splash statistics (`points`).
//
// Every point runs on the same settled bed (built from the seed, so identical; with a
// RunContext::bed_cache it is built once and restored for the other points) and the
// same sequence of impact points: the points differ only by V_i and θ_i (common random
// numbers, so trends in V_i are not blurred by bed-to-bed noise).
//
// Checkpoints fall between grid points (header `impacts`: the table so far), so a stopped
// job resumes with the points it has not run; a point itself is not interrupted.
#pragma once

#include <nlohmann/json.hpp>

#include "solver/job_config.hpp"
#include "solver/scene_runner.hpp"

namespace saltus::solver {

nlohmann::json run_splash_calibration_scene(const JobConfig& config, RunContext& context);

}  // namespace saltus::solver
