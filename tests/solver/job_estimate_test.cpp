// Job cost estimates (solver/job_estimate.hpp), which the daemon's limits and ETAs use.
#include "solver/job_estimate.hpp"

#include <gtest/gtest.h>

#include "solver/splash_function_saltation.hpp"
#include "solver/time_step.hpp"

namespace saltus::solver {
namespace {

TEST(JobEstimate, DemSaltationCountsTheWholeBed) {
  const JobConfig c = default_job_config(Scene::kSaltation);
  const JobEstimate e = estimate_job(c);
  // 700 x 40 x 12 <d> at porosity 0.6: about 2e5 grains of <d^3> = 1.4 <d>^3 ... 1.6 <d>^3.
  EXPECT_GT(e.particles, 100000);
  EXPECT_LT(e.particles, 300000);
  EXPECT_NEAR(static_cast<double>(e.steps), c.numerics.duration / job_time_step(c), 1.0);
}

// A splash-function bed has no DEM bed: its grains are the airborne ones, stepped at its own
// (much longer) step, so it is not refused for the DEM bed's size.
TEST(JobEstimate, SplashFunctionSaltationCountsAirborneGrainsAtItsOwnStep) {
  JobConfig c = default_job_config(Scene::kSaltation);
  c.bed_model = BedModel::kSplashFunction;
  const JobEstimate e = estimate_job(c);
  EXPECT_GT(e.particles, 300);  // 673 measured at the defaults
  EXPECT_LT(e.particles, 1500);
  EXPECT_NEAR(static_cast<double>(e.steps), c.numerics.duration / splash_function_time_step(c), 1.0);
  EXPECT_LT(e.particle_steps, 1e-3 * estimate_job(default_job_config(Scene::kSaltation)).particle_steps);
}

// A calibration costs its grid's impacts, and each bed's wear impacts besides.
TEST(JobEstimate, CalibrationCountsItsImpactsAndItsWear) {
  JobConfig c = default_job_config(Scene::kSplashCalibration);
  c.calibration.wear_impacts = 0;
  const double impacts = static_cast<double>(c.realizations * c.calibration.speeds.size() *
                                             c.calibration.angles_deg.size());
  const JobEstimate fresh = estimate_job(c);
  c.calibration.wear_impacts = 50;
  const JobEstimate worn = estimate_job(c);
  EXPECT_DOUBLE_EQ(worn.particle_steps / fresh.particle_steps,
                   (impacts + 50.0 * c.calibration.beds) / impacts);
}

}  // namespace
}  // namespace saltus::solver
