// The splash criterion of a calibration (calibration.liftoff_height): the table records a
// rebound or an ejectum once its bottom reaches h + liftoff_height <d>. The dynamics do not
// depend on it, so on the same bed and impact points a lower criterion records every grain
// the paper's h + <d> records and the low hops besides.
#include <cstdint>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "solver/job_config.hpp"
#include "solver/scene_runner.hpp"
#include "solver/splash_function.hpp"

namespace saltus::solver {
namespace {

struct Recorded {
  std::int64_t impacts = 0, rebounds = 0, ejecta = 0;
  double liftoff_height = 0.0;
  std::string criterion;
};

Recorded calibrate(double liftoff_height) {
  JobConfig c = default_job_config(Scene::kSplashCalibration);
  c.bed.length = 12 * c.material.diameter_mean;  // a small bed: a few seconds a job
  c.bed.width = 10 * c.material.diameter_mean;
  c.bed.height = 8 * c.material.diameter_mean;
  c.calibration.speeds = {1.0};
  c.calibration.angles_deg = {20.0};
  c.calibration.liftoff_height = liftoff_height;
  c.realizations = 6;
  c.numerics.threads = 2;
  validate(c);
  RunContext context;
  const nlohmann::json s = run_scene(c, context);
  const SplashCalibration table = splash_calibration_from_json(s.at("calibration"));
  Recorded r;
  r.liftoff_height = table.liftoff_height;
  r.criterion = s.at("splash_criterion").get<std::string>();
  for (const SplashImpactRecord& row : table.impacts) {
    ++r.impacts;
    r.rebounds += row.rebounded;
    r.ejecta += static_cast<std::int64_t>(row.ejecta.size());
  }
  return r;
}

TEST(SplashCriterion, ALowerLiftoffHeightRecordsTheLowHopsToo) {
  const Recorded paper = calibrate(1.0), low = calibrate(0.25);
  EXPECT_EQ(paper.criterion, "bottom of the grain reaches h + <d>");
  EXPECT_EQ(low.criterion, "bottom of the grain reaches h + 0.25 <d>");
  EXPECT_EQ(paper.liftoff_height, 1.0);
  EXPECT_EQ(low.liftoff_height, 0.25);
  ASSERT_EQ(paper.impacts, 6);
  ASSERT_EQ(low.impacts, 6);
  EXPECT_GE(low.rebounds, paper.rebounds);
  EXPECT_GT(paper.ejecta, 0);
  EXPECT_GT(low.ejecta, paper.ejecta) << "no low hop recorded";
}

}  // namespace
}  // namespace saltus::solver
