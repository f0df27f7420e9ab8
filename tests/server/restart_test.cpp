// Crash safety of the daemon (docs/design.md, "The daemon"): `saltus serve` as a real process,
// killed with SIGKILL or stopped with SIGTERM while a job runs, then started again on the same data
// folder. The stand-in run of test_support.hpp checkpoints on SIGTERM (which the kernel sends it
// when its daemon dies) and finishes at once with --resume.
#include "tests/server/serve_process.hpp"
#include <signal.h>

#include "storage/job_store.hpp"

namespace saltus::testing {
namespace {

auto state_is(const char* s) {
  return [s](const json& j) { return j.value("state", "") == s; };
}

TEST(Restart, KillDashNineWhileAJobRunsThenTheNextDaemonResumesIt) {
  TempDir dir;
  const fs::path fake = install_fake_run(dir.path());
  const fs::path data = dir.path() / "data";
  std::string finished, interrupted;
  std::string finished_etag;
  {
    ServeProcess first(data, fake, dir.path() / "serve1.log");
    finished = first.submit({{"scene", "collision"}});
    ASSERT_EQ(first.wait_for(finished, state_is("succeeded"), std::chrono::seconds(20))
                  .value("state", ""),
              "succeeded");
    finished_etag = first.client()
                        .Get(("/v1/jobs/" + finished + "/result.h5").c_str())
                        ->get_header_value("ETag");
    interrupted = first.submit({{"scene", "collision"}, {"name", "slow"}});
    const json running = first.wait_for(
        interrupted,
        [](const json& j) { return j.value("state", "") == "running" && j.value("step", 0) > 0; },
        std::chrono::seconds(20));
    ASSERT_EQ(running.value("state", ""), "running");
    EXPECT_EQ(first.stop(SIGKILL), -SIGKILL);
  }
  // The orphaned run got SIGTERM from the kernel and checkpoints.
  ASSERT_TRUE(eventually([&] { return fs::exists(data / "jobs" / interrupted / "checkpoint.h5"); },
                         std::chrono::seconds(10)));

  ServeProcess second(data, fake, dir.path() / "serve2.log");
  const json resumed =
      second.wait_for(interrupted, state_is("succeeded"), std::chrono::seconds(30));
  ASSERT_EQ(resumed.value("state", ""), "succeeded")
      << resumed.dump() << read_text(dir.path() / "serve2.log");
  EXPECT_EQ(resumed["attempt"], 2);
  const std::string log = second.client().Get(("/v1/jobs/" + interrupted + "/log").c_str())->body;
  EXPECT_NE(log.find("daemon_restart"), std::string::npos) << log;
  EXPECT_NE(log.find("fake run done (resume=yes)"), std::string::npos) << log;

  // Nothing that had finished is lost.
  const json kept = second.job(finished);
  EXPECT_EQ(kept.value("state", ""), "succeeded");
  auto file = second.client().Get(("/v1/jobs/" + finished + "/result.h5").c_str());
  ASSERT_TRUE(file);
  EXPECT_EQ(file->status, 200);
  EXPECT_EQ(file->get_header_value("ETag"), finished_etag);
  EXPECT_EQ(second.stop(SIGTERM), 0);
}

TEST(Restart, SigtermStopsGracefullyAndTheNextStartContinues) {
  TempDir dir;
  const fs::path fake = install_fake_run(dir.path());
  const fs::path data = dir.path() / "data";
  std::string id;
  {
    ServeProcess first(data, fake, dir.path() / "serve1.log");
    id = first.submit({{"scene", "collision"}, {"name", "slow"}});
    ASSERT_EQ(first.wait_for(id, state_is("running"), std::chrono::seconds(20)).value("state", ""),
              "running");
    ASSERT_TRUE(eventually([&] { return fs::exists(data / "jobs" / id / "progress.json"); },
                           std::chrono::seconds(10)));
    EXPECT_EQ(first.stop(SIGTERM), 0) << read_text(dir.path() / "serve1.log");
  }
  {
    storage::JobStore store(data / "jobs.sqlite");
    const auto job = store.get(id);
    ASSERT_TRUE(job);
    EXPECT_EQ(job->state, storage::JobState::kQueued);
    EXPECT_TRUE(job->resume);
  }
  ServeProcess second(data, fake, dir.path() / "serve2.log");
  const json j = second.wait_for(id, state_is("succeeded"), std::chrono::seconds(30));
  EXPECT_EQ(j.value("state", ""), "succeeded") << j.dump();
  EXPECT_EQ(second.stop(SIGTERM), 0);
}

// The same with the real solver: a settling run killed with its daemon resumes from the
// checkpoint it wrote on SIGTERM and finishes with a finalized result.h5.
TEST(Restart, TheRealSolverResumesFromItsCheckpointAfterKillDashNine) {
  TempDir dir;
  const fs::path data = dir.path() / "data";
  std::string id;
  {
    ServeProcess first(data, {}, dir.path() / "serve1.log");
    // Long enough (~7 s of wall time here) that it cannot finish before the kill.
    id = first.submit({{"scene", "settling"}, {"numerics", {{"duration", 6.0}}}});
    const json running = first.wait_for(
        id, [](const json& j) { return j.value("state", "") != "queued" && j.value("step", 0) > 0; },
        std::chrono::seconds(30));
    ASSERT_EQ(running.value("state", ""), "running") << running.dump();
    EXPECT_EQ(first.stop(SIGKILL), -SIGKILL);
  }
  ASSERT_TRUE(eventually([&] { return fs::exists(data / "jobs" / id / "checkpoint.h5"); }, std::chrono::seconds(15)))
      << read_text(data / "jobs" / id / "job.log");
  ServeProcess second(data, {}, dir.path() / "serve2.log");
  const json done = second.wait_for(
      id, [](const json& j) { const std::string s = j.value("state", ""); return s == "succeeded" || s == "failed"; },
      std::chrono::seconds(60));
  ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump() << "\n" << read_text(data / "jobs" / id / "job.log");
  EXPECT_EQ(done["attempt"], 2);
  EXPECT_NE(read_text(data / "jobs" / id / "job.log").find("(resuming)"), std::string::npos);
  auto head = second.client().Get(("/v1/jobs/" + id + "/result.h5").c_str(), {{"Range", "bytes=0-7"}});
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 206);
  EXPECT_EQ(head->body, std::string("\x89HDF\r\n\x1a\n", 8));
  EXPECT_EQ(second.stop(SIGTERM), 0);
}

}  // namespace
}  // namespace saltus::testing
