// The Slurm backend's pure parts (server/slurm_runner.hpp), without a cluster: Slurm 22.05's
// `squeue --json`, which states are terminal or have started, the time limit from the job estimate,
// and `saltus serve`'s refusal of Slurm options it cannot use. The backend against a real cluster:
// tests/slurm (label `slurm`).
#include "server/slurm_runner.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>

#include <unistd.h>

#include "storage/job_store.hpp"

#include <gtest/gtest.h>
#include <sys/wait.h>

namespace saltus::server {
namespace {

using nlohmann::json;

TEST(SlurmState, CompletingConfiguringAndPendingAreNotTerminal) {
  for (const char* state : {"PENDING", "RUNNING", "SUSPENDED", "COMPLETING", "CONFIGURING",
                            "REQUEUED", "RESIZING", "SIGNALING", "STAGE_OUT"})
    EXPECT_FALSE(is_terminal_slurm_state(state)) << state;
  for (const char* state : {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL",
                            "OUT_OF_MEMORY", "PREEMPTED", "BOOT_FAIL", "DEADLINE"})
    EXPECT_TRUE(is_terminal_slurm_state(state)) << state;
}

TEST(SlurmState, PendingAndRequeuedKeepAJobQueuedRunningAndConfiguringStartIt) {
  for (const char* state : {"PENDING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "COMPLETED"})
    EXPECT_FALSE(slurm_state_has_started(state)) << state;
  for (const char* state : {"RUNNING", "CONFIGURING", "COMPLETING", "SUSPENDED", "SIGNALING"})
    EXPECT_TRUE(slurm_state_has_started(state)) << state;
}

TEST(SlurmState, SqueueJsonOfSlurm2205GivesIdNameStateReasonAndExitCode) {
  // Abridged from `squeue --json` of Debian's slurm-wlm 22.05.8 (openapi/v0.0.38).
  const json doc = json::parse(R"({
    "meta": {"plugin": {"type": "openapi/v0.0.38"}}, "errors": [],
    "jobs": [
      {"job_id": 12, "name": "saltus-j_00000000000000aa", "job_state": "TIMEOUT",
       "state_reason": "TimeLimit", "exit_code": 0, "array_job_id": 0, "array_task_id": null},
      {"job_id": 15, "name": "sweep", "job_state": "RUNNING", "state_reason": "None",
       "exit_code": 0, "array_job_id": 14, "array_task_id": 1},
      {"name": "no id"}
    ]})");
  const auto jobs = parse_squeue_json(doc);
  ASSERT_EQ(jobs.size(), 2u);
  EXPECT_EQ(jobs[0].id, "12");
  EXPECT_EQ(jobs[0].name, "saltus-j_00000000000000aa");
  EXPECT_EQ(jobs[0].state, "TIMEOUT");
  EXPECT_EQ(jobs[0].reason, "TimeLimit");
  EXPECT_EQ(jobs[1].id, "14_1");  // an array task, as sbatch --parsable names it
}

TEST(SlurmState, AForeignSqueueAnswerIsRefused) {
  EXPECT_THROW(parse_squeue_json(json::parse(R"({"errors": []})")), std::runtime_error);
  EXPECT_THROW(parse_squeue_json(json::array()), std::runtime_error);
}

TEST(SlurmState, AnUnreachableControllerIsNoAnswerNotAnEmptyQueue) {
  // squeue --json of 22.05.8 with slurmctld down: exit status 0, this document.
  const json doc = json::parse(R"({"meta": {}, "jobs": [],
    "errors": [{"description": "Failed while looking for jobs", "error_number": -1,
                "error": "Unspecified error", "source": "slurm_load_jobs"}]})");
  try {
    parse_squeue_json(doc);
    FAIL() << "an error answer was read as an empty queue";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("Failed while looking for jobs"), std::string::npos);
  }
}

TEST(SlurmTimeLimit, IsTheMarginTimesTheEstimatedRunTimeAndAtLeastTheFloor) {
  SlurmOptions o;
  o.time_margin = 2.0;
  o.min_time_minutes = 10;
  o.cpus_per_job = 1;
  EXPECT_EQ(slurm_time_limit_minutes(100.0, o), 10);  // a collision: the floor
  // 3.6e11 particle-steps at 6e7 per CPU-second: 6000 s, x2 = 200 min.
  EXPECT_EQ(slurm_time_limit_minutes(3.6e11, o), 200);
  o.cpus_per_job = 4;
  EXPECT_EQ(slurm_time_limit_minutes(3.6e11, o), 50);
  o.min_time_minutes = 1;
  EXPECT_EQ(slurm_time_limit_minutes(0.0, o), 1);
}

int serve_exit_status(const std::string& arguments) {
  const int raw = std::system(
      (std::string(SALTUS_BINARY) + " serve --port 0 " + arguments + " > /dev/null 2>&1").c_str());
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
}

TEST(SlurmServeFlags, SlurmOptionsAreRefusedBeforeTheDaemonStarts) {
  EXPECT_EQ(serve_exit_status("--backend pbs"), 2);
  EXPECT_EQ(serve_exit_status("--slurm-partition debug"), 2);  // needs --backend slurm
  EXPECT_EQ(serve_exit_status("--backend slurm --slurm-extra-args 'x.sh'"), 2);
  EXPECT_EQ(serve_exit_status("--backend slurm --slurm-cpus-per-job 0"), 2);
  EXPECT_EQ(serve_exit_status("--backend slurm --slurm-time-margin 0.5"), 2);
  EXPECT_EQ(serve_exit_status("--backend slurm --shared-dir /nonexistent/saltus"), 2);
}

// A job that a Slurm daemon handed to Slurm may still wait or run there: a local daemon on
// that data folder would run it again into the same folder. It refuses to start, exit 2,
// and leaves the job as it was.
TEST(SlurmServeFlags, ALocalDaemonRefusesAFolderWithJobsInSlurm) {
  namespace fs = std::filesystem;
  const fs::path data = fs::temp_directory_path() /
                        ("saltus-in-slurm-" + std::to_string(::getpid()) + "-" +
                         std::to_string(std::random_device{}()));
  fs::create_directories(data);
  {
    storage::JobStore store(data / "jobs.sqlite");
    storage::JobRecord job;
    job.id = "j_00000000000000a1";
    job.scene = "collision";
    job.created_at = storage::JobStore::now();
    job.config_json = R"({"scene":"collision"})";
    store.create(job);
    ASSERT_TRUE(store.claim_for_submission());
    store.set_slurm_job_id(job.id, "41", "sbatch: 41");
  }
  const std::string log = (data / "serve.log").string();
  // Under `timeout`: a daemon that started anyway would serve until killed (exit 124).
  const int raw = std::system(("timeout 20 " + std::string(SALTUS_BINARY) + " serve --port 0 --data " +
                               data.string() + " > " + log + " 2>&1").c_str());
  EXPECT_EQ(WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, 2);
  std::ifstream in(log);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("handed to Slurm"), std::string::npos) << text;
  EXPECT_NE(text.find("--backend slurm"), std::string::npos) << text;
  {
    storage::JobStore store(data / "jobs.sqlite");
    const auto job = store.get("j_00000000000000a1");
    ASSERT_TRUE(job);
    EXPECT_EQ(job->state, storage::JobState::kQueued);
    EXPECT_TRUE(job->submitted);
    EXPECT_EQ(store.slurm_job_id(job->id), "41");
  }
  fs::remove_all(data);
}

}  // namespace
}  // namespace saltus::server
