// `saltus submit | status | wait | fetch` against a real daemon (in-process, port 0, with
// the stand-in run of tests/server/test_support.hpp).
#include "tests/cli/saltus_command.hpp"
#include "tests/server/test_support.hpp"
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "server/http_api.hpp"

namespace saltus::testing {
namespace {

TEST(ClientCommands, SubmitWaitStatusAndFetch) {
  TestServer s;
  const std::string server = " --server http://127.0.0.1:" + std::to_string(s.port);
  write_text(s.dir.path() / "job.json", R"({"scene": "collision", "name": "fast"})");
  const CommandOutput submitted =
      run_saltus("submit " + (s.dir.path() / "job.json").string() + server);
  ASSERT_EQ(submitted.status, 0) << submitted.text;
  const std::string id = submitted.text.substr(0, submitted.text.find('\n'));
  ASSERT_TRUE(server::valid_job_id(id)) << submitted.text;

  const CommandOutput waited = run_saltus("wait " + id + server);
  EXPECT_EQ(waited.status, 0) << waited.text;
  EXPECT_NE(waited.text.find(id + " succeeded"), std::string::npos) << waited.text;

  const CommandOutput status = run_saltus("status " + id + server);
  EXPECT_EQ(status.status, 0);
  EXPECT_EQ(json::parse(status.text)["state"], "succeeded");

  const fs::path out = s.dir.path() / "fetched";
  const CommandOutput fetched = run_saltus("fetch " + id + " --out " + out.string() + server);
  ASSERT_EQ(fetched.status, 0) << fetched.text;
  EXPECT_EQ(read_text(out / (id + ".h5")), read_text(s.job_dir(id) / "result.h5"));
  EXPECT_EQ(json::parse(read_text(out / (id + ".summary.json")))["job_id"], id);
}

TEST(ClientCommands, FetchResumesAPartialDownload) {
  TestServer s;
  const std::string id = s.submit_ok({{"scene", "collision"}});
  s.wait_for_state(id, "succeeded");
  const std::string file = read_text(s.job_dir(id) / "result.h5");
  const fs::path out = s.dir.path() / "fetched";
  fs::create_directories(out);
  // A download broken off after 1000 bytes, with the ETag it was started under.
  write_text(out / (id + ".h5.part"), file.substr(0, 1000));
  write_text(out / (id + ".h5.part.etag"),
             s.client->Get(("/v1/jobs/" + id + "/result.h5").c_str())->get_header_value("ETag"));
  const CommandOutput fetched = run_saltus("fetch " + id + " --out " + out.string() +
                                           " --server http://127.0.0.1:" + std::to_string(s.port));
  ASSERT_EQ(fetched.status, 0) << fetched.text;
  EXPECT_EQ(read_text(out / (id + ".h5")), file);
}

TEST(ClientCommands, InvalidConfigAndFailedJobSetTheExitStatus) {
  TestServer s;
  const std::string server = " --server http://127.0.0.1:" + std::to_string(s.port);
  write_text(s.dir.path() / "bad.json", R"({"scene": "collision", "material": {"cohesion": -1}})");
  const CommandOutput refused =
      run_saltus("submit " + (s.dir.path() / "bad.json").string() + server);
  EXPECT_EQ(refused.status, 2) << refused.text;
  EXPECT_NE(refused.text.find("/material/cohesion: must be >= 0"), std::string::npos)
      << refused.text;

  write_text(s.dir.path() / "fail.json", R"({"scene": "collision", "name": "fail"})");
  const CommandOutput failed =
      run_saltus("submit --wait " + (s.dir.path() / "fail.json").string() + server);
  EXPECT_EQ(failed.status, 1) << failed.text;
  EXPECT_NE(failed.text.find("simulation_failed"), std::string::npos) << failed.text;

  const CommandOutput unknown = run_saltus("status j_0123456789abcdef" + server);
  EXPECT_EQ(unknown.status, 1);
  EXPECT_NE(unknown.text.find("404"), std::string::npos);
}

TEST(ClientCommands, WaitShowsTheEtaAndATimeoutIsExitFour) {
  TestServer s;
  const std::string id = s.submit_ok({{"scene", "collision"}, {"name", "slow"}});
  s.wait_for_state(id, "running");
  const CommandOutput waited =
      run_saltus("wait " + id + " --timeout 2 --server http://127.0.0.1:" + std::to_string(s.port));
  EXPECT_EQ(waited.status, 4) << waited.text;
  EXPECT_NE(waited.text.find("running"), std::string::npos) << waited.text;
  EXPECT_NE(waited.text.find("eta 30 s"), std::string::npos) << waited.text;
  EXPECT_NE(waited.text.find("still running after 2 s"), std::string::npos) << waited.text;
}

TEST(ClientCommands, NoDaemonIsExitFiveAndAUsageErrorExitTwo) {
  // A port nobody listens on: bind one, note it, close it.
  int port = 0;
  {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof address;
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
    port = ntohs(address.sin_port);
    ::close(fd);
  }
  const CommandOutput unreachable =
      run_saltus("status j_0123456789abcdef --server http://127.0.0.1:" + std::to_string(port));
  EXPECT_EQ(unreachable.status, 5) << unreachable.text;
  EXPECT_NE(unreachable.text.find("is the daemon running"), std::string::npos) << unreachable.text;
  EXPECT_EQ(run_saltus("status").status, 2);                        // the id is required
  EXPECT_EQ(run_saltus("run job.json --out x --bogus").status, 2);  // an unknown option
  EXPECT_EQ(run_saltus("").status, 2);                              // no subcommand
}

TEST(ClientCommands, HelpShowsEveryDefaultAndTheExitCodes) {
  const CommandOutput help = run_saltus("--help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.text.find("Exit status: 0 ok, 1 job failed"), std::string::npos) << help.text;
  EXPECT_NE(help.text.find("5 server unreachable"), std::string::npos) << help.text;
  const CommandOutput serve = run_saltus("serve --help");
  EXPECT_EQ(serve.status, 0);
  // CLI11 2.1 shows a default as TYPE[:CHECK]=VALUE.
  for (const char* shown :
       {"INT=8080", "TEXT=127.0.0.1", "TEXT=./saltus-data", "=300", "=64", "TEXT=text",
        "--max-particles INT=2000000", "--max-queued INT=1000", "--cancel-grace FLOAT=10"})
    EXPECT_NE(serve.text.find(shown), std::string::npos) << shown << "\n" << serve.text;
  const CommandOutput client = run_saltus("wait --help");
  EXPECT_NE(client.text.find("=http://127.0.0.1:8080"), std::string::npos) << client.text;
}

// The real `saltus run` as the worker, so the sidecar is the real one.
TEST(ClientCommands, FetchDownloadsTheSidecarUnderANameThatMatchesItsH5) {
  TestServer s([](saltus::server::DaemonOptions& o) { o.worker_command = {SALTUS_BINARY, "run"}; });
  const std::string id = s.submit_ok({{"scene", "collision"}});
  ASSERT_EQ(s.wait_for_state(id, "succeeded", std::chrono::seconds(120)).value("state", ""),
            "succeeded");
  const fs::path out = s.dir.path() / "fetched";
  const CommandOutput fetched = run_saltus("fetch " + id + " --out " + out.string() +
                                           " --server http://127.0.0.1:" + std::to_string(s.port));
  ASSERT_EQ(fetched.status, 0) << fetched.text;
  EXPECT_NE(fetched.text.find((out / (id + ".xmf")).string()), std::string::npos) << fetched.text;
  const std::string xmf = read_text(out / (id + ".xmf"));
  EXPECT_NE(xmf.find(">" + id + ".h5:/particles/grains/position/value|"), std::string::npos) << xmf;
  EXPECT_EQ(xmf.find("result.h5"), std::string::npos) << xmf;
  EXPECT_EQ(read_text(out / (id + ".h5")), read_text(s.job_dir(id) / "result.h5"));
}

}  // namespace
}  // namespace saltus::testing
