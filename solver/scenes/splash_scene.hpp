// Scene `splash` (the paper's §3, docs/model.md §7): one grain of the configured speed,
// angle and diameter strikes a settled, bonded bed at a random point; no wind.
//
// Realizations share one settled bed (built once, from the seed) and differ by the impact
// point and the random state: each starts from a copy of the settled state, so bed
// preparation is paid once per job, not once per impact.
//
// A splashed grain is a bed grain whose bottom (z - R) reaches h + <d> (by default; see
// SplashCriterion), h the bed surface
// (Crassous et al. 2007). Its lift-off velocity is the one it had when it lost its last
// contact before reaching that height. The impactor rebounds if, after losing its last
// contact, its bottom reaches h + <d>; V_r is its speed at that loss of contact. An
// impact ends when the impactor has rebounded or come to rest and no grain that is not
// yet splashed has the kinetic energy to lift its bottom to h + <d>; or after
// numerics.duration. (On the reference splash this ends the impact at 16 ms with the
// same counts as running the full 50 ms, four times sooner.)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/scenes/bed_wear.hpp"
#include "solver/config/job_config.hpp"
#include "solver/dem/output_sink.hpp"
#include "solver/scenes/scene_runner.hpp"
#include "solver/core/vec3.hpp"

namespace saltus::solver {

struct SplashImpactResult {
  int realization = 0;
  std::vector<SplashGrainRow> splashed;
  ReboundRow rebound;
  std::int64_t bonds_broken_tension = 0;
  std::int64_t bonds_broken_shear = 0;
  // P7's mechanism (docs/validation-splash.md): the bonds broken within kBondBreakRadius
  // of the impact point, and per splashed grain (the order of `splashed`) whether it lost a
  // bond in this impact before it rose to the splash height.
  std::int64_t bonds_broken_near = 0;
  std::vector<std::uint8_t> splashed_broke_bond;
  std::vector<BondBreakRow> breaks;  // every break of the impact, in the order they broke
  double duration = 0.0;  // s simulated
  std::int64_t steps = 0;
};

// How high a grain must rise to count as splashed or rebounded, in <d> above h: 1 is the
// paper's criterion and the splash job's (docs/api.md); a splash_calibration job records its
// table at calibration.liftoff_height, so that its low hops are in the table too.
// "Near the impact": a horizontal distance (periodic) from the impactor's centre at its
// first contact of at most this many <d>.
inline constexpr double kBondBreakRadius = 5.0;

struct SplashCriterion {
  double height = 1.0;  // in <d>, > 0
};

nlohmann::json run_splash_scene(const JobConfig& config, RunContext& context);
// `impact_stream` picks the sequence of impact points the realizations strike on the bed of
// the seed: 0 is the splash job's own; a calibration with calibration.impact_points
// "independent" gives each grid point its own stream, so that its points strike different
// spots of the same beds. `wear` (bed_wear.hpp) strikes the settled bed before the
// realizations do (a calibration's calibration.wear_impacts); none by default.
nlohmann::json run_splash_scene(const JobConfig& config, RunContext& context,
                                const SplashCriterion& criterion,
                                std::uint64_t impact_stream = 0, const BedWear& wear = {});
// Where an impactor of `diameter` starts so that it strikes `target` (on the bed surface h =
// target.z) at `angle_rad` below the horizontal, moving along +x: on that line, its bottom
// clear of `top` (the highest grain top of the bed) and at least d_i + R_i above h. Used by
// the splash scene and by bed wear (bed_wear.hpp).
Vec3 impactor_start(const Vec3& target, double angle_rad, double diameter, double top);

// The summary's splash_criterion, e.g. "bottom of the grain reaches h + <d>".
std::string splash_criterion_text(const SplashCriterion& criterion);

}  // namespace saltus::solver
