// JobStore's Slurm columns (storage/job_store.hpp; server/slurm_runner.hpp): the Slurm job id,
// recorded per attempt, and the mark of a job handed to Slurm that stays queued until Slurm
// runs it; additive columns that a store written before them gets on open.
#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include "storage/job_store.hpp"

namespace saltus::storage {
namespace {

namespace fs = std::filesystem;

struct Folder {
  Folder() {
    std::random_device rd;
    path = fs::temp_directory_path() /
           ("saltus-store-slurm-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
    fs::create_directories(path);
  }
  ~Folder() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  fs::path path;
};

JobRecord queued_job(const std::string& id) {
  JobRecord j;
  j.id = id;
  j.name = std::string(1, 'n');
  j.scene = std::string("collision");
  j.created_at = JobStore::now();
  j.config_json = std::string(R"({"scene":"collision"})");
  return j;
}

// The jobs table as stores were written before the slurm_job_id column.
constexpr const char* kTableWithoutSlurmColumn = R"sql(
CREATE TABLE jobs (
  seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE, name TEXT NOT NULL,
  scene TEXT NOT NULL, state TEXT NOT NULL, progress REAL NOT NULL DEFAULT 0,
  simulated_time REAL NOT NULL DEFAULT 0, step INTEGER NOT NULL DEFAULT 0, eta_seconds REAL,
  wall_seconds REAL NOT NULL DEFAULT 0, created_at TEXT NOT NULL,
  started_at TEXT NOT NULL DEFAULT '', finished_at TEXT NOT NULL DEFAULT '',
  error_code TEXT NOT NULL DEFAULT '', error_message TEXT NOT NULL DEFAULT '',
  config_json TEXT NOT NULL, particles INTEGER NOT NULL DEFAULT 0,
  particle_steps REAL NOT NULL DEFAULT 0, version INTEGER NOT NULL DEFAULT 1,
  attempt INTEGER NOT NULL DEFAULT 0, resume INTEGER NOT NULL DEFAULT 0,
  pid INTEGER NOT NULL DEFAULT 0, owner TEXT NOT NULL DEFAULT '');
INSERT INTO jobs(id, name, scene, state, created_at, config_json)
  VALUES ('j_00000000000000aa', 'old', 'collision', 'running', '2026-01-01T00:00:00.000Z', '{}');
INSERT INTO jobs(id, name, scene, state, created_at, config_json)
  VALUES ('j_00000000000000ac', 'old', 'collision', 'queued', '2026-01-01T00:00:01.000Z', '{}');
)sql";

TEST(JobStoreSlurm, AStoreWrittenBeforeTheSlurmColumnGetsItOnOpenAndKeepsItsJobs) {
  Folder dir;
  const fs::path db = dir.path / "jobs.sqlite";
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(raw, kTableWithoutSlurmColumn, nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(raw);

  JobStore store(db);
  ASSERT_TRUE(store.get("j_00000000000000aa"));
  EXPECT_EQ(store.slurm_job_id("j_00000000000000aa"), "");
  store.set_slurm_job_id("j_00000000000000aa", "41", "submitted to Slurm as job 41");
  EXPECT_EQ(store.slurm_job_id("j_00000000000000aa"), "41");
  const auto events = store.events("j_00000000000000aa");
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().detail, "submitted to Slurm as job 41");
  JobStore again(db);  // a second open finds the columns and adds nothing
  EXPECT_EQ(again.slurm_job_id("j_00000000000000aa"), "41");
  // The old running job is supervised; the old queued one was never handed to Slurm.
  const auto supervised = again.supervised();
  ASSERT_EQ(supervised.size(), 1u);
  EXPECT_EQ(supervised[0].id, "j_00000000000000aa");
  const auto claimed = again.claim_for_submission();
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->id, "j_00000000000000ac");
}

TEST(JobStoreSlurm, EachAttemptStartsWithoutASlurmJobIdAndAJobNotHandedToSlurmGetsNone) {
  Folder dir;
  JobStore store(dir.path / "jobs.sqlite");
  store.create(queued_job("j_00000000000000bb"));
  store.set_slurm_job_id("j_00000000000000bb", "7", "too early");
  EXPECT_EQ(store.slurm_job_id("j_00000000000000bb"), "");  // queued: not recorded
  ASSERT_TRUE(store.claim_next());
  store.set_slurm_job_id("j_00000000000000bb", "7", "submitted");
  EXPECT_EQ(store.slurm_job_id("j_00000000000000bb"), "7");
  store.requeue("j_00000000000000bb", true, "daemon_restart");
  const auto second = store.claim_next();
  ASSERT_TRUE(second);
  EXPECT_EQ(second->attempt, 2);
  EXPECT_EQ(store.slurm_job_id("j_00000000000000bb"), "");  // the new attempt has none yet
}

TEST(JobStoreSlurm, AJobHandedToSlurmStaysQueuedWithoutStartedAtUntilMarkedStarted) {
  Folder dir;
  JobStore store(dir.path / "jobs.sqlite");
  store.create(queued_job("j_00000000000000c1"));
  const auto claimed = store.claim_for_submission();
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->state, JobState::kQueued);
  EXPECT_TRUE(claimed->submitted);
  EXPECT_EQ(claimed->attempt, 1);
  EXPECT_EQ(claimed->started_at, "");
  store.set_slurm_job_id("j_00000000000000c1", "12", "submitted to Slurm as job 12");
  EXPECT_EQ(store.slurm_job_id("j_00000000000000c1"), "12");
  auto job = store.get("j_00000000000000c1");
  EXPECT_EQ(job->state, JobState::kQueued);
  EXPECT_EQ(job->started_at, "");
  EXPECT_FALSE(job->eta_seconds);
  // No progress is stored while Slurm holds it.
  EXPECT_FALSE(store.update_progress("j_00000000000000c1", {0.5, 0.1, 10, 1.0, 3.0}));

  const std::string before_start = JobStore::now();
  EXPECT_TRUE(store.mark_started("j_00000000000000c1", "Slurm job 12 started: RUNNING"));
  job = store.get("j_00000000000000c1");
  EXPECT_EQ(job->state, JobState::kRunning);
  EXPECT_GE(job->started_at, before_start);  // RFC 3339 UTC, same width: ordered as text
  EXPECT_EQ(job->attempt, 1);
  EXPECT_EQ(store.events("j_00000000000000c1").back().detail, "Slurm job 12 started: RUNNING");
  const std::string started_at = job->started_at;
  EXPECT_FALSE(store.mark_started("j_00000000000000c1", "again"));  // once
  EXPECT_EQ(store.get("j_00000000000000c1")->started_at, started_at);
}

TEST(JobStoreSlurm, AJobHandedToSlurmIsClaimedByNeitherClaimAgain) {
  Folder dir;
  JobStore store(dir.path / "jobs.sqlite");
  store.create(queued_job("j_00000000000000c2"));
  store.create(queued_job("j_00000000000000c3"));
  EXPECT_EQ(store.claim_for_submission()->id, "j_00000000000000c2");
  EXPECT_EQ(store.claim_for_submission()->id, "j_00000000000000c3");
  EXPECT_FALSE(store.claim_for_submission());
  EXPECT_FALSE(store.claim_next());
  // Both count and list as queued, and the Slurm runner supervises both.
  EXPECT_EQ(store.count_by_state().at(JobState::kQueued), 2);
  EXPECT_EQ(store.count_by_state().at(JobState::kRunning), 0);
  JobFilter queued;
  queued.state = JobState::kQueued;
  EXPECT_EQ(store.list(queued).size(), 2u);
  EXPECT_EQ(store.supervised().size(), 2u);
  EXPECT_TRUE(store.interrupted().empty());
  // Queued again (not in Slurm after a restart): claimed once more, as a new attempt.
  store.set_slurm_job_id("j_00000000000000c2", "20", "submitted");
  store.requeue("j_00000000000000c2", false, "daemon_restart: not in Slurm, queued again");
  const auto again = store.claim_for_submission();
  ASSERT_TRUE(again);
  EXPECT_EQ(again->id, "j_00000000000000c2");
  EXPECT_EQ(again->attempt, 2);
  EXPECT_EQ(store.slurm_job_id("j_00000000000000c2"), "");
}

TEST(JobStoreSlurm, TheLocalClaimStillMovesAJobToRunningAtOnce) {
  Folder dir;
  JobStore store(dir.path / "jobs.sqlite");
  store.create(queued_job("j_00000000000000c4"));
  const std::string before = JobStore::now();
  const auto claimed = store.claim_next();
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->state, JobState::kRunning);
  EXPECT_FALSE(claimed->submitted);
  EXPECT_EQ(claimed->attempt, 1);
  EXPECT_GE(claimed->started_at, before);
  EXPECT_EQ(store.events("j_00000000000000c4").back().detail, "worker started");
  EXPECT_FALSE(store.claim_for_submission());
  EXPECT_FALSE(store.mark_started("j_00000000000000c4", "not a Slurm job"));
}

TEST(JobStoreSlurm, CancelOfAJobInSlurmsQueueWaitsForTheRunnerAndOfAnotherEndsAtOnce) {
  Folder dir;
  JobStore store(dir.path / "jobs.sqlite");
  store.create(queued_job("j_00000000000000c5"));
  store.create(queued_job("j_00000000000000c6"));
  ASSERT_TRUE(store.claim_for_submission());  // c5 is in Slurm's queue, c6 is not
  EXPECT_EQ(store.request_cancel("j_00000000000000c5")->state, JobState::kCancelling);
  EXPECT_EQ(store.request_cancel("j_00000000000000c6")->state, JobState::kCancelled);
  // The runner still supervises c5 until Slurm has dropped it.
  const auto supervised = store.supervised();
  ASSERT_EQ(supervised.size(), 1u);
  EXPECT_EQ(supervised[0].id, "j_00000000000000c5");
  EXPECT_EQ(supervised[0].started_at, "");
}

}  // namespace
}  // namespace saltus::storage
