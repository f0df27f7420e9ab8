#include "server/watchdog.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/stat.h>
#include <unistd.h>

namespace saltus::server {

std::optional<ProcessTimes> read_process_times(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!in || !std::getline(in, line)) return std::nullopt;
  // "pid (comm) state ppid ..." where comm may hold spaces and parentheses: the fields
  // after the last ')' are state (3), then utime (14) and stime (15), in clock ticks.
  const auto close = line.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream fields(line.substr(close + 1));
  ProcessTimes t;
  std::string skip;
  long long utime = 0, stime = 0;
  fields >> t.state;
  for (int k = 4; k <= 13; ++k) fields >> skip;
  fields >> utime >> stime;
  if (!fields) return std::nullopt;
  const long ticks = ::sysconf(_SC_CLK_TCK);
  t.cpu_seconds = static_cast<double>(utime + stime) / static_cast<double>(ticks > 0 ? ticks : 100);
  return t;
}

HeartbeatWatchdog::HeartbeatWatchdog(std::filesystem::path heartbeat_file,
                                     std::chrono::milliseconds silence, Clock::time_point started)
    : file_(std::move(heartbeat_file)), silence_(silence), last_change_(started) {}

bool HeartbeatWatchdog::observe(Clock::time_point now, std::optional<ProcessTimes> process) {
  if (process) {
    if (last_look_ && now > *last_look_ && last_times_.state == 'R' && process->state == 'R') {
      // Runnable at both looks: what of the interval it did not run, it waited for a core.
      const auto interval = now - *last_look_;
      const auto ran = std::chrono::duration_cast<Clock::duration>(
          std::chrono::duration<double>(std::max(0.0, process->cpu_seconds -
                                                          last_times_.cpu_seconds)));
      if (ran < interval) waited_ += interval - ran;
    }
    last_look_ = now;
    last_times_ = *process;
  }
  struct stat st {};
  Beat beat;
  if (::stat(file_.c_str(), &st) == 0) {
    beat.inode = static_cast<std::uint64_t>(st.st_ino);
    beat.mtime_ns = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 +
                    static_cast<std::int64_t>(st.st_mtim.tv_nsec);
    beat.size = static_cast<std::int64_t>(st.st_size);
  }
  if (beat == last_) return false;
  last_ = beat;
  last_change_ = now;
  waited_ = {};
  return true;
}

bool HeartbeatWatchdog::expired(Clock::time_point now) const {
  return silence_.count() > 0 && quiet_for(now) > silence_;
}

std::chrono::milliseconds HeartbeatWatchdog::quiet_for(Clock::time_point now) const {
  return std::chrono::duration_cast<std::chrono::milliseconds>(now - last_change_ - waited_);
}

}  // namespace saltus::server
