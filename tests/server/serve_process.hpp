// `saltus serve --port 0 --data DATA ...` as a real process for the restart tests (SIGKILL,
// SIGTERM, a second daemon on the same data folder), with a real httplib::Client. Its
// standard output and error are appended to a log file; the port is read from the daemon's
// "listening on http://127.0.0.1:PORT" line there.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "tests/server/test_support.hpp"
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>

namespace saltus::testing {

class ServeProcess {
 public:
  // The local backend's options of the restart tests: two workers, 3 s of cancel grace.
  static std::vector<std::string> local_options() {
    return {"--workers", "2", "--cancel-grace", "3"};
  }

  // `fake_run`: the stand-in run of test_support.hpp as SALTUS_WORKER_COMMAND; empty, the
  // real `saltus run`. `options` follow `serve --port 0 --data DATA`.
  ServeProcess(const fs::path& data, const fs::path& fake_run, const fs::path& log,
               const std::vector<std::string>& options = local_options()) {
    std::vector<std::string> args = {SALTUS_BINARY, "serve",  "--port",
                                     "0",           "--data", data.string()};
    args.insert(args.end(), options.begin(), options.end());
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      if (fake_run.empty())
        ::unsetenv("SALTUS_WORKER_COMMAND");
      else
        ::setenv("SALTUS_WORKER_COMMAND", ("/bin/sh " + fake_run.string()).c_str(), 1);
      ::execv(SALTUS_BINARY, argv.data());
      ::_exit(127);
    }
    const std::string marker = "listening on http://127.0.0.1:";
    const bool up = eventually(
        [&] {
          const std::string text = read_text(log);
          const auto at = text.rfind(marker);
          if (at == std::string::npos || text.find('\n', at) == std::string::npos) return false;
          port_ = std::stoi(text.substr(at + marker.size()));
          return true;
        },
        std::chrono::seconds(20));
    EXPECT_TRUE(up) << read_text(log);
    client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
    client_->set_read_timeout(10);
  }
  ~ServeProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  ServeProcess(const ServeProcess&) = delete;
  ServeProcess& operator=(const ServeProcess&) = delete;

  // Signals the daemon and waits for it; returns its exit status (or -signal).
  int stop(int sig, std::chrono::seconds timeout = std::chrono::seconds(20)) {
    ::kill(pid_, sig);
    int status = 0;
    const bool ended =
        eventually([&] { return ::waitpid(pid_, &status, WNOHANG) == pid_; }, timeout);
    EXPECT_TRUE(ended);
    if (!ended) return -1000;
    pid_ = 0;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  }
  httplib::Client& client() { return *client_; }
  // The body of a 200 answer to GET `path`; an empty object otherwise.
  json get(const std::string& path) {
    auto res = client_->Get(path.c_str());
    return res && res->status == 200 ? json::parse(res->body) : json::object();
  }
  json job(const std::string& id) { return get("/v1/jobs/" + id); }
  // Polls the job until `done` holds of it or `timeout` passes; returns its last status.
  json wait_for(const std::string& id, const std::function<bool(const json&)>& done,
                std::chrono::seconds timeout) {
    json j;
    eventually(
        [&] {
          j = job(id);
          return done(j);
        },
        timeout);
    return j;
  }
  // POST /v1/jobs; the new job's id (fails the test unless it answers 202).
  std::string submit(const json& config) {
    auto res = client_->Post("/v1/jobs", config.dump(), "application/json");
    EXPECT_TRUE(res && res->status == 202) << (res ? res->body : "no answer");
    return res && res->status == 202 ? json::parse(res->body).value("id", "") : "";
  }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  std::unique_ptr<httplib::Client> client_;
};

}  // namespace saltus::testing
