// `saltus sweep submit | status | wait | table | cancel` and `saltus list | cancel | log`
// against a real daemon (in-process, port 0, with the stand-in run of
// tests/server/test_support.hpp).
#include "tests/cli/saltus_command.hpp"
#include "tests/server/test_support.hpp"

namespace saltus::testing {
namespace {

std::string first_line(const std::string& text) {
  return text.substr(0, text.find('\n'));
}

TEST(SweepCommands, SubmitWaitStatusTableAndCancel) {
  TestServer s;
  const std::string server = " --server http://127.0.0.1:" + std::to_string(s.port);
  write_text(s.dir.path() / "sweep.json",
             R"({"base": {"scene": "collision"}, "axes": {"collision.speed": [0.5, 1.0]}, "seeds": 2})");
  const CommandOutput submitted =
      run_saltus("sweep submit " + (s.dir.path() / "sweep.json").string() + server);
  ASSERT_EQ(submitted.status, 0) << submitted.text;
  const std::string id = first_line(submitted.text);
  ASSERT_EQ(id.rfind("s_", 0), 0u) << submitted.text;

  const CommandOutput waited = run_saltus("sweep wait --quiet " + id + server);
  EXPECT_EQ(waited.status, 0) << waited.text;
  EXPECT_NE(waited.text.find(id + " succeeded"), std::string::npos) << waited.text;
  const CommandOutput status = run_saltus("sweep status " + id + server);
  ASSERT_EQ(status.status, 0);
  EXPECT_EQ(json::parse(status.text)["counts"]["succeeded"], 4);

  const fs::path csv = s.dir.path() / "table.csv";
  const CommandOutput table =
      run_saltus("sweep table --csv --out " + csv.string() + " " + id + server);
  ASSERT_EQ(table.status, 0) << table.text;
  const std::string text = read_text(csv);
  EXPECT_EQ(text.rfind("point,collision.speed,succeeded,expected,", 0), 0u) << text;
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 3);  // header and two points
  const CommandOutput as_json = run_saltus("sweep table " + id + server);
  ASSERT_EQ(as_json.status, 0);
  EXPECT_EQ(json::parse(as_json.text)["rows"].size(), 2u);

  // The job verbs on its children.
  const CommandOutput list = run_saltus("list --limit 10" + server);
  ASSERT_EQ(list.status, 0) << list.text;
  EXPECT_EQ(std::count(list.text.begin(), list.text.end(), '\n'), 4) << list.text;
  const std::string child = json::parse(status.text)["children"][0]["id"];
  const CommandOutput log = run_saltus("log " + child + server);
  EXPECT_EQ(log.status, 0);
  EXPECT_NE(log.text.find("fake run done"), std::string::npos) << log.text;

  // A slow sweep, cancelled: every child ends cancelled; a cancelled job stays so.
  write_text(s.dir.path() / "slow.json",
             R"({"base": {"scene": "collision", "name": "slow"}, "axes": {"collision.speed": [0.5, 1.0, 1.5]}})");
  const std::string slow =
      first_line(run_saltus("sweep submit " + (s.dir.path() / "slow.json").string() + server).text);
  const CommandOutput cancelled = run_saltus("sweep cancel " + slow + server);
  EXPECT_EQ(cancelled.status, 0) << cancelled.text;
  const CommandOutput after = run_saltus("sweep wait --quiet --timeout 30 " + slow + server);
  EXPECT_EQ(after.status, 1);  // not succeeded
  EXPECT_NE(after.text.find(slow + " cancelled"), std::string::npos) << after.text;
  const CommandOutput job_cancel = run_saltus("cancel " + child + server);
  EXPECT_EQ(job_cancel.status, 0) << job_cancel.text;
  EXPECT_NE(job_cancel.text.find("succeeded"), std::string::npos) << job_cancel.text;
}

TEST(SweepCommands, ABadPointExitsTwoAndPrintsItsPointer) {
  TestServer s;
  const std::string server = " --server http://127.0.0.1:" + std::to_string(s.port);
  write_text(s.dir.path() / "bad.json",
             R"({"base": {"scene": "collision"}, "axes": {"material.restitution": [0.5, 1.5]}})");
  const CommandOutput refused =
      run_saltus("sweep submit " + (s.dir.path() / "bad.json").string() + server);
  EXPECT_EQ(refused.status, 2) << refused.text;
  EXPECT_NE(refused.text.find("/axes/material.restitution/1"), std::string::npos) << refused.text;
  EXPECT_NE(refused.text.find("(point 1)"), std::string::npos) << refused.text;
  const CommandOutput unknown = run_saltus("sweep status s_0123456789abcdef" + server);
  EXPECT_EQ(unknown.status, 1);
  EXPECT_NE(unknown.text.find("404"), std::string::npos) << unknown.text;
}

TEST(SweepCommands, ExitCodesAreThoseOfTheJobVerbs) {
  TestServer s;
  const std::string server = " --server http://127.0.0.1:" + std::to_string(s.port);
  // A sweep whose child runs for a minute: `sweep wait --timeout` gives up with 4.
  write_text(s.dir.path() / "slow.json",
             R"({"base": {"scene": "collision", "name": "slow"}, "axes": {"seed": [1]}})");
  const CommandOutput submitted =
      run_saltus("sweep submit " + (s.dir.path() / "slow.json").string() + server);
  ASSERT_EQ(submitted.status, 0) << submitted.text;
  const std::string id = first_line(submitted.text);
  const CommandOutput waited = run_saltus("sweep wait " + id + " --timeout 1 --quiet" + server);
  EXPECT_EQ(waited.status, 4) << waited.text;
  EXPECT_EQ(run_saltus("sweep cancel " + id + server).status, 0);
  // No daemon at the address: 5, with the hint that names --server.
  const int port = s.port;
  s.daemon->stop();
  const std::string gone = " --server http://127.0.0.1:" + std::to_string(port);
  const CommandOutput status = run_saltus("sweep status " + id + gone);
  EXPECT_EQ(status.status, 5) << status.text;
  EXPECT_NE(status.text.find("is the daemon running"), std::string::npos) << status.text;
  EXPECT_EQ(run_saltus("list" + gone).status, 5);
  EXPECT_EQ(run_saltus("sweep table " + id + gone).status, 5);
}

}  // namespace
}  // namespace saltus::testing
