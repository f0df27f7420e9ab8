// `saltus run` end to end: the real executable on real files (docs/api.md
// "Command line"): exit status, result.h5 / result.xmf / summary.json, field-named errors.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "storage/hdf5_result_reader.hpp"

namespace {

namespace fs = std::filesystem;

struct Outcome {
  int status = -1;
  std::string output;
};

Outcome run_saltus(const std::string& config_json, const fs::path& out) {
  fs::remove_all(out);
  fs::create_directories(out.parent_path());
  const fs::path config = out.string() + ".json";
  std::ofstream(config) << config_json;
  const fs::path log = out.string() + ".log";
  const std::string command = std::string(SALTUS_BINARY) + " run " + config.string() + " --out " +
                              out.string() + " --quiet > " + log.string() + " 2>&1";
  const int raw = std::system(command.c_str());
  std::stringstream text;
  text << std::ifstream(log).rdbuf();
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, text.str()};
}

fs::path scratch(const std::string& name) {
  return fs::temp_directory_path() / "saltus_run_command_test" / name;
}

TEST(RunCommand, CollisionWritesResultFilesAndAFiniteSummary) {
  const fs::path out = scratch("collision");
  const Outcome o = run_saltus(R"({"scene": "collision", "material": {"restitution": 0.7}})", out);
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_TRUE(fs::exists(out / "result.h5"));
  EXPECT_TRUE(fs::exists(out / "result.xmf"));
  EXPECT_FALSE(fs::exists(out / "result.h5.partial"));
  nlohmann::json summary;
  std::ifstream(out / "summary.json") >> summary;
  for (const char* key :
       {"job_id", "scene", "saltus_version", "wall_seconds", "steps", "time_step", "particles",
        "particle_steps_per_second", "fragmentation_number", "restitution", "restitution_expected",
        "contact_duration", "contact_duration_expected", "max_overlap_ratio"}) {
    EXPECT_TRUE(summary.contains(key)) << key;
  }
  EXPECT_NEAR(summary["restitution"].get<double>(), 0.7, 0.007);
  saltus::storage::Hdf5ResultReader reader(out / "result.h5");
  EXPECT_EQ(reader.particle_count(), 2u);
  EXPECT_GE(reader.frame_count(), 1u);
  // The initial (t = 0, step 0) and the final state are frames, whatever the interval.
  const auto steps = reader.frame_steps();
  const auto times = reader.frame_times();
  ASSERT_GE(steps.size(), 2u);
  EXPECT_EQ(steps.front(), 0);
  EXPECT_EQ(times.front(), 0.0);
  EXPECT_EQ(steps.back(), summary["steps"].get<std::int64_t>());
  EXPECT_NEAR(times.back(), summary["steps"].get<double>() * summary["time_step"].get<double>(),
              1e-12);
  ASSERT_TRUE(reader.summary().has_value());
  EXPECT_EQ((*reader.summary())["restitution"], summary["restitution"]);
}

TEST(RunCommand, InvalidConfigExitsTwoNamingTheField) {
  const Outcome o =
      run_saltus(R"({"scene": "splash", "material": {"cohesion": -1}})", scratch("invalid"));
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.output.find("/material/cohesion"), std::string::npos) << o.output;
  const Outcome typo = run_saltus(R"({"scene": "splash", "materail": {}})", scratch("typo"));
  EXPECT_EQ(typo.status, 2);
  EXPECT_NE(typo.output.find("materail"), std::string::npos) << typo.output;
  EXPECT_NE(typo.output.find("did you mean `material`?"), std::string::npos) << typo.output;
  const Outcome nested =
      run_saltus(R"({"scene": "collision", "numerics": {"duraton": 0.01}})", scratch("typo2"));
  EXPECT_EQ(nested.status, 2);
  EXPECT_NE(nested.output.find("/numerics/duraton: is not a known key (did you mean `duration`?)"),
            std::string::npos)
      << nested.output;
}

TEST(RunCommand, TimeStepAboveTheStabilityLimitIsRefusedBeforeTheRun) {
  const Outcome o =
      run_saltus(R"({"scene": "collision", "numerics": {"time_step": 1e-5}})", scratch("dt"));
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.output.find("/numerics/time_step"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("stability limit"), std::string::npos) << o.output;
}

// `saltus merge-calibrations`: two calibration jobs of other seeds pooled into one table
// that a saltation job embeds; the same job twice, or a file without a table, is exit 2
// naming the file; a config naming daemon jobs is refused by `saltus run`.
TEST(RunCommand, MergeCalibrationsPoolsTwoJobsIntoATableASaltationRunUses) {
  const auto calibration = [](int seed) {
    return R"({"scene": "splash_calibration", "seed": )" + std::to_string(seed) +
           R"(, "realizations": 2, "bed": {"length": 0.002, "width": 0.002, "height": 0.001},
              "numerics": {"duration": 0.01},
              "calibration": {"speeds": [0.5, 1.0], "angles_deg": [30]}})";
  };
  const fs::path a = scratch("cal_a"), b = scratch("cal_b");
  ASSERT_EQ(run_saltus(calibration(1), a).status, 0);
  ASSERT_EQ(run_saltus(calibration(2), b).status, 0);
  const auto merge = [](const std::string& inputs, const fs::path& out) {
    const fs::path log = out.string() + ".log";
    const std::string command = std::string(SALTUS_BINARY) + " merge-calibrations " + inputs +
                                " --out " + out.string() + " > " + log.string() + " 2>&1";
    const int raw = std::system(command.c_str());
    std::stringstream text;
    text << std::ifstream(log).rdbuf();
    return Outcome{WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, text.str()};
  };
  const std::string sa = (a / "summary.json").string(), sb = (b / "summary.json").string();
  const fs::path pooled = scratch("pooled.json");
  const Outcome merged = merge(sa + " " + sb, pooled);
  ASSERT_EQ(merged.status, 0) << merged.output;
  nlohmann::json table;
  std::ifstream(pooled) >> table;
  EXPECT_EQ(table["impacts"].size(), 8u);  // 2 points x 2 impacts, each job
  EXPECT_NE(table["source"].get<std::string>().find("seed 1"), std::string::npos);
  EXPECT_NE(table["source"].get<std::string>().find("seed 2"), std::string::npos);

  nlohmann::json saltation = {
      {"scene", "saltation"},
      {"bed", {{"length", 0.004}, {"width", 0.002}, {"height", 0.001}, {"porosity", 0.6}}},
      {"numerics", {{"duration", 0.01}}},
      {"output", {{"snapshots", false}}},
      {"bed_model", "splash_function"},
      {"splash_function", {{"calibration", table}}}};
  const Outcome run = run_saltus(saltation.dump(), scratch("pooled_run"));
  ASSERT_EQ(run.status, 0) << run.output;
  nlohmann::json summary;
  std::ifstream(scratch("pooled_run") / "summary.json") >> summary;
  const nlohmann::json& sf = summary["splash_function"];
  EXPECT_EQ(sf["calibration_impacts"], 8);
  EXPECT_EQ(sf["calibration_beds"], 4) << "each job's two beds stay beds of their own";
  EXPECT_NE(sf["note"].get<std::string>().find("a table of 4 impacts a point over 4 beds"),
            std::string::npos)
      << sf["note"];

  const Outcome twice = merge(sa + " " + sa, scratch("twice.json"));
  EXPECT_EQ(twice.status, 2);
  EXPECT_NE(twice.output.find("the same table twice"), std::string::npos) << twice.output;
  const fs::path collision = scratch("collision_for_merge");
  ASSERT_EQ(run_saltus(R"({"scene": "collision"})", collision).status, 0);
  const Outcome no_table =
      merge(sa + " " + (collision / "summary.json").string(), scratch("none.json"));
  EXPECT_EQ(no_table.status, 2);
  EXPECT_NE(no_table.output.find("holds no calibration table"), std::string::npos)
      << no_table.output;

  saltation["splash_function"] = {{"calibration_jobs", {"j_0123456789abcdef"}}};
  const Outcome daemon_only = run_saltus(saltation.dump(), scratch("daemon_only"));
  EXPECT_EQ(daemon_only.status, 2);
  EXPECT_NE(daemon_only.output.find("/splash_function/calibration_jobs"), std::string::npos)
      << daemon_only.output;
}

TEST(RunCommand, SmallSplashReportsEverySummaryKeyFinite) {
  const fs::path out = scratch("splash");
  const Outcome o = run_saltus(
      R"({"scene": "splash", "material": {"cohesion": 1e-4}, "bed": {"length": 2.4e-3, "width": 2.0e-3, "height": 1.2e-3},
          "numerics": {"duration": 0.004}, "output": {"snapshots": false}})",
      out);
  ASSERT_EQ(o.status, 0) << o.output;
  nlohmann::json s;
  std::ifstream(out / "summary.json") >> s;
  for (const char* key :
       {"splashed_count", "splashed_per_froude", "splash_speed_ratio", "rebound_restitution"}) {
    ASSERT_TRUE(s.contains(key)) << key;
    EXPECT_TRUE(std::isfinite(s[key]["mean"].get<double>())) << key;
    EXPECT_TRUE(std::isfinite(s[key]["stderr"].get<double>())) << key;
  }
  EXPECT_TRUE(s["fragmentation_number"].is_number());
  EXPECT_GT(s["fragmentation_number"].get<double>(), 0.0);
  EXPECT_NEAR(s["froude_number"].get<double>(), 3.1 / 0.0443 / 1.2, 12.0);  // m_i/<m> ~ 1/1.2
  EXPECT_GE(s["rebound_probability"].get<double>(), 0.0);
  EXPECT_LE(s["rebound_probability"].get<double>(), 1.0);
  EXPECT_EQ(s["splash_speed_histogram"]["edges"].size(), 41u);
  EXPECT_GT(s["bonds_broken"]["tension"].get<double>() + s["bonds_broken"]["shear"].get<double>(),
            0.0);
  saltus::storage::Hdf5ResultReader reader(out / "result.h5");
  const auto names = reader.observable_names();
  for (const char* name :
       {"kinetic_energy", "airborne_count", "bonds_broken_tension", "bonds_broken_shear"})
    EXPECT_NE(std::find(names.begin(), names.end(), name), names.end()) << name;
}

}  // namespace

namespace {

TEST(RunCommand, SaltationFramesIncludeTheInitialAndTheFinalState) {
  const fs::path out = scratch("saltation_frames");
  // A snapshot interval that does not divide the duration: without the two extra frames
  // the file would hold only the one at 1.5 ms.
  const Outcome o = run_saltus(
      R"({"scene": "saltation", "material": {"cohesion": 1e-4},
          "bed": {"length": 4.0e-3, "width": 2.0e-3, "height": 1.0e-3},
          "numerics": {"duration": 0.002, "output_interval": 0.0005},
          "output": {"snapshot_interval": 0.0015}})",
      out);
  ASSERT_EQ(o.status, 0) << o.output;
  nlohmann::json s;
  std::ifstream(out / "summary.json") >> s;
  saltus::storage::Hdf5ResultReader reader(out / "result.h5");
  const auto steps = reader.frame_steps();
  ASSERT_EQ(steps.size(), 3u);
  EXPECT_EQ(steps.front(), 0);
  EXPECT_EQ(steps.back(), s["steps"].get<std::int64_t>());
  const auto times = reader.frame_times();
  EXPECT_LT(times.front(), times[1]);
  EXPECT_LT(times[1], times.back());
}

TEST(RunCommand, SmallSaltationRecordsTheContractObservablesAndBalancesMomentum) {
  const fs::path out = scratch("saltation");
  const Outcome o = run_saltus(
      R"({"scene": "saltation", "material": {"cohesion": 1e-6},
          "bed": {"length": 4.0e-3, "width": 2.0e-3, "height": 1.0e-3},
          "numerics": {"duration": 0.002, "output_interval": 0.0005}, "output": {"snapshots": false}})",
      out);
  ASSERT_EQ(o.status, 0) << o.output;
  nlohmann::json s;
  std::ifstream(out / "summary.json") >> s;
  EXPECT_TRUE(s["cloud_velocity"].is_number() && std::isfinite(s["cloud_velocity"].get<double>()));
  // Two milliseconds do not saturate: Q_s, L_s and u_tau,it are numbers only with a
  // converged fit and a valid window, null otherwise, with the reason given.
  const bool converged = s["fit"]["converged"].get<bool>();
  for (const char* key : {"saturated_mass_flux", "saturation_length", "saturation_length_scaled"})
    EXPECT_TRUE(converged ? s[key].is_number() && std::isfinite(s[key].get<double>())
                          : s[key].is_null())
        << key;
  const bool valid = s["impact_threshold_valid"].get<bool>();
  EXPECT_TRUE(valid ? s["impact_threshold"].is_number() : s["impact_threshold"].is_null());
  EXPECT_TRUE(valid || s["impact_threshold_reason"].is_string());
  // The same fit with every airborne grain's mean velocity (the broader V_p).
  for (const char* key : {"cloud_velocity", "saturated_mass_flux", "saturation_length", "x0"})
    EXPECT_TRUE(std::isfinite(s["fit"]["airborne_cloud"][key].get<double>())) << key;
  for (const char* key : {"shao_lu", "clifton"}) {
    EXPECT_TRUE(std::isfinite(s["fluid_threshold"][key].get<double>()));
    EXPECT_TRUE(valid ? std::isfinite(s["threshold_ratio"][key].get<double>())
                      : s["threshold_ratio"][key].is_null());
  }
  EXPECT_EQ(s["bed_model"], "dem");
  // Where the airborne grains fly: nine bands of bottom height above h.
  ASSERT_TRUE(s["airborne_profile"]["mass_per_area"].is_array());
  EXPECT_EQ(s["airborne_profile"]["mass_per_area"].size(), 9u);
  EXPECT_EQ(s["airborne_profile"]["bottom_height_edges_d"][3], 1.0);
  // Shao & Lu with F_phi = 1e-6 N for 200 um ice (docs/model.md §7): 0.71 m/s.
  EXPECT_NEAR(s["fluid_threshold"]["shao_lu"].get<double>(), 0.71, 0.01);
  // The x-momentum the air lost equals what the grains gained from drag.
  const double loss = s["momentum_budget"]["air_loss_per_area"].get<double>();
  const double gain = s["momentum_budget"]["grain_gain_per_area"].get<double>();
  EXPECT_GT(gain, 0.0);
  EXPECT_NEAR(loss, gain, 1e-9 * gain);
  saltus::storage::Hdf5ResultReader reader(out / "result.h5");
  const auto names = reader.observable_names();
  for (const char* name : {"mass_flux", "surface_shear_velocity", "bed_height", "cloud_velocity",
                           "airborne_velocity", "airborne_mass", "wind_profile", "airborne_count",
                           "kinetic_energy", "bonds_broken_tension", "bonds_broken_shear"})
    EXPECT_NE(std::find(names.begin(), names.end(), name), names.end()) << name;
  // The clear-air start: u_tau,0 begins at u* = 0.25 m/s.
  const auto shear = reader.observable("surface_shear_velocity");
  ASSERT_FALSE(shear.value.empty());
  EXPECT_NEAR(shear.value.front(), 0.25, 0.01);
}

}  // namespace

namespace {

TEST(RunCommand, SplashKilledWithSigkillResumesToTheSameSummary) {
  const std::string config =
      R"({"scene": "splash", "realizations": 3, "material": {"cohesion": 1e-4},
          "bed": {"length": 2.4e-3, "width": 2.0e-3, "height": 1.0e-3},
          "numerics": {"duration": 0.002}, "output": {"snapshots": false}})";
  const fs::path whole = scratch("resume_whole");
  ASSERT_EQ(run_saltus(config, whole).status, 0);

  const fs::path out = scratch("resume_killed");
  fs::remove_all(out);
  fs::create_directories(out);
  const fs::path config_path = out.string() + ".json";
  std::ofstream(config_path) << config;
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    execl(SALTUS_BINARY, SALTUS_BINARY, "run", config_path.c_str(), "--out", out.c_str(), "--quiet",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill it hard as soon as the first realization's checkpoint exists.
  for (int i = 0; i < 6000 && !fs::exists(out / "checkpoint.h5"); ++i) usleep(10000);
  ASSERT_TRUE(fs::exists(out / "checkpoint.h5"));
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_TRUE(fs::exists(out / "result.h5.partial"));
  {
    saltus::storage::Hdf5ResultReader partial(out / "result.h5.partial");  // readable after SIGKILL
    EXPECT_FALSE(partial.observable_names().empty());
  }

  const std::string resume = std::string(SALTUS_BINARY) + " run " + config_path.string() +
                             " --out " + out.string() + " --resume --quiet > " + out.string() +
                             ".resume.log 2>&1";
  ASSERT_EQ(std::system(resume.c_str()), 0);
  nlohmann::json a, b;
  std::ifstream(whole / "summary.json") >> a;
  std::ifstream(out / "summary.json") >> b;
  for (const char* key :
       {"splashed_count", "splash_speed_ratio", "rebound_restitution", "rebound_probability",
        "bonds_broken", "steps", "splash_speed_histogram", "fragmentation_number"})
    EXPECT_EQ(a[key], b[key]) << key;
  saltus::storage::Hdf5ResultReader reader(out / "result.h5");
  EXPECT_EQ(reader.rebounds().size(), 3u);
}

}  // namespace
