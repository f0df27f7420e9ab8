// HeartbeatWatchdog: notices a job whose run has gone silent. The run rewrites its progress
// file about once a second (cli/run_command.cpp, by temp file and rename), so every
// heartbeat gives the file a new inode and modification time. A run that is stopped
// (SIGSTOP, a debugger) or hung writes none; once `silence` passes without a new heartbeat,
// expired() says so and the worker kills the run and fails the job with the reason
// `stalled`, keeping its folder (checkpoint and partial result) as they are.
//
// The silence counts from the start of the attempt until the first heartbeat, so a run
// that never reports is caught too. A zero silence turns the watchdog off.
//
// Time the run spends runnable but waiting for a core does not count: on a machine
// oversubscribed by other work, or under a low priority (nice), a run can go minutes of
// wall time without the CPU it needs for its next heartbeat, and is not stalled. Given the
// run's process times at each look (/proc/<pid>/stat), an interval in which the run was
// runnable counts only as far as the run used CPU in it; a stopped, blocked or sleeping
// run counts every second, and a run that spins without reporting counts its CPU time.
// Not thread-safe: one worker thread owns one watchdog per attempt.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>

#include <sys/types.h>

namespace saltus::server {

// A process's scheduling state and the CPU time its threads have used.
struct ProcessTimes {
  char state = '?';  // R runnable or running, S sleeping, D blocked, T stopped, Z zombie ...
  double cpu_seconds = 0.0;  // user + system
};
// Reads them from /proc/<pid>/stat; nullopt when the process is gone or unreadable.
std::optional<ProcessTimes> read_process_times(pid_t pid);

class HeartbeatWatchdog {
 public:
  using Clock = std::chrono::steady_clock;

  HeartbeatWatchdog(std::filesystem::path heartbeat_file, std::chrono::milliseconds silence,
                    Clock::time_point started = Clock::now());

  // Looks at the heartbeat file; a changed one resets the silence. Returns true when it
  // changed. `process`: the run's times now, so that time it waited for a core while
  // runnable is not counted as silence (file comment).
  bool observe(Clock::time_point now = Clock::now(),
               std::optional<ProcessTimes> process = std::nullopt);
  // No heartbeat for longer than the allowed silence (never when the watchdog is off).
  bool expired(Clock::time_point now = Clock::now()) const;
  std::chrono::milliseconds silence() const { return silence_; }
  // Since the last heartbeat (or the start of the attempt), less the time the run waited
  // for a core.
  std::chrono::milliseconds quiet_for(Clock::time_point now = Clock::now()) const;

 private:
  struct Beat {
    std::uint64_t inode = 0;
    std::int64_t mtime_ns = -1;
    std::int64_t size = -1;
    bool operator==(const Beat&) const = default;
  };
  std::filesystem::path file_;
  std::chrono::milliseconds silence_;
  Beat last_;
  Clock::time_point last_change_;
  // Runnable but not running, since the last heartbeat; the previous look with times.
  Clock::duration waited_{};
  std::optional<Clock::time_point> last_look_;
  ProcessTimes last_times_;
};

}  // namespace saltus::server
