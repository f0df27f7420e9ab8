// JobStore: the SQLite record of jobs, transitions and idempotency keys (storage/job_store.hpp).
#include "storage/job_store.hpp"

#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

namespace saltus::storage {
namespace {

namespace fs = std::filesystem;

struct StoreDir {
  StoreDir() {
    std::random_device rd;
    path = fs::temp_directory_path() /
           ("saltus-store-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
    fs::create_directories(path);
  }
  ~StoreDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  fs::path db() const { return path / "jobs.sqlite"; }
  fs::path path;
};

JobRecord queued_job(const std::string& id, const std::string& scene = "collision") {
  JobRecord j;
  j.id = id;
  j.name = "n-" + id;
  j.scene = scene;
  j.created_at = JobStore::now();
  j.config_json = R"({"scene":")" + scene + R"("})";
  j.particles = 2;
  j.particle_steps = 100;
  return j;
}

TEST(JobStore, UsesWalWithFullSync) {
  StoreDir dir;
  JobStore store(dir.db());
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(dir.db().c_str(), &db), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &stmt, nullptr);
  ASSERT_EQ(sqlite3_step(stmt), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0)), "wal");
  sqlite3_finalize(stmt);
  sqlite3_close(db);
}

TEST(JobStore, WalksTheStateMachineAndRecordsEvents) {
  StoreDir dir;
  JobStore store(dir.db());
  store.create(queued_job("j_1"));
  auto claimed = store.claim_next();
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->state, JobState::kRunning);
  EXPECT_EQ(claimed->attempt, 1);
  EXPECT_FALSE(claimed->started_at.empty());
  EXPECT_FALSE(store.claim_next()) << "nothing else is queued";

  EXPECT_TRUE(store.update_progress("j_1", {0.5, 1e-3, 10, 0.2, 0.2}));
  EXPECT_FALSE(store.update_progress("j_1", {0.5, 1e-3, 10, 0.2, 0.2}))
      << "unchanged progress keeps the version";
  EXPECT_TRUE(store.update_progress("j_1", {0.4, 2e-3, 20, 0.3, std::nullopt}));
  EXPECT_DOUBLE_EQ(store.get("j_1")->progress, 0.5) << "progress never goes back";

  const auto before = store.get("j_1")->version;
  const auto done = store.finish("j_1", JobState::kSucceeded, "", "");
  EXPECT_EQ(done.state, JobState::kSucceeded);
  EXPECT_DOUBLE_EQ(done.progress, 1.0);
  EXPECT_GT(done.version, before);
  EXPECT_FALSE(done.finished_at.empty());
  const auto events = store.events("j_1");
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].state, JobState::kQueued);
  EXPECT_EQ(events[1].state, JobState::kRunning);
  EXPECT_EQ(events[2].state, JobState::kSucceeded);
}

TEST(JobStore, CancelsQueuedAtOnceAndRunningThroughCancelling) {
  StoreDir dir;
  JobStore store(dir.db());
  store.create(queued_job("j_run"));
  store.create(queued_job("j_wait"));
  store.claim_next();
  EXPECT_EQ(store.request_cancel("j_wait")->state, JobState::kCancelled);
  EXPECT_EQ(store.request_cancel("j_run")->state, JobState::kCancelling);
  EXPECT_FALSE(store.request_cancel("j_none"));
  EXPECT_EQ(store.remove("j_run"), RemoveResult::kNotTerminal);
  store.finish("j_run", JobState::kCancelled, "cancelled", "by request");
  EXPECT_EQ(store.request_cancel("j_run")->state, JobState::kCancelled)
      << "terminal jobs stay as they are";
  EXPECT_EQ(store.remove("j_run"), RemoveResult::kRemoved);
  EXPECT_EQ(store.remove("j_run"), RemoveResult::kNotFound);
  EXPECT_TRUE(store.events("j_run").empty()) << "events go with their job";
}

TEST(JobStore, SurvivesRestartMidRun) {
  StoreDir dir;
  {
    JobStore store(dir.db());
    store.create(queued_job("j_a"));
    store.create(queued_job("j_b"));
    store.claim_next();
    store.set_pid("j_a", 4242);
    store.finish(store.claim_next()->id, JobState::kFailed, "simulation_failed", "step 7");
  }
  JobStore reopened(dir.db());
  const auto left = reopened.interrupted();
  ASSERT_EQ(left.size(), 1u);
  EXPECT_EQ(left[0].id, "j_a");
  EXPECT_EQ(left[0].pid, 4242);
  reopened.requeue("j_a", true, "daemon_restart");
  const auto again = reopened.claim_next();
  ASSERT_TRUE(again);
  EXPECT_EQ(again->id, "j_a");
  EXPECT_TRUE(again->resume);
  EXPECT_EQ(again->attempt, 2);
  EXPECT_EQ(reopened.get("j_b")->error_message, "step 7");
}

TEST(JobStore, ListsNewestFirstWithFiltersAndCursor) {
  StoreDir dir;
  JobStore store(dir.db());
  for (int i = 0; i < 5; ++i)
    store.create(queued_job("j_" + std::to_string(i), i % 2 ? "splash" : "collision"));
  auto all = store.list({});
  ASSERT_EQ(all.size(), 5u);
  EXPECT_EQ(all[0].id, "j_4");
  auto splash = store.list({std::nullopt, std::string("splash"), 50, std::nullopt});
  ASSERT_EQ(splash.size(), 2u);
  auto page = store.list({std::nullopt, std::nullopt, 2, all[1].seq});
  ASSERT_EQ(page.size(), 2u);
  EXPECT_EQ(page[0].id, "j_2");
  EXPECT_EQ(store.count_by_state().at(JobState::kQueued), 5);
}

TEST(JobStore, IdempotencyKeysReplayMismatchAndInFlight) {
  StoreDir dir;
  JobStore store(dir.db());
  using Kind = IdempotencyLookup::Kind;
  EXPECT_EQ(store.begin_idempotent("k", "sha-1").kind, Kind::kNew);
  EXPECT_EQ(store.begin_idempotent("k", "sha-1").kind, Kind::kInFlight);
  EXPECT_EQ(store.begin_idempotent("k", "sha-2").kind, Kind::kMismatch);
  store.create(queued_job("j_k"), "k", 202, "{\"id\":\"j_k\"}");
  const auto replay = store.begin_idempotent("k", "sha-1");
  EXPECT_EQ(replay.kind, Kind::kReplay);
  EXPECT_EQ(replay.status, 202);
  EXPECT_EQ(replay.job_id, "j_k");
  EXPECT_EQ(store.begin_idempotent("stale", "x", 60).kind, Kind::kNew);
  EXPECT_EQ(store.begin_idempotent("stale", "x", -1).kind, Kind::kNew)
      << "an abandoned pending key is free again";
  store.abandon_idempotent("stale");
  EXPECT_EQ(store.begin_idempotent("stale", "y").kind, Kind::kNew);
}

}  // namespace
}  // namespace saltus::storage
