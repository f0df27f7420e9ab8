#include "server/worker_pool.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include "server/watchdog.hpp"
#include "storage/disk_space.hpp"

namespace saltus::server {

namespace fs = std::filesystem;
using storage::JobState;

JobPaths job_paths(const fs::path& jobs_dir, const std::string& id) {
  JobPaths p;
  p.dir = jobs_dir / id;
  p.config = p.dir / "config.json";
  p.log = p.dir / "job.log";
  p.progress = p.dir / "progress.json";
  p.result = p.dir / "result.h5";
  p.result_partial = p.dir / "result.h5.partial";
  p.xmf = p.dir / "result.xmf";
  p.summary = p.dir / "summary.json";
  return p;
}

bool has_final_result(const JobPaths& paths) {
  std::error_code ec;
  if (!fs::is_regular_file(paths.result, ec) || !fs::is_regular_file(paths.summary, ec))
    return false;
  std::ifstream in(paths.summary);
  try {
    return nlohmann::json::parse(in).is_object();
  } catch (const std::exception&) {
    return false;  // torn or foreign: not the finalize step's file
  }
}

bool has_partial_result(const JobPaths& paths) {
  std::error_code ec;
  return !fs::exists(paths.result, ec) && fs::is_regular_file(paths.result_partial, ec);
}

void append_job_log(const fs::path& log, const std::string& line) {
  std::ofstream out(log, std::ios::app);
  out << "[saltus serve " << storage::JobStore::now() << "] " << line << "\n";
}

namespace {

// The final 8 KiB of a log.
std::string log_tail(const fs::path& log) {
  std::ifstream in(log, std::ios::binary);
  if (!in) return {};
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::streamoff>(in.tellg());
  const std::streamoff start = std::max<std::streamoff>(0, size - 8192);
  in.seekg(start);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The last non-empty line of a log, from its final 8 KiB (the child's reason for failing).
}  // namespace

std::string last_log_line(const fs::path& log) {
  const std::string tail = log_tail(log);
  if (tail.empty()) return {};
  std::istringstream lines(tail);
  std::string line, last;
  while (std::getline(lines, line)) {
    if (line.rfind("[saltus serve ", 0) == 0) continue;  // our own notes
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  }
  if (last.size() > 500) last = last.substr(0, 500);
  return last;
}

std::optional<storage::JobProgress> read_progress(const fs::path& file) {
  std::ifstream in(file);
  if (!in) return std::nullopt;
  try {
    const auto j = nlohmann::json::parse(in);
    storage::JobProgress p;
    p.fraction = std::clamp(j.value("fraction", 0.0), 0.0, 1.0);
    p.simulated_time = j.value("simulated_time", 0.0);
    p.step = j.value("step", std::int64_t{0});
    p.wall_seconds = j.value("wall_seconds", 0.0);
    if (j.contains("eta_seconds") && j["eta_seconds"].is_number())
      p.eta_seconds = j["eta_seconds"].get<double>();
    return p;
  } catch (const std::exception&) {
    return std::nullopt;  // a torn or foreign file: keep the last good progress
  }
}

namespace {

// Starts the child in its own process group with stdout and stderr on the log. Everything
// the child needs is prepared before fork(): between fork and exec a multi-threaded
// process may only make async-signal-safe calls.
pid_t spawn_child(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const int log_fd = ::open(log.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (log_fd < 0)
    throw std::runtime_error("cannot open job log " + log.string() + ": " + std::strerror(errno));
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(log_fd);
    throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    ::setpgid(0, 0);
    // SIGTERM when the daemon's worker thread dies (kill -9 of the daemon): the run
    // checkpoints and exits 3, and the next daemon resumes it.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);
    const int null_fd = ::open("/dev/null", O_RDONLY);
    if (null_fd >= 0) ::dup2(null_fd, 0);
    ::dup2(log_fd, 1);
    ::dup2(log_fd, 2);
    // The daemon's sockets and database must not leak into the child (a listening socket
    // held by an orphaned child would keep the port busy after a daemon crash).
    ::syscall(SYS_close_range, 3U, ~0U, 0U);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);  // the daemon blocks SIGTERM in its threads
    ::signal(SIGPIPE, SIG_DFL);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(log_fd);
  ::setpgid(pid, pid);  // also here, so kill(-pid) works before the child ran setpgid
  return pid;
}

std::string seconds_text(std::chrono::milliseconds ms) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", static_cast<double>(ms.count()) / 1000.0);
  return text;
}

std::string signal_text(int sig) {
  const char* name = ::strsignal(sig);
  return "signal " + std::to_string(sig) + (name ? std::string(" (") + name + ")" : std::string());
}

}  // namespace

WorkerPool::WorkerPool(storage::JobStore& store, WorkerOptions options,
                       std::function<void()> on_change)
    : store_(store), options_(std::move(options)), on_change_(std::move(on_change)) {}

WorkerPool::~WorkerPool() {
  shutdown();
}

void WorkerPool::start() {
  for (int i = 0; i < options_.workers; ++i) threads_.emplace_back([this] { worker_loop(); });
}

void WorkerPool::wake() {
  std::lock_guard lock(mutex_);
  ++wakeups_;  // counted, so a wake-up between a worker's look at the queue and its wait is not
               // lost
  cv_.notify_all();
}

void WorkerPool::cancel(const std::string& id) {
  std::lock_guard lock(mutex_);
  cancel_requests_.insert(id);
  cv_.notify_all();
}

void WorkerPool::shutdown() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    cv_.notify_all();
  }
  for (auto& t : threads_)
    if (t.joinable()) t.join();
  threads_.clear();
}

void WorkerPool::finish(const std::string& id, JobState state, const std::string& code,
                        const std::string& message) {
  try {
    store_.finish(id, state, code, message);
  } catch (const storage::StoreError& e) {
    if (!options_.space_reserve || !options_.space_reserve->release()) throw;
    spdlog::warn("job {}: the store could not write ({}); space reserve freed, trying again", id,
                 e.what());
    store_.finish(id, state, code, message);
  }
}

void WorkerPool::worker_loop() {
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      if (stopping_) return;
    }
    std::uint64_t seen = 0;
    {
      std::lock_guard lock(mutex_);
      seen = wakeups_;
    }
    if (options_.space_reserve) options_.space_reserve->refill(options_.min_free_bytes);
    std::optional<storage::JobRecord> job;
    try {
      job = store_.claim_next();
    } catch (const std::exception& e) {
      spdlog::error("worker: cannot claim a job: {}", e.what());
    }
    if (!job) {
      std::unique_lock lock(mutex_);
      // Woken by wake(); the timeout also picks up jobs queued by recovery.
      cv_.wait_for(lock, std::chrono::seconds(2), [&] { return stopping_ || wakeups_ != seen; });
      continue;
    }
    on_change_();
    ++busy_;
    const std::string id = job->id;
    try {
      run_job(*job);
    } catch (const std::exception& e) {
      spdlog::error("worker: job {} failed in the daemon: {}", id, e.what());
      try {
        const bool no_space = storage::is_no_space_error(e);
        finish(id, JobState::kFailed, no_space ? "no_space" : "worker_error", e.what());
      } catch (...) {
      }
      on_change_();
    }
    if (options_.on_job_end)
      if (const auto ended = store_.get(id)) options_.on_job_end(*ended);
    --busy_;
  }
}

void WorkerPool::run_job(storage::JobRecord job) {
  const JobPaths paths = job_paths(options_.jobs_dir, job.id);
  if (!storage::has_room(options_.jobs_dir, options_.min_free_bytes)) {
    const auto available = storage::available_bytes(options_.jobs_dir).value_or(0);
    spdlog::warn("job {}: not started, the data folder has {} bytes free", job.id, available);
    finish(job.id, JobState::kFailed, "no_space",
           "not started: the data folder has " + std::to_string(available >> 10) +
               " KiB free, less than the " + std::to_string(options_.min_free_bytes >> 10) +
               " KiB a run needs (saltus serve --min-free-mb)");
    on_change_();
    return;
  }
  std::error_code ec;
  fs::remove(paths.progress, ec);
  std::vector<std::string> args = options_.command;
  args.insert(args.end(), {paths.config.string(), "--out", paths.dir.string(), "--progress",
                           paths.progress.string(), "--quiet"});
  if (job.resume) args.push_back("--resume");
  // numerics.threads 0 means the worker's share of the cores (docs/api.md): the workers
  // together use each core once.
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  args.insert(args.end(),
              {"--threads", std::to_string(std::max(1u, cores / static_cast<unsigned>(
                                                                  std::max(1, options_.workers))))});
  if (!options_.bed_cache_dir.empty())
    args.insert(args.end(), {"--bed-cache", options_.bed_cache_dir.string(), "--bed-cache-max-mb",
                             std::to_string(options_.bed_cache_max_mb)});
  append_job_log(paths.log, "attempt " + std::to_string(job.attempt) +
                                (job.resume ? " (resuming)" : "") + " started");
  const pid_t pid = spawn_child(args, paths.log);
  // From here the child is supervised to its end: a store that cannot write (a full disk)
  // only loses the pid and progress updates, never the child.
  try {
    store_.set_pid(job.id, pid);
  } catch (const storage::StoreError& e) {
    spdlog::warn("job {}: cannot record process {}: {}", job.id, pid, e.what());
  }
  spdlog::info("job {}: attempt {} started as process {}", job.id, job.attempt, pid);

  using clock = std::chrono::steady_clock;
  std::optional<clock::time_point> term_sent;
  bool kill_sent = false;
  bool cancel_requested = job.state == JobState::kCancelling;
  bool shutdown_requested = false;
  bool stalled = false;
  HeartbeatWatchdog watchdog(paths.progress, options_.stall_timeout);
  int status = 0;
  auto publish_progress = [&] {
    if (auto p = read_progress(paths.progress)) {
      try {
        if (store_.update_progress(job.id, *p)) on_change_();
      } catch (const storage::StoreError& e) {
        spdlog::warn("job {}: progress not recorded: {}", job.id, e.what());
      }
    }
  };
  for (;;) {
    const pid_t done = ::waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    publish_progress();
    watchdog.observe(clock::now(), read_process_times(pid));
    if (!stalled && watchdog.expired()) {
      // A stopped process acts on no signal but SIGKILL; the checkpoint on disk stays.
      ::kill(-pid, SIGKILL);
      stalled = true;
      append_job_log(paths.log, "watchdog: no progress heartbeat for " +
                                    seconds_text(watchdog.quiet_for()) + " s: SIGKILL sent");
    }
    {
      std::unique_lock lock(mutex_);
      if (cancel_requests_.erase(job.id)) cancel_requested = true;
      if (stopping_) shutdown_requested = true;
    }
    if ((cancel_requested || shutdown_requested) && !term_sent) {
      ::kill(-pid, SIGTERM);
      term_sent = clock::now();
      append_job_log(paths.log,
                     cancel_requested ? "cancel: SIGTERM sent" : "daemon stopping: SIGTERM sent");
    }
    if (term_sent && !kill_sent && clock::now() - *term_sent > options_.cancel_grace) {
      ::kill(-pid, SIGKILL);
      kill_sent = true;
      append_job_log(paths.log, "no exit within the grace period: SIGKILL sent");
    }
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, options_.poll_interval,
                 [&] { return cancel_requests_.count(job.id) > 0 || (stopping_ && !term_sent); });
  }
  publish_progress();
  {
    std::lock_guard lock(mutex_);
    cancel_requests_.erase(job.id);
  }
  // A cancel may have been committed after our last look at the queue of requests.
  if (auto now = store_.get(job.id); now && now->state == JobState::kCancelling)
    cancel_requested = true;

  const bool exited = WIFEXITED(status);
  const int code = exited ? WEXITSTATUS(status) : -1;
  const std::string how =
      exited ? "exit status " + std::to_string(code) : signal_text(WTERMSIG(status));
  append_job_log(paths.log, "attempt " + std::to_string(job.attempt) + " ended: " + how);
  spdlog::info("job {}: process {} ended: {}", job.id, pid, how);

  const bool final_result = has_final_result(paths);
  // A run that ended without its result because a write found the disk full (the C
  // library's message in its log, or the file system empty now).
  const bool no_space =
      !final_result && !stalled &&
      (storage::mentions_no_space(log_tail(paths.log)) ||
       !storage::has_room(options_.jobs_dir,
                          std::min<std::uint64_t>(options_.min_free_bytes, 1 << 20)));
  if (exited && code == 0 && final_result) {
    finish(job.id, JobState::kSucceeded, "", "");
  } else if (no_space && !cancel_requested && !shutdown_requested) {
    const auto available = storage::available_bytes(options_.jobs_dir).value_or(0);
    finish(job.id, JobState::kFailed, "no_space",
           "the run ran out of disk space (" + how + "; " + std::to_string(available >> 10) +
               " KiB free now); its checkpoint and partial results are kept");
  } else if (exited && code == 0) {
    finish(job.id, JobState::kFailed, "missing_result",
           "the run exited 0 but did not finalize result.h5 and summary.json");
  } else if (stalled) {
    finish(job.id, JobState::kFailed, "stalled",
           "no progress heartbeat for " + seconds_text(options_.stall_timeout) +
               " s (the run was stopped or hung); killed, its checkpoint and partial "
               "results are kept");
  } else if (cancel_requested) {
    finish(job.id, JobState::kCancelled, "cancelled",
           "cancelled while running (" + how + "); partial results are kept");
  } else if (shutdown_requested) {
    // Stopped for the daemon's shutdown: continue at the next start.
    const bool checkpointed = exited && code == 3;
    store_.requeue(
        job.id, checkpointed || job.resume,
        checkpointed ? "daemon_shutdown: checkpointed, will resume" : "daemon_shutdown: " + how);
  } else if (exited && code == 1) {
    const std::string why = last_log_line(paths.log);
    finish(job.id, JobState::kFailed, "simulation_failed", why.empty() ? "the run failed" : why);
  } else if (exited && code == 2) {
    const std::string why = last_log_line(paths.log);
    finish(job.id, JobState::kFailed, "invalid_config",
           why.empty() ? "the run refused its config" : why);
  } else if (exited && code == 3) {
    finish(job.id, JobState::kFailed, "interrupted",
           "the run was stopped by a signal from outside the daemon");
  } else if (!exited) {
    finish(job.id, JobState::kFailed, "crashed", "the run process was killed by " + how);
  } else {
    const std::string why = last_log_line(paths.log);
    finish(job.id, JobState::kFailed, "worker_error", how + (why.empty() ? "" : ": " + why));
  }
  on_change_();
}

}  // namespace saltus::server
