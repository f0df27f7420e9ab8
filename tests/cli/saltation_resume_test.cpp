// Saltation checkpoints through the real `saltus run` (docs/api.md, "Command line"): a run killed
// with SIGKILL after a checkpoint leaves a readable result.h5.partial, and `--resume` continues
// from the checkpoint (not from the start) to the summary and observables of an uninterrupted run.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "storage/hdf5_checkpoint_store.hpp"
#include "storage/hdf5_result_reader.hpp"

namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  return fs::temp_directory_path() / "saltus_saltation_resume_test" / name;
}

// Writes `config` beside `out` and runs `saltus run` on it; returns the exit status.
int run_saltus(const std::string& config, const fs::path& out, bool resume, std::string* log) {
  fs::create_directories(out.parent_path());
  const fs::path config_path = out.string() + ".json";
  if (!resume) {
    fs::remove_all(out);
    std::ofstream(config_path) << config;
  }
  const fs::path log_path = out.string() + (resume ? ".resume.log" : ".log");
  const std::string command = std::string(SALTUS_BINARY) + " run " + config_path.string() +
                              " --out " + out.string() + (resume ? " --resume" : "") +
                              " --quiet > " + log_path.string() + " 2>&1";
  const int raw = std::system(command.c_str());
  if (log) {
    std::stringstream text;
    text << std::ifstream(log_path).rdbuf();
    *log = text.str();
  }
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
}

// A small cohesive bed (20 x 10 x 4 <d>) so that bonds break and their history matters;
// checkpoints every 1 ms of 4 ms (the active set makes this box fast: a shorter run could
// end before the stop request of the SIGTERM test arrives).
const char* const kConfig =
    R"({"scene": "saltation", "seed": 11, "material": {"cohesion": 1e-4},
        "bed": {"length": 4.0e-3, "width": 2.0e-3, "height": 0.8e-3},
        "numerics": {"duration": 0.004, "output_interval": 1.0e-4,
                     "checkpoint_interval": 1.0e-3, "threads": 2},
        "output": {"snapshots": false}})";

// The same run under a wind schedule that ramps u* down from 0.25 to 0.1 m/s between 1 and
// 3 ms (docs/model.md, "The wind schedule"): u*(t) is a function of the resumed time.
std::string scheduled_config() {
  std::string config = kConfig;
  const std::string at = R"("output":)";
  config.insert(config.find(at),
                R"("wind": {"schedule": [{"time": 1.0e-3, "shear_velocity": 0.25},
                                        {"time": 3.0e-3, "shear_velocity": 0.1}]},
        )");
  return config;
}

void killed_run_resumes_to_the_same_summary(const std::string& job, const std::string& name);

TEST(SaltationResume, KilledWithSigkillResumesToTheSameSummary) {
  killed_run_resumes_to_the_same_summary(kConfig, "killed");
}

TEST(SaltationResume, KilledOnAWindRampResumesToTheSameSummaryAndUStar) {
  killed_run_resumes_to_the_same_summary(scheduled_config(), "killed_ramp");
  saltus::storage::Hdf5ResultReader result(scratch("killed_ramp") / "result.h5");
  const auto u = result.observable("shear_velocity");
  ASSERT_FALSE(u.value.empty());
  EXPECT_EQ(u.value.front(), 0.25);
  EXPECT_NEAR(u.value.back(), 0.1, 1e-12);
}

void killed_run_resumes_to_the_same_summary(const std::string& job, const std::string& name) {
  const fs::path whole = scratch("whole_" + name);
  std::string log;
  ASSERT_EQ(run_saltus(job, whole, false, &log), 0) << log;

  const fs::path out = scratch(name);
  fs::remove_all(out);
  fs::create_directories(out);
  const fs::path config_path = out.string() + ".json";
  std::ofstream(config_path) << job;
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    execl(SALTUS_BINARY, SALTUS_BINARY, "run", config_path.c_str(), "--out", out.c_str(), "--quiet",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill it hard as soon as the first checkpoint exists.
  for (int i = 0; i < 30000 && !fs::exists(out / "checkpoint.h5"); ++i) usleep(10000);
  ASSERT_TRUE(fs::exists(out / "checkpoint.h5"));
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run ended before it could be killed";
  ASSERT_TRUE(fs::exists(out / "result.h5.partial"));
  {
    saltus::storage::Hdf5ResultReader partial(out / "result.h5.partial");  // readable after SIGKILL
    EXPECT_FALSE(partial.observable_names().empty());
  }
  std::int64_t checkpoint_step = 0;
  {
    saltus::storage::Hdf5CheckpointStore store(out);
    const auto state = store.load();
    ASSERT_TRUE(state.has_value());
    EXPECT_EQ(state->header.at("scene"), "saltation");
    checkpoint_step = state->header.at("step").get<std::int64_t>();
    EXPECT_GT(checkpoint_step, 0);
    EXPECT_LT(checkpoint_step, state->header.at("total_steps").get<std::int64_t>());
    // The whole state travels: grains, contact history, bonds, air and the Q(X) series.
    for (const char* name : {"dem/position", "dem/pair_shear_force", "air/vertical_velocity",
                             "series/flux", "series/cloud_velocity", "series/profile"})
      EXPECT_EQ(state->reals.count(name), 1u) << name;
    EXPECT_EQ(state->integers.count("dem/pair_flags"), 1u);
  }

  ASSERT_EQ(run_saltus(job, out, true, &log), 0) << log;
  // It continued from the checkpoint rather than starting over.
  EXPECT_NE(log.find("resuming at step " + std::to_string(checkpoint_step)), std::string::npos)
      << log;

  nlohmann::json a, b;
  std::ifstream(whole / "summary.json") >> a;
  std::ifstream(out / "summary.json") >> b;
  for (const auto& [key, value] : a.items()) {
    if (key == "job_id" || key.rfind("wall_seconds", 0) == 0 || key == "particle_steps_per_second")
      continue;
    EXPECT_EQ(value, b[key]) << key;
  }
  // The observable rows: those kept from the .partial up to the checkpoint and those written
  // after it together equal the uninterrupted run's.
  saltus::storage::Hdf5ResultReader ra(whole / "result.h5"), rb(out / "result.h5");
  for (const char* name :
       {"mass_flux", "surface_shear_velocity", "shear_velocity", "bonds_broken_tension"}) {
    const auto va = ra.observable(name), vb = rb.observable(name);
    EXPECT_EQ(va.step, vb.step) << name;
    EXPECT_EQ(va.value, vb.value) << name;
  }
}

// SIGTERM: the run stops at the next output time after a checkpoint (exit 3) and resumes
// from it to the uninterrupted summary. No periodic checkpoints here: the stop makes the only one.
TEST(SaltationResume, StoppedWithSigtermResumesToTheSameSummary) {
  std::string config = kConfig;
  const std::string periodic = R"("checkpoint_interval": 1.0e-3, )";
  config.erase(config.find(periodic), periodic.size());
  const fs::path whole = scratch("whole_term");
  std::string log;
  ASSERT_EQ(run_saltus(config, whole, false, &log), 0) << log;

  const fs::path out = scratch("terminated");
  fs::remove_all(out);
  fs::create_directories(out);
  const fs::path config_path = out.string() + ".json";
  const fs::path progress = out.string() + ".progress.json";
  fs::remove(progress);
  std::ofstream(config_path) << config;
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    execl(SALTUS_BINARY, SALTUS_BINARY, "run", config_path.c_str(), "--out", out.c_str(), "--quiet",
          "--progress", progress.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Stop it once the step loop has begun (the progress file reports a step > 0).
  for (int i = 0; i < 30000; ++i) {
    nlohmann::json p;
    std::ifstream in(progress);
    if (in && (p = nlohmann::json::parse(in, nullptr, false)).is_object() &&
        p.value("step", std::int64_t{0}) > 0)
      break;
    usleep(10000);
  }
  kill(child, SIGTERM);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 3) << "the run ended before the stop request";
  ASSERT_TRUE(fs::exists(out / "checkpoint.h5"));

  ASSERT_EQ(run_saltus(config, out, true, &log), 0) << log;
  EXPECT_NE(log.find("resuming at step"), std::string::npos) << log;
  nlohmann::json a, b;
  std::ifstream(whole / "summary.json") >> a;
  std::ifstream(out / "summary.json") >> b;
  for (const auto& [key, value] : a.items()) {
    if (key == "job_id" || key.rfind("wall_seconds", 0) == 0 || key == "particle_steps_per_second")
      continue;
    EXPECT_EQ(value, b[key]) << key;
  }
}

}  // namespace
