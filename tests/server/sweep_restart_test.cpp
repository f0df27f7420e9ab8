// A sweep survives a daemon killed with SIGKILL (docs/sweeps.md "Restart"): `saltus serve`
// as a real process with the stand-in run of test_support.hpp (name "slow": checkpoints on
// the SIGTERM its daemon's death sends, finishes at once with --resume), killed while the
// first children run and the others wait in the queue, then started again on the same data
// folder.
#include <set>

#include "tests/server/serve_process.hpp"
#include <signal.h>

namespace saltus::testing {
namespace {

TEST(SweepRestart, KillDashNineMidSweepThenTheSweepCompletesWithNoChildLostOrDuplicated) {
  TempDir dir;
  const fs::path data = dir.path() / "data";
  const fs::path fake = install_fake_run(dir.path());
  std::string id;
  std::set<std::string> children;
  std::vector<std::string> running;
  {
    ServeProcess first(data, fake, dir.path() / "serve1.log");
    // The first two points are slow (the workers take them first), the other two quick and
    // still queued when the daemon dies.
    const nlohmann::ordered_json body = {
        {"base", {{"scene", "collision"}}},
        {"axes", {{"name", {"slow", "quick"}}, {"collision.speed", {0.5, 1.0}}}}};
    auto res = first.client().Post("/v1/sweeps", body.dump(), "application/json");
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 202) << res->body;
    const json sw = json::parse(res->body);
    id = sw["id"];
    for (const json& c : sw["children"]) children.insert(c["id"].get<std::string>());
    ASSERT_EQ(children.size(), 4u);
    // Two children in their run loop (past step 0: the stand-in has set its SIGTERM trap).
    ASSERT_TRUE(eventually(
        [&] {
          running.clear();
          for (const std::string& c : children) {
            const json j = first.get("/v1/jobs/" + c);
            if (j.value("state", "") == "running" && j.value("step", 0) > 0) running.push_back(c);
          }
          return running.size() == 2;
        },
        std::chrono::seconds(20)))
        << first.get("/v1/sweeps/" + id).dump();
    EXPECT_EQ(first.stop(SIGKILL), -SIGKILL);
  }
  // The orphaned runs got SIGTERM from the kernel and checkpoint.
  for (const std::string& c : running)
    ASSERT_TRUE(eventually([&] { return fs::exists(data / "jobs" / c / "checkpoint.h5"); },
                           std::chrono::seconds(10)));
  ServeProcess second(data, fake, dir.path() / "serve2.log");
  json done;
  eventually(
      [&] {
        done = second.get("/v1/sweeps/" + id);
        return done.value("state", "") == "succeeded" || done.value("state", "") == "failed";
      },
      std::chrono::seconds(60));
  ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump() << read_text(dir.path() / "serve2.log");
  // The same four children, each run to success once more at most, and no other job.
  std::set<std::string> after;
  for (const json& c : done["children"]) after.insert(c["id"].get<std::string>());
  EXPECT_EQ(after, children);
  const json jobs = second.get("/v1/jobs");
  EXPECT_EQ(jobs["jobs"].size(), 4u) << jobs.dump();
  int resumed = 0;
  for (const json& j : jobs["jobs"]) {
    EXPECT_TRUE(children.count(j["id"].get<std::string>()));
    EXPECT_EQ(j["state"], "succeeded");
    EXPECT_LE(j["attempt"].get<int>(), 2);
    resumed += j["attempt"].get<int>() == 2;
  }
  EXPECT_EQ(resumed, 2);  // the two that ran when the daemon died
  const json table = second.get("/v1/sweeps/" + id + "/table");
  EXPECT_TRUE(table.value("complete", false)) << table.dump();
  EXPECT_EQ(second.stop(SIGTERM), 0);
}

}  // namespace
}  // namespace saltus::testing
