// JobStore's Slurm job id (storage/job_store.hpp; server/slurm_runner.hpp): an additive
// column that a store written before it gets on open, recorded per attempt.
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
  JobStore again(db);  // a second open finds the column and adds nothing
  EXPECT_EQ(again.slurm_job_id("j_00000000000000aa"), "41");
}

TEST(JobStoreSlurm, EachAttemptStartsWithoutASlurmJobIdAndOnlyRunningJobsGetOne) {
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

}  // namespace
}  // namespace saltus::storage
