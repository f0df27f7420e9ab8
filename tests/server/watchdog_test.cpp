// The watchdog on progress heartbeats (server/watchdog.hpp): a run that stops reporting,
// here one stopped with SIGSTOP, fails with the reason `stalled` after the configured
// silence, and its checkpoint stays; a run that keeps reporting is left alone.
#include "server/watchdog.hpp"

#include "tests/server/test_support.hpp"
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <thread>

#include "storage/atomic_file.hpp"

namespace saltus::testing {
namespace {

using namespace std::chrono_literals;

// A stand-in run that writes a checkpoint, records its pid, then beats (rewrites its
// progress file) every 0.1 s for `beats` times and finishes. The job's name is the count.
constexpr const char* kBeatingRun = R"sh(#!/bin/sh
cfg="$1"; out="$3"; prog="$5"
beats=$(sed -n 's/.*"name": *"\([0-9]*\)".*/\1/p' "$cfg" | head -n 1)
echo checkpoint > "$out/checkpoint.h5"
echo $$ > "$out/pid"
i=0
while [ $i -lt "$beats" ]; do
  i=$((i+1))
  printf '{"fraction":0.%02d,"simulated_time":0,"step":%s,"wall_seconds":0,"eta_seconds":null}' $((i % 100)) $i > "$prog.tmp" && mv "$prog.tmp" "$prog"
  sleep 0.1
done
echo result > "$out/result.h5"
echo '{"scene":"collision"}' > "$out/summary.json"
exit 0
)sh";

TestServer beating_server(std::chrono::milliseconds stall_timeout) {
  return TestServer([stall_timeout](saltus::server::DaemonOptions& o) {
    const fs::path script = o.data_dir.parent_path() / "beating_run.sh";
    fs::create_directories(script.parent_path());
    write_text(script, kBeatingRun);
    o.worker_command = {"/bin/sh", script.string()};
    o.stall_timeout = stall_timeout;
  });
}

TEST(Watchdog, AStoppedRunFailsAsStalledAndKeepsItsCheckpoint) {
  TestServer s = beating_server(1000ms);
  const std::string id = s.submit_ok({{"scene", "collision"}, {"name", "600"}});
  const fs::path pid_file = s.job_dir(id) / "pid";
  ASSERT_TRUE(
      eventually([&] { return fs::exists(pid_file) && !read_text(pid_file).empty(); }, 10s));
  const pid_t pid = std::stoi(read_text(pid_file));
  ASSERT_EQ(::kill(pid, SIGSTOP), 0);
  const auto stopped_at = std::chrono::steady_clock::now();
  const json job = s.wait_for_state(id, "failed", 20s);
  const auto took = std::chrono::steady_clock::now() - stopped_at;
  EXPECT_EQ(job.value("state", ""), "failed") << job.dump();
  ASSERT_TRUE(job.contains("error") && job["error"].is_object()) << job.dump();
  EXPECT_EQ(job["error"].value("code", ""), "stalled");
  EXPECT_NE(job["error"].value("message", "").find("no progress heartbeat for 1 s"),
            std::string::npos)
      << job.dump();
  EXPECT_MATCHES_OPENAPI("Job", job);
  EXPECT_GE(took, 900ms);
  EXPECT_LT(took, 10s);
  EXPECT_EQ(read_text(s.job_dir(id) / "checkpoint.h5"), "checkpoint\n");
  EXPECT_NE(::kill(pid, 0), 0) << "the stopped run is still alive";
  EXPECT_NE(read_text(s.job_dir(id) / "job.log").find("watchdog: no progress heartbeat"),
            std::string::npos);
}

TEST(Watchdog, ARunThatKeepsBeatingOutlivesTheSilence) {
  TestServer s = beating_server(1000ms);
  // 25 beats 0.1 s apart: 2.5 s of work, more than twice the allowed silence.
  const std::string id = s.submit_ok({{"scene", "collision"}, {"name", "25"}});
  const json job = s.wait_for_state(id, "succeeded", 20s);
  EXPECT_EQ(job.value("state", ""), "succeeded") << job.dump();
}

TEST(Watchdog, SilenceCountsFromTheLastChangeOfTheHeartbeatFile) {
  TempDir dir;
  const fs::path beat = dir.path() / "progress.json";
  const auto t0 = std::chrono::steady_clock::now();
  saltus::server::HeartbeatWatchdog dog(beat, 1000ms, t0);
  EXPECT_FALSE(dog.observe(t0 + 500ms));  // no file yet: no heartbeat
  EXPECT_FALSE(dog.expired(t0 + 900ms));
  EXPECT_TRUE(dog.expired(t0 + 1100ms));  // a run that never reports is caught too
  saltus::storage::write_file_atomically(beat, "{\"step\":1}");
  EXPECT_TRUE(dog.observe(t0 + 1100ms));
  EXPECT_FALSE(dog.expired(t0 + 2000ms));
  EXPECT_FALSE(dog.observe(t0 + 2000ms));  // the same file: no new beat
  EXPECT_TRUE(dog.expired(t0 + 2200ms));
  saltus::storage::write_file_atomically(beat, "{\"step\":1}");  // same text, new file
  EXPECT_TRUE(dog.observe(t0 + 2200ms));
  EXPECT_FALSE(dog.expired(t0 + 3000ms));
  saltus::server::HeartbeatWatchdog off(beat, 0ms, t0);
  EXPECT_FALSE(off.expired(t0 + std::chrono::hours(24)));
}

TEST(Watchdog, TimeARunWaitsForACoreIsNotSilence) {
  TempDir dir;
  const fs::path beat = dir.path() / "progress.json";
  const auto t0 = std::chrono::steady_clock::now();
  using saltus::server::ProcessTimes;
  // Runnable throughout but given 0.1 s of CPU in 60 s (a busy machine, nice 19): not stalled.
  saltus::server::HeartbeatWatchdog starved(beat, 1000ms, t0);
  for (int k = 0; k <= 60; ++k)
    starved.observe(t0 + k * 1000ms, ProcessTimes{'R', 0.1 * k / 60.0});
  EXPECT_FALSE(starved.expired(t0 + 60s)) << starved.quiet_for(t0 + 60s).count() << " ms";
  EXPECT_LT(starved.quiet_for(t0 + 60s), 1000ms);
  // Runnable and running (a core's worth of CPU each second) without a beat: it spins.
  saltus::server::HeartbeatWatchdog spinning(beat, 1000ms, t0);
  for (int k = 0; k <= 3; ++k) spinning.observe(t0 + k * 1000ms, ProcessTimes{'R', 1.0 * k});
  EXPECT_TRUE(spinning.expired(t0 + 3s));
  // Stopped (SIGSTOP) or blocked: every second counts, whatever its CPU.
  saltus::server::HeartbeatWatchdog stopped(beat, 1000ms, t0);
  for (int k = 0; k <= 3; ++k) stopped.observe(t0 + k * 1000ms, ProcessTimes{'T', 0.0});
  EXPECT_TRUE(stopped.expired(t0 + 3s));
  // A heartbeat ends the silence and what was waited with it.
  saltus::storage::write_file_atomically(beat, "{\"step\":1}");
  EXPECT_TRUE(starved.observe(t0 + 61s, ProcessTimes{'R', 0.1}));
  EXPECT_FALSE(starved.expired(t0 + 61s + 900ms));
  EXPECT_TRUE(starved.expired(t0 + 61s + 1100ms));
}

TEST(Watchdog, ProcessTimesComeFromProc) {
  // This process runs while it asks, and its CPU time grows with work.
  const auto before = saltus::server::read_process_times(::getpid());
  ASSERT_TRUE(before.has_value());
  EXPECT_EQ(before->state, 'R');
  // (Work until it has, within 20 s: a busy machine gives this test little of a core.)
  volatile double x = 0.0;
  std::optional<saltus::server::ProcessTimes> after;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  do {
    for (int k = 0; k < 1000000; ++k) x = x + 1.0;
    after = saltus::server::read_process_times(::getpid());
    ASSERT_TRUE(after.has_value());
  } while (after->cpu_seconds < before->cpu_seconds + 0.1 &&
           std::chrono::steady_clock::now() < deadline);
  EXPECT_GE(after->cpu_seconds, before->cpu_seconds + 0.1);
  // A child that sleeps, then is stopped.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::execlp("sleep", "sleep", "30", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  std::this_thread::sleep_for(200ms);
  const auto sleeping = saltus::server::read_process_times(child);
  ASSERT_TRUE(sleeping.has_value());
  EXPECT_EQ(sleeping->state, 'S');
  ::kill(child, SIGSTOP);
  std::this_thread::sleep_for(100ms);
  const auto stopped = saltus::server::read_process_times(child);
  ASSERT_TRUE(stopped.has_value());
  EXPECT_EQ(stopped->state, 'T');
  ::kill(child, SIGKILL);
  ::waitpid(child, nullptr, 0);
  EXPECT_FALSE(saltus::server::read_process_times(child).has_value());
}

}  // namespace
}  // namespace saltus::testing
