// The daemon against hostile or careless clients, for real over 127.0.0.1: a second daemon
// on its data folder or port, long polls and slow headers that would take every thread,
// heads and bodies too large to hold, inputs that used to answer 500, the HTTP framing
// rules of RFC 9110/9112, job ownership, and the Prometheus names of /metrics
// (docs/operations.md, "Limits and security").
#include <atomic>
#include <cstdio>
#include <cstring>
#include <regex>
#include <set>
#include <vector>

#include "test_support.hpp"
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>

#include "server/data_lock.hpp"

namespace saltus::testing {
namespace {

using Clock = std::chrono::steady_clock;

// A plain TCP connection to the daemon, for requests httplib::Client cannot send.
class RawConnection {
 public:
  explicit RawConnection(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~RawConnection() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawConnection(const RawConnection&) = delete;
  RawConnection& operator=(const RawConnection&) = delete;
  RawConnection(RawConnection&& o) noexcept : fd_(o.fd_), connected_(o.connected_) { o.fd_ = -1; }

  bool connected() const { return connected_; }
  // Sends all of `data`; false once the peer has closed or reset.
  bool send(const std::string& data) {
    size_t sent = 0;
    while (sent < data.size()) {
      const ssize_t n = ::send(fd_, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return false;
      sent += static_cast<size_t>(n);
    }
    return true;
  }
  // Reads until the peer closes, `timeout` passes, or one complete answer (head + body by
  // Content-Length) has arrived.
  std::string receive(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
    std::string in;
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      if (complete(in)) break;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char buf[8192];
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) break;
      in.append(buf, static_cast<size_t>(n));
    }
    return in;
  }
  bool answered(std::chrono::milliseconds within) {
    pollfd p{fd_, POLLIN, 0};
    return ::poll(&p, 1, static_cast<int>(within.count())) > 0;
  }

 private:
  static bool complete(const std::string& in) {
    const auto end = in.find("\r\n\r\n");
    if (end == std::string::npos) return false;
    std::smatch m;
    const std::string head = in.substr(0, end);
    static const std::regex length(R"(\r\n[Cc]ontent-[Ll]ength: *(\d+))");
    if (!std::regex_search(head, m, length)) return true;
    return in.size() >= end + 4 + std::stoul(m[1].str());
  }
  int fd_ = -1;
  bool connected_ = false;
};

int status_of(const std::string& answer) {
  if (answer.compare(0, 9, "HTTP/1.1 ") != 0) return 0;
  return std::atoi(answer.substr(9, 3).c_str());
}

json body_of(const std::string& answer) {
  const auto end = answer.find("\r\n\r\n");
  if (end == std::string::npos) return json();
  return json::parse(answer.substr(end + 4), nullptr, false);
}

double seconds_for(const std::function<void()>& f) {
  const auto start = Clock::now();
  f();
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// /healthz and /readyz each answer 200 within a second, on fresh connections.
void expect_probes_answer_within_one_second(int port) {
  for (const char* path : {"/healthz", "/readyz"}) {
    httplib::Client probe("127.0.0.1", port);
    probe.set_connection_timeout(2);
    probe.set_read_timeout(2);
    const auto start = Clock::now();
    auto res = probe.Get(path);
    const double took = std::chrono::duration<double>(Clock::now() - start).count();
    ASSERT_TRUE(res) << path << " got no answer";
    EXPECT_EQ(res->status, 200) << path;
    EXPECT_LT(took, 1.0) << path;
  }
}

// A job that stays queued: one worker, held by a "slow" job.
std::string queued_job(TestServer& s) {
  s.submit_ok({{"scene", "collision"}, {"name", "slow"}});
  return s.submit_ok({{"scene", "collision"}, {"name", "waiting"}});
}

// ---------------------------------------------------------------- exclusivity

TEST(Exclusivity, SecondDaemonOnTheSameDataFolderIsRefusedNamingTheHolder) {
  TestServer s([](auto& o) { o.workers = 1; });
  const std::string running = s.submit_ok({{"scene", "collision"}, {"name", "slow"}});
  ASSERT_EQ(s.wait_for_state(running, "running")["state"], "running");
  saltus::server::DaemonOptions second = s.options;
  second.port = 0;
  try {
    saltus::server::Daemon intruder(second);
    FAIL() << "a second daemon opened the same data folder";
  } catch (const saltus::server::DataFolderBusy& e) {
    EXPECT_NE(std::string(e.what()).find("pid " + std::to_string(::getpid())), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(s.port)), std::string::npos)
        << e.what();
  }
  // The first daemon's job was not touched.
  EXPECT_EQ(s.job(running)["state"], "running");
  EXPECT_EQ(s.job(running)["attempt"], 1);
}

TEST(Exclusivity, SecondDaemonOnTheSamePortFailsToBind) {
  TestServer s;
  TempDir other;
  saltus::server::DaemonOptions second = s.options;
  second.data_dir = other.path() / "data";
  second.port = s.port;
  saltus::server::Daemon intruder(second);
  try {
    intruder.start();
    FAIL() << "a second daemon bound the port of the first (SO_REUSEPORT)";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("in use by pid " + std::to_string(::getpid())),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(s.client->Get("/healthz")->status, 200);
}

TEST(Exclusivity, SaltusServeOnABusyFolderExitsNonZeroNamingTheHolder) {
  TestServer s;
  const std::string command = std::string(SALTUS_BINARY) + " serve --port 0 --data " +
                              s.options.data_dir.string() + " 2>&1";
  FILE* pipe = ::popen(("timeout 30 " + command).c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, pipe)) out += buf;
  const int status = ::pclose(pipe);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0 && WEXITSTATUS(status) != 124) << out;
  EXPECT_NE(out.find("in use by another saltus daemon (pid " + std::to_string(::getpid())),
            std::string::npos)
      << out;
}

// ---------------------------------------------------------------- availability

TEST(Availability, ProbesAnswerWithinOneSecondUnderSixteenLongPolls) {
  TestServer s([](auto& o) { o.workers = 1; });
  const std::string id = queued_job(s);
  std::vector<std::thread> polls;
  std::atomic<int> answered{0};
  for (int i = 0; i < 16; ++i) {
    polls.emplace_back([&, i] {
      httplib::Client c("127.0.0.1", s.port);
      c.set_read_timeout(40);
      auto res = c.Get(("/v1/jobs/" + id + "?wait=30&n=" + std::to_string(i)).c_str());
      if (res) ++answered;
    });
  }
  ASSERT_TRUE(eventually(
      [&] {
        auto m = s.client->Get("/metrics");
        return m && m->body.find("saltus_http_long_polls 16\n") != std::string::npos;
      },
      std::chrono::seconds(10)));
  expect_probes_answer_within_one_second(s.port);
  s.stop();  // long polls answer at shutdown
  for (auto& t : polls) t.join();
  EXPECT_EQ(answered, 16);
}

TEST(Availability, LongPollsBeyondTheirShareAnswerAtOnce) {
  TestServer s([](auto& o) {
    o.workers = 1;
    o.max_long_polls = 2;
  });
  const std::string id = queued_job(s);
  std::vector<std::thread> polls;
  for (int i = 0; i < 2; ++i)
    polls.emplace_back([&] {
      httplib::Client c("127.0.0.1", s.port);
      c.set_read_timeout(40);
      c.Get(("/v1/jobs/" + id + "?wait=30").c_str());
    });
  ASSERT_TRUE(eventually(
      [&] {
        auto m = s.client->Get("/metrics");
        return m && m->body.find("saltus_http_long_polls 2\n") != std::string::npos;
      },
      std::chrono::seconds(10)));
  const auto start = Clock::now();
  auto third = s.client->Get(("/v1/jobs/" + id + "?wait=30").c_str());
  const double took = std::chrono::duration<double>(Clock::now() - start).count();
  ASSERT_TRUE(third);
  EXPECT_EQ(third->status, 200);
  EXPECT_LT(took, 1.0);
  s.stop();
  for (auto& t : polls) t.join();
}

TEST(Availability, ProbesAnswerWithinOneSecondUnder200SlowHeaderConnections) {
  TestServer s([](auto& o) { o.connections.header_timeout = std::chrono::milliseconds(3000); });
  std::vector<RawConnection> slow;
  for (int i = 0; i < 200; ++i) {
    slow.emplace_back(s.port);
    ASSERT_TRUE(slow.back().connected());
    ASSERT_TRUE(slow.back().send("GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: "));
  }
  expect_probes_answer_within_one_second(s.port);
  // Trickling on does not keep a connection: the head has header_timeout in all.
  for (int second = 0; second < 3; ++second) {
    for (auto& c : slow) c.send("a");
    std::this_thread::sleep_for(std::chrono::milliseconds(900));
  }
  const std::string answer = slow.front().receive(std::chrono::milliseconds(3000));
  EXPECT_EQ(status_of(answer), 408) << answer;
  auto metrics = s.client->Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("saltus_http_request_head_timeouts_total "), std::string::npos);
}

TEST(Availability, ConnectionsOverTheCapAreAnswered503AtOnce) {
  TestServer s([](auto& o) { o.connections.max_connections = 4; });
  std::vector<RawConnection> idle;
  for (int i = 0; i < 4; ++i) idle.emplace_back(s.port);
  ASSERT_TRUE(eventually(
      [&] {
        RawConnection probe(s.port);
        probe.send("GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n");
        return status_of(probe.receive(std::chrono::milliseconds(1000))) == 503;
      },
      std::chrono::seconds(5)));
  RawConnection over(s.port);
  over.send("GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n");
  const std::string answer = over.receive(std::chrono::milliseconds(1000));
  EXPECT_EQ(status_of(answer), 503) << answer;
  EXPECT_NE(answer.find("Retry-After: 1"), std::string::npos) << answer;
}

// ---------------------------------------------------------------- memory before limits

TEST(Limits, HeadWithTooManyLinesIsRefused431BeforeAuthentication) {
  TempDir tokens;
  write_text(tokens.path() / "tokens", "alice alice-secret-token\n");
  TestServer s([&](auto& o) { o.token_file = (tokens.path() / "tokens").string(); });
  RawConnection c(s.port);
  std::string head = "GET /v1/jobs HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < 500; ++i)
    head += "X-Filler-" + std::to_string(i) + ": " + std::string(100, 'a') + "\r\n";
  c.send(head + "\r\n");
  const std::string answer = c.receive();
  EXPECT_EQ(status_of(answer), 431) << answer.substr(0, 200);
  EXPECT_EQ(body_of(answer).value("type", ""), "urn:saltus:problem:header-fields-too-large");
}

TEST(Limits, MissingTokenIs401BeforeTheBodyIsRead) {
  TempDir tokens;
  write_text(tokens.path() / "tokens", "alice alice-secret-token\n");
  TestServer s([&](auto& o) { o.token_file = (tokens.path() / "tokens").string(); });
  RawConnection c(s.port);
  // The body is announced and never sent: only an answer from the head can come back.
  c.send("POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
         "Content-Length: 500000\r\n\r\n");
  const std::string answer = c.receive(std::chrono::milliseconds(2000));
  EXPECT_EQ(status_of(answer), 401) << answer;
  EXPECT_MATCHES_OPENAPI("Problem", body_of(answer));
}

TEST(Limits, EndlessHeadIsCutAtTheByteLimit) {
  TestServer s;
  RawConnection c(s.port);
  c.send("GET /healthz HTTP/1.1\r\nX-Big: ");
  bool refused = false;
  for (int i = 0; i < 1000 && !refused; ++i) {  // up to 8 MB, far over the limit
    if (!c.send(std::string(8192, 'a'))) refused = true;
    if (c.answered(std::chrono::milliseconds(0))) refused = true;
  }
  EXPECT_TRUE(refused);
  EXPECT_EQ(status_of(c.receive()), 431);
}

TEST(Limits, ContentLengthOverTheLimitIs413BeforeTheBody) {
  TestServer s;
  RawConnection c(s.port);
  c.send(
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Content-Length: 200000000\r\n\r\n");
  const std::string answer = c.receive(std::chrono::milliseconds(2000));
  EXPECT_EQ(status_of(answer), 413) << answer;
}

TEST(Limits, ChunkedBodyIsCutAtTheLimitWith413) {
  TestServer s;
  RawConnection c(s.port);
  c.send(
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Transfer-Encoding: chunked\r\n\r\n");
  const std::string chunk = "10000\r\n" + std::string(0x10000, ' ') + "\r\n";
  size_t sent = 0;
  while (sent < 200u * 1024 * 1024 && !c.answered(std::chrono::milliseconds(0))) {
    if (!c.send(chunk)) break;
    sent += 0x10000;
  }
  EXPECT_LT(sent, 8u * 1024 * 1024) << "the daemon kept reading past the limit";
  const std::string answer = c.receive();
  EXPECT_EQ(status_of(answer), 413) << answer.substr(0, 300);
}

TEST(Limits, GzipBodyIsLimitedOnItsInflatedSize) {
  TestServer s;
  // 64 MB of spaces after a brace (64 times the limit), gzip-compressed to about 60 kB.
  const fs::path gz = s.dir.path() / "body.gz";
  const std::string make =
      "{ printf '{'; head -c 64000000 /dev/zero | tr '\\0' ' '; } | gzip -1 -c > " + gz.string();
  ASSERT_EQ(std::system(make.c_str()), 0);
  const std::string body = read_text(gz);
  ASSERT_LT(body.size(), 1024u * 1024);
  auto res = s.client->Post("/v1/jobs", {{"Content-Encoding", "gzip"}}, body, "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 413) << res->body;
  EXPECT_EQ(json::parse(res->body)["type"], "urn:saltus:problem:body-too-large");
}

TEST(Limits, ContentEncodingOnARouteWithoutABodyIs415) {
  TestServer s;
  auto res = s.client->Post("/v1/jobs/j_0000000000000000/cancel", {{"Content-Encoding", "gzip"}},
                            std::string("x"), "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 415);
}

// ---------------------------------------------------------------- errors, never 500

TEST(Errors, InvalidUtf8InABodyIs400WithAPointer) {
  TestServer s;
  auto res = s.submit_raw(std::string("{\"scene\":\"splash\",\"name\":\"\xff\"}"));
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 400) << res->body;
  EXPECT_EQ(res->get_header_value("Content-Type"), "application/problem+json");
  const json body = json::parse(res->body);
  EXPECT_EQ(body["errors"][0]["path"], "/name");
  EXPECT_NE(body["detail"].get<std::string>().find("\\xff"), std::string::npos) << body.dump();
}

TEST(Errors, NumberOutOfDoubleRangeIs422AtItsField) {
  TestServer s;
  for (const char* number : {"1e999", "-1e999"}) {
    auto res = s.submit_raw(std::string("{\"scene\":\"collision\",\"material\":{\"cohesion\":") +
                            number + "}}");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 422) << res->body;
    const json body = json::parse(res->body);
    EXPECT_EQ(body["errors"][0]["path"], "/material/cohesion") << body.dump();
  }
  auto in_array = s.submit_raw("{\"scene\":\"collision\",\"a\":[1,2,{\"b\":[0,1e400]}]}");
  ASSERT_TRUE(in_array);
  EXPECT_EQ(json::parse(in_array->body)["errors"][0]["path"], "/a/2/b/1");
}

// ---------------------------------------------------------------- HTTP framing

TEST(Http, CancelWithNoBodyAndNoContentLengthIs202) {
  TestServer s([](auto& o) { o.workers = 1; });
  const std::string id = queued_job(s);
  RawConnection c(s.port);
  c.send("POST /v1/jobs/" + id + "/cancel HTTP/1.1\r\nHost: x\r\n\r\n");
  std::string answer;
  const double took = seconds_for([&] { answer = c.receive(std::chrono::milliseconds(4000)); });
  EXPECT_EQ(status_of(answer), 202) << answer;
  EXPECT_LT(took, 1.0);
  EXPECT_EQ(body_of(answer)["state"], "cancelled");
}

TEST(Http, InvalidRangeHeaderIsIgnoredAndAuthComesFirst) {
  TempDir tokens;
  write_text(tokens.path() / "tokens", "alice alice-secret-token\n");
  TestServer s([&](auto& o) { o.token_file = (tokens.path() / "tokens").string(); });
  httplib::Client anonymous("127.0.0.1", s.port);
  auto unauthorized = anonymous.Get("/v1/jobs", {{"Range", "items=0-3"}});
  ASSERT_TRUE(unauthorized);
  EXPECT_EQ(unauthorized->status, 401);
  httplib::Client alice("127.0.0.1", s.port);
  alice.set_bearer_token_auth("alice-secret-token");
  auto posted = alice.Post("/v1/jobs", json{{"scene", "collision"}}.dump(), "application/json");
  ASSERT_TRUE(posted);
  const std::string id = json::parse(posted->body)["id"];
  s.token = "alice-secret-token";
  s.client->set_bearer_token_auth(s.token.c_str());
  ASSERT_EQ(s.wait_for_state(id, "succeeded")["state"], "succeeded");
  for (const char* range : {"items=0-3", "bytes=9-1", "bytes=abc", "bytes=99999999999999999999-"}) {
    auto whole = alice.Get(("/v1/jobs/" + id + "/result.h5").c_str(), {{"Range", range}});
    ASSERT_TRUE(whole) << range;
    EXPECT_EQ(whole->status, 200) << range;
    EXPECT_EQ(whole->body.size(), 300000u) << range;
  }
}

// ---------------------------------------------------------------- ownership

// A daemon with three tokens: alice and bob, and ops, an admin; a client for each.
struct ThreeTokens {
  ThreeTokens()
      : s([this](auto& o) {
          write_text(tokens.path() / "tokens",
                     "# name token [admin]\nalice alice-secret-token\nbob bob-secret-token\n"
                     "ops ops-secret-token admin\n");
          o.token_file = (tokens.path() / "tokens").string();
          o.workers = 1;
        }),
        alice(as("alice-secret-token")),
        bob(as("bob-secret-token")),
        ops(as("ops-secret-token")) {}
  std::unique_ptr<httplib::Client> as(const char* token) {
    auto c = std::make_unique<httplib::Client>("127.0.0.1", s.port);
    c->set_bearer_token_auth(token);
    return c;
  }
  TempDir tokens;
  TestServer s;
  std::unique_ptr<httplib::Client> alice, bob, ops;
};

TEST(Ownership, OnlyTheOwnerOrAnAdminMayCancelOrDelete) {
  ThreeTokens t;
  TestServer& s = t.s;
  auto& alice = t.alice;
  auto& bob = t.bob;
  auto& ops = t.ops;
  auto first = alice->Post("/v1/jobs", json{{"scene", "collision"}, {"name", "slow"}}.dump(),
                           "application/json");
  auto second = alice->Post("/v1/jobs", json{{"scene", "collision"}}.dump(), "application/json");
  ASSERT_TRUE(first && second);
  const std::string running = json::parse(first->body)["id"];
  const std::string queued = json::parse(second->body)["id"];

  auto refused = bob->Post(("/v1/jobs/" + running + "/cancel").c_str());
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 403);
  EXPECT_EQ(json::parse(refused->body)["owner"], "alice");
  EXPECT_EQ(bob->Delete(("/v1/jobs/" + queued).c_str())->status, 403);
  EXPECT_NE(json::parse(alice->Get(("/v1/jobs/" + running).c_str())->body)["state"], "cancelling");

  EXPECT_EQ(alice->Post(("/v1/jobs/" + queued + "/cancel").c_str())->status, 202);
  EXPECT_EQ(ops->Post(("/v1/jobs/" + running + "/cancel").c_str())->status, 202);
  s.token = "ops-secret-token";
  s.client->set_bearer_token_auth(s.token.c_str());
  ASSERT_EQ(s.wait_for_state(running, "cancelled")["state"], "cancelled");
  EXPECT_EQ(bob->Delete(("/v1/jobs/" + running).c_str())->status, 403);
  EXPECT_EQ(alice->Delete(("/v1/jobs/" + running).c_str())->status, 204);
  EXPECT_EQ(ops->Delete(("/v1/jobs/" + queued).c_str())->status, 204);
}

TEST(Ownership, OnlyTheOwnerOrAnAdminMayCancelOrDeleteASweep) {
  ThreeTokens t;
  auto& alice = t.alice;
  auto& bob = t.bob;
  auto& ops = t.ops;
  const json request = {{"base", {{"scene", "collision"}, {"name", "slow"}}},
                        {"axes", {{"collision.speed", {0.5, 1.0}}}}};
  auto posted = alice->Post("/v1/sweeps", request.dump(), "application/json");
  ASSERT_TRUE(posted);
  ASSERT_EQ(posted->status, 202) << posted->body;
  const std::string id = json::parse(posted->body)["id"];

  auto refused = bob->Post(("/v1/sweeps/" + id + "/cancel").c_str());
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 403);
  EXPECT_EQ(json::parse(refused->body)["owner"], "alice");
  EXPECT_EQ(bob->Delete(("/v1/sweeps/" + id).c_str())->status, 403);
  // Reading stays open to every valid token.
  EXPECT_EQ(bob->Get(("/v1/sweeps/" + id).c_str())->status, 200);
  EXPECT_EQ(ops->Post(("/v1/sweeps/" + id + "/cancel").c_str())->status, 202);
  ASSERT_TRUE(eventually(
      [&] {
        auto got = alice->Get(("/v1/sweeps/" + id).c_str());
        return got && json::parse(got->body)["state"] == "cancelled";
      },
      std::chrono::seconds(20)));
  EXPECT_EQ(bob->Delete(("/v1/sweeps/" + id).c_str())->status, 403);
  EXPECT_EQ(alice->Delete(("/v1/sweeps/" + id).c_str())->status, 204);
}

TEST(Ownership, TokenFileWithABadLineIsRefusedWithoutItsSecret) {
  TempDir tokens;
  write_text(tokens.path() / "tokens", "alice one-secret extra words\n");
  saltus::server::DaemonOptions o;
  o.data_dir = tokens.path() / "data";
  o.port = 0;
  o.token_file = (tokens.path() / "tokens").string();
  try {
    saltus::server::Daemon d(o);
    FAIL() << "a malformed token file was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 1"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find("one-secret"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- metrics

TEST(Metrics, FollowPrometheusConventions) {
  TestServer s;
  const std::string id = s.submit_ok({{"scene", "collision"}});
  ASSERT_EQ(s.wait_for_state(id, "succeeded")["state"], "succeeded");
  std::string text;
  ASSERT_TRUE(eventually(
      [&] {
        text = s.client->Get("/metrics")->body;
        return text.find("saltus_jobs_finished_total{state=\"succeeded\"} 1\n") !=
               std::string::npos;
      },
      std::chrono::seconds(5)))
      << text;
  EXPECT_NE(text.find("# TYPE saltus_job_duration_seconds histogram\n"), std::string::npos);
  EXPECT_NE(text.find("saltus_job_duration_seconds_bucket{le=\"+Inf\"} 1\n"), std::string::npos);
  EXPECT_NE(text.find("saltus_job_duration_seconds_count 1\n"), std::string::npos);
  EXPECT_NE(text.find("saltus_jobs_finished_total{state=\"failed\"} 0\n"), std::string::npos);
  const std::regex rss(R"(\nprocess_resident_memory_bytes (\d+(\.\d+)?(e\+\d+)?)\n)");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(text, m, rss)) << text;
  EXPECT_GT(std::stod(m[1].str()), 1e6);
  EXPECT_TRUE(std::regex_search(text, std::regex(R"(\nprocess_open_fds [1-9]\d*\n)")));
  EXPECT_TRUE(std::regex_search(text, std::regex(R"(\nprocess_cpu_seconds_total [0-9.e+-]+\n)")));
  // Every counter ends in _total and every sample belongs to a declared family.
  std::istringstream lines(text);
  std::set<std::string> families;
  for (std::string line; std::getline(lines, line);) {
    std::smatch t;
    if (std::regex_match(line, t, std::regex(R"(# TYPE (\S+) (\S+))"))) {
      families.insert(t[1]);
      const std::string family = t[1];
      if (t[2] == "counter") {
        EXPECT_TRUE(family.size() > 6 && family.substr(family.size() - 6) == "_total") << line;
      }
      continue;
    }
    if (line.empty() || line[0] == '#') continue;
    std::string name = line.substr(0, line.find_first_of("{ "));
    for (const char* suffix : {"_bucket", "_sum", "_count"})
      if (!families.count(name) && name.size() > std::strlen(suffix) &&
          name.substr(name.size() - std::strlen(suffix)) == suffix)
        name = name.substr(0, name.size() - std::strlen(suffix));
    EXPECT_TRUE(families.count(name)) << line;
  }
}

// ---------------------------------------------------------------- listing

TEST(Listing, ListAnswersCarryEachJobWithItsConfigAndMatchTheDocument) {
  TestServer s;
  std::vector<std::string> ids;
  for (int i = 0; i < 3; ++i)
    ids.push_back(s.submit_ok({{"scene", "collision"}, {"name", "n" + std::to_string(i)}}));
  auto res = s.client->Get("/v1/jobs?limit=2");
  ASSERT_TRUE(res);
  const json list = json::parse(res->body);
  EXPECT_MATCHES_OPENAPI("JobList", list);
  ASSERT_EQ(list["jobs"].size(), 2u);
  EXPECT_EQ(list["jobs"][0]["id"], ids[2]);
  EXPECT_EQ(list["jobs"][0]["config"]["name"], "n2");
  EXPECT_EQ(list["jobs"][0]["config"], s.job(ids[2])["config"]);
  EXPECT_TRUE(list["next_cursor"].is_string());
  // A change to any job is in the next answer (answers are cached until one).
  const std::string fourth = s.submit_ok({{"scene", "collision"}, {"name", "n3"}});
  const json again = json::parse(s.client->Get("/v1/jobs?limit=2")->body);
  EXPECT_EQ(again["jobs"][0]["id"], fourth);
  ASSERT_EQ(s.wait_for_state(fourth, "succeeded")["state"], "succeeded");
  const json finished = json::parse(s.client->Get("/v1/jobs?limit=2")->body);
  EXPECT_EQ(finished["jobs"][0]["state"], "succeeded");
  ASSERT_EQ(s.client->Delete(("/v1/jobs/" + fourth).c_str())->status, 204);
  EXPECT_EQ(json::parse(s.client->Get("/v1/jobs?limit=2")->body)["jobs"][0]["id"], ids[2]);
}

TEST(Listing, BasicViewLeavesOutTheConfigAndKeepsEverythingElse) {
  TestServer s;
  const std::string id = s.submit_ok({{"scene", "collision"}, {"name", "lean"}});
  const json full = json::parse(s.client->Get("/v1/jobs?limit=1")->body);
  auto res = s.client->Get("/v1/jobs?limit=1&view=basic");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200);
  const json basic = json::parse(res->body);
  EXPECT_MATCHES_OPENAPI("JobList", basic);
  ASSERT_EQ(basic["jobs"].size(), 1u);
  const json& lean = basic["jobs"][0];
  EXPECT_FALSE(lean.contains("config"));
  // Every other field is there; those a worker may change meanwhile (the job runs) aside,
  // each has the full view's value.
  json without = full["jobs"][0];
  without.erase("config");
  for (const auto& [key, value] : without.items()) {
    ASSERT_TRUE(lean.contains(key)) << key;
    if (key == "id" || key == "name" || key == "scene" || key == "created_at" || key == "links") {
      EXPECT_EQ(lean[key], value) << key;
    }
  }
  EXPECT_EQ(lean.size(), without.size());
  EXPECT_EQ(lean["id"], id);
  const json again = json::parse(s.client->Get("/v1/jobs?limit=1&view=full")->body);
  EXPECT_EQ(again["jobs"][0]["config"], full["jobs"][0]["config"]);
  // Each view is cached apart: the full answer after the basic one still has the config.
  EXPECT_TRUE(json::parse(s.client->Get("/v1/jobs?limit=1")->body)["jobs"][0].contains("config"));
}

TEST(Listing, UnknownViewIsRefusedWithTheValuesThatExist) {
  TestServer s;
  auto res = s.client->Get("/v1/jobs?view=compact");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 400);
  const json problem = json::parse(res->body);
  EXPECT_NE(problem.value("detail", "").find("basic or full"), std::string::npos) << res->body;
}

}  // namespace
}  // namespace saltus::testing
