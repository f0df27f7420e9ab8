#include "server/slurm_runner.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include "server/worker_pool.hpp"
#include "storage/atomic_file.hpp"

namespace saltus::server {

namespace fs = std::filesystem;
using nlohmann::json;
using storage::JobState;

namespace {

struct CommandResult {
  int status = -1;  // exit status; -1 = did not run or was killed
  std::string out, err;
};

// Runs argv (found on PATH) with stdin from /dev/null and returns its output; a command
// still running after `timeout` is killed. Everything is prepared before fork(): between
// fork and exec a multi-threaded process may only make async-signal-safe calls.
CommandResult run_command(const std::vector<std::string>& args,
                          std::chrono::seconds timeout = std::chrono::seconds(60)) {
  CommandResult result;
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  int out_pipe[2], err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) {
    result.err = std::string("pipe: ") + std::strerror(errno);
    return result;
  }
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    result.err = std::string("pipe: ") + std::strerror(errno);
    return result;
  }
  const pid_t pid = ::fork();
  if (pid < 0) {
    for (int fd : {out_pipe[0], out_pipe[1], err_pipe[0], err_pipe[1]}) ::close(fd);
    result.err = std::string("fork: ") + std::strerror(errno);
    return result;
  }
  if (pid == 0) {
    const int null_fd = ::open("/dev/null", O_RDONLY);
    if (null_fd >= 0) ::dup2(null_fd, 0);
    ::dup2(out_pipe[1], 1);
    ::dup2(err_pipe[1], 2);
    ::syscall(SYS_close_range, 3U, ~0U, 0U);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);  // the daemon blocks SIGTERM in its threads
    ::signal(SIGPIPE, SIG_DFL);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  int open_fds = 2;
  bool killed = false;
  while (open_fds > 0) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      ::kill(pid, SIGKILL);
      killed = true;
      break;
    }
    if (::poll(fds, 2, static_cast<int>(std::min<long long>(left.count(), 1000))) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      char buf[65536];
      const ssize_t n = ::read(fds[i].fd, buf, sizeof buf);
      if (n > 0) {
        (i == 0 ? result.out : result.err).append(buf, static_cast<std::size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[i].fd);
        fds[i].fd = -1;
        --open_fds;
      }
    }
  }
  for (auto& f : fds)
    if (f.fd >= 0) ::close(f.fd);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (killed) {
    result.err += "\n" + args[0] + ": killed after " + std::to_string(timeout.count()) + " s";
    result.status = -1;
  } else {
    result.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  return result;
}

// Quoted for /bin/sh: 'a'\''b'.
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'')
      q.append("'\\''");
    else
      q.push_back(c);
  }
  q.push_back('\'');
  return q;
}

std::string first_line(const std::string& text) {
  std::string line = text.substr(0, text.find('\n'));
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  return line;
}

std::string trimmed(std::string text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  const auto start = text.find_first_not_of(" \t\r\n");
  return start == std::string::npos ? std::string() : text.substr(start);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string batch_job_name(const std::string& id) {
  return "saltus-" + id;
}

fs::path exit_status_file(const JobPaths& paths) {
  return paths.dir / "exit_status";
}

// The run's exit status as the batch script recorded it; nullopt when it did not.
std::optional<int> read_exit_status(const JobPaths& paths) {
  std::ifstream in(exit_status_file(paths));
  int code = 0;
  if (in >> code) return code;
  return std::nullopt;
}

bool has_checkpoint(const fs::path& dir) {
  std::error_code ec;
  return fs::exists(dir / "checkpoint.h5", ec);
}

}  // namespace

int slurm_time_limit_minutes(double particle_steps, const SlurmOptions& options) {
  const double seconds = options.time_margin * std::max(0.0, particle_steps) /
                         (kParticleStepsPerCpuSecond * std::max(1, options.cpus_per_job));
  const double minutes = std::ceil(seconds / 60.0);
  return static_cast<int>(
      std::clamp(minutes, static_cast<double>(options.min_time_minutes), 365.0 * 24 * 60));
}

bool is_terminal_slurm_state(const std::string& state) {
  static const std::set<std::string> terminal = {"COMPLETED", "FAILED",    "CANCELLED",
                                                 "TIMEOUT",   "NODE_FAIL", "OUT_OF_MEMORY",
                                                 "PREEMPTED", "BOOT_FAIL", "DEADLINE"};
  return terminal.count(state) > 0;
}

bool slurm_state_has_started(const std::string& state) {
  static const std::set<std::string> started = {
      "RUNNING", "CONFIGURING", "COMPLETING", "SUSPENDED", "SIGNALING", "STAGE_OUT", "RESIZING"};
  return started.count(state) > 0;
}

std::vector<SlurmJobInfo> parse_squeue_json(const nlohmann::json& document) {
  if (!document.is_object() || !document.contains("jobs") || !document["jobs"].is_array())
    throw std::runtime_error("squeue --json: no \"jobs\" array in its answer");
  // An unreachable slurmctld still exits 0, with an error and no jobs: that is no answer,
  // not an empty queue (every job would look forgotten).
  if (document.contains("errors") && document["errors"].is_array() && !document["errors"].empty()) {
    const json& e = document["errors"][0];
    std::string what = e.is_object() ? e.value("description", "") : "";
    if (e.is_object() && e.contains("error") && e["error"].is_string())
      what += (what.empty() ? "" : ": ") + e["error"].get<std::string>();
    throw std::runtime_error("squeue --json reported an error: " +
                             (what.empty() ? e.dump() : what));
  }
  std::vector<SlurmJobInfo> jobs;
  for (const auto& j : document["jobs"]) {
    if (!j.is_object() || !j.contains("job_id") || !j["job_id"].is_number_integer()) continue;
    SlurmJobInfo info;
    info.id = std::to_string(j["job_id"].get<long long>());
    // An array task: job_id is the task's own id; array_job_id_array_task_id names it too.
    if (j.contains("array_task_id") && j["array_task_id"].is_number_integer() &&
        j.contains("array_job_id") && j["array_job_id"].is_number_integer() &&
        j["array_job_id"].get<long long>() != 0)
      info.id = std::to_string(j["array_job_id"].get<long long>()) + "_" +
                std::to_string(j["array_task_id"].get<long long>());
    if (j.contains("name") && j["name"].is_string()) info.name = j["name"];
    if (j.contains("job_state") && j["job_state"].is_string()) info.state = j["job_state"];
    if (j.contains("state_reason") && j["state_reason"].is_string())
      info.reason = j["state_reason"];
    if (j.contains("exit_code") && j["exit_code"].is_number_integer())
      info.exit_code = j["exit_code"].get<int>();
    jobs.push_back(std::move(info));
  }
  return jobs;
}

SlurmRunner::SlurmRunner(storage::JobStore& store, SlurmOptions options,
                         std::vector<std::string> command, fs::path jobs_dir,
                         fs::path bed_cache_dir, std::chrono::milliseconds cancel_grace,
                         std::function<void()> on_change,
                         std::function<void(const storage::JobRecord&)> on_job_end)
    : store_(store),
      options_(std::move(options)),
      command_(std::move(command)),
      jobs_dir_(std::move(jobs_dir)),
      bed_cache_dir_(std::move(bed_cache_dir)),
      cancel_grace_(cancel_grace),
      on_change_(std::move(on_change)),
      on_job_end_(std::move(on_job_end)) {}

SlurmRunner::~SlurmRunner() {
  shutdown();
}

std::optional<std::vector<SlurmJobInfo>> SlurmRunner::squeue() const {
  // Slurm 22.05's squeue --json lists every job slurmctld holds whatever the filters, so
  // the jobs are picked by id here.
  const CommandResult r = run_command({"squeue", "--json"});
  if (r.status != 0) {
    spdlog::warn("slurm: squeue --json failed ({}): {}", r.status, first_line(r.err));
    return std::nullopt;
  }
  try {
    return parse_squeue_json(nlohmann::json::parse(r.out));
  } catch (const std::exception& e) {
    spdlog::warn("slurm: cannot read squeue --json: {}", e.what());
    return std::nullopt;
  }
}

void SlurmRunner::recover() {
  const auto listed = squeue();
  if (!listed)
    throw std::runtime_error(
        "--backend slurm: squeue --json does not answer (is SLURM_CONF set and slurmctld up?)");
  std::map<std::string, const SlurmJobInfo*> by_name;
  for (const auto& info : *listed) by_name[info.name] = &info;
  for (const auto& job : store_.supervised()) {
    const std::string recorded = store_.slurm_job_id(job.id);
    if (!recorded.empty()) {
      spdlog::info("job {}: supervising Slurm job {} again ({})", job.id, recorded,
                   storage::job_state_name(job.state));
      continue;  // the poll loop finds it in squeue, or settles it from its files
    }
    const JobPaths paths = job_paths(jobs_dir_, job.id);
    // The previous daemon died between sbatch and recording the id: Slurm knows the job
    // by its name.
    if (auto it = by_name.find(batch_job_name(job.id)); it != by_name.end()) {
      store_.set_slurm_job_id(job.id, it->second->id,
                              "daemon_restart: found Slurm job " + it->second->id + " by name");
      append_job_log(paths.log, "daemon_restart: found Slurm job " + it->second->id +
                                    " by its name " + batch_job_name(job.id));
      spdlog::info("job {}: found Slurm job {} by its name", job.id, it->second->id);
      continue;
    }
    if (has_final_result(paths)) {
      store_.mark_started(job.id, "daemon_restart: the run ended while no daemon watched");
      finish(job, JobState::kSucceeded, "", "");
      continue;
    }
    if (job.state == JobState::kCancelling) {
      finish(job, JobState::kCancelled, "cancelled",
             "the daemon stopped while the job was cancelling; partial results are kept");
      continue;
    }
    if (job.attempt >= options_.max_attempts) {
      finish(job, JobState::kFailed, "daemon_restart",
             "not in Slurm after the daemon restart, " + std::to_string(job.attempt) +
                 " attempt(s) and none left");
      continue;
    }
    // Never submitted (or long forgotten with no end in its folder): submit it again.
    const bool resume = has_checkpoint(paths.dir);
    store_.requeue(job.id, resume || job.resume,
                   "daemon_restart: not in Slurm, queued again" +
                       std::string(resume ? " to resume from its checkpoint" : ""));
    append_job_log(paths.log, "daemon_restart: not in Slurm, queued again");
  }
}

void SlurmRunner::start() {
  std::lock_guard lock(mutex_);
  if (thread_.joinable()) return;
  stopping_ = false;
  thread_ = std::thread([this] { loop(); });
}

void SlurmRunner::wake() {
  std::lock_guard lock(mutex_);
  ++wakeups_;
  cv_.notify_all();
}

void SlurmRunner::cancel(const std::string&) {
  wake();  // the loop sees the job cancelling in the store
}

void SlurmRunner::shutdown() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    cv_.notify_all();
  }
  if (thread_.joinable()) thread_.join();
}

void SlurmRunner::loop() {
  for (;;) {
    std::uint64_t seen = 0;
    {
      std::lock_guard lock(mutex_);
      if (stopping_) return;
      seen = wakeups_;
    }
    try {
      while (auto job = store_.claim_for_submission()) {
        try {
          submit(*job);
        } catch (const std::exception& e) {
          // Found again by its name on the next poll if sbatch had taken it.
          spdlog::error("job {}: submitting to Slurm: {}", job->id, e.what());
        }
        std::lock_guard lock(mutex_);
        if (stopping_) return;
      }
      poll_once();
    } catch (const std::exception& e) {
      spdlog::error("slurm: {}", e.what());
    }
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, options_.poll_interval, [&] { return stopping_ || wakeups_ != seen; });
  }
}

void SlurmRunner::submit(const storage::JobRecord& job) {
  const JobPaths paths = job_paths(jobs_dir_, job.id);
  std::error_code ec;
  fs::remove(paths.progress, ec);
  fs::remove(exit_status_file(paths), ec);

  std::vector<std::string> run = command_;
  const std::string threads = std::to_string(std::max(1, options_.cpus_per_job));
  run.insert(run.end(), {paths.config.string(), "--out", paths.dir.string(), "--progress",
                         paths.progress.string(), "--quiet", "--threads", threads});
  if (job.resume) run.push_back("--resume");
  if (!bed_cache_dir_.empty()) run.insert(run.end(), {"--bed-cache", bed_cache_dir_.string()});
  std::string line;
  for (const auto& a : run) {
    if (!line.empty()) line.push_back(' ');
    line.append(shell_quote(a));
  }
  const fs::path script = paths.dir / "slurm_job.sh";
  const std::string exit_file = shell_quote(exit_status_file(paths).string());
  // SIGTERM (scancel --signal=TERM --full, or Slurm's time limit) reaches the run, which
  // checkpoints and exits 3; the shell traps it only to outlive the run and record its exit
  // status (POSIX: the trap runs after the foreground command completes).
  storage::write_file_atomically(script,
                                 "#!/bin/sh\n"
                                 "# saltus serve --backend slurm: job " +
                                     job.id + ", attempt " + std::to_string(job.attempt) +
                                     " (docs/deployment.md)\n"
                                     "trap ':' TERM\n"
                                     "export OMP_NUM_THREADS=" +
                                     threads + "\n" + line +
                                     "\n"
                                     "code=$?\n"
                                     "printf '%s\\n' \"$code\" > " +
                                     exit_file + ".tmp && mv " + exit_file + ".tmp " + exit_file +
                                     "\n"
                                     "exit $code\n");
  fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read,
                  ec);

  const int minutes = slurm_time_limit_minutes(job.particle_steps, options_);
  std::vector<std::string> args = {"sbatch",
                                   "--parsable",
                                   "--job-name=" + batch_job_name(job.id),
                                   "--output=" + paths.log.string(),
                                   "--open-mode=append",
                                   "--chdir=" + paths.dir.string(),
                                   "--ntasks=1",
                                   "--cpus-per-task=" + threads,
                                   "--time=" + std::to_string(minutes)};
  if (!options_.partition.empty()) args.push_back("--partition=" + options_.partition);
  if (!options_.account.empty()) args.push_back("--account=" + options_.account);
  args.insert(args.end(), options_.extra_args.begin(), options_.extra_args.end());
  args.push_back(script.string());
  append_job_log(paths.log, "attempt " + std::to_string(job.attempt) +
                                (job.resume ? " (resuming)" : "") + ": sbatch, time limit " +
                                std::to_string(minutes) + " min");
  const CommandResult r = run_command(args);
  const std::string slurm_id = first_line(r.out).substr(0, first_line(r.out).find(';'));
  if (r.status != 0 || slurm_id.empty() ||
      slurm_id.find_first_not_of("0123456789_") != std::string::npos) {
    const std::string why = trimmed(r.err.empty() ? r.out : r.err);
    spdlog::warn("job {}: sbatch failed ({}): {}", job.id, r.status, why);
    append_job_log(paths.log, "sbatch failed: " + why);
    finish(job, JobState::kFailed, "slurm_submit_failed",
           "sbatch refused the job: " + (why.empty() ? "exit " + std::to_string(r.status) : why));
    return;
  }
  store_.set_slurm_job_id(
      job.id, slurm_id,
      "submitted to Slurm as job " + slurm_id + ", time limit " + std::to_string(minutes) + " min");
  spdlog::info("job {}: attempt {} submitted as Slurm job {}", job.id, job.attempt, slurm_id);
  if (on_change_) on_change_();
}

void SlurmRunner::poll_once() {
  const auto jobs = store_.supervised();
  if (jobs.empty()) {
    busy_ = 0;
    return;
  }
  const auto listed = squeue();
  if (!listed) return;  // Slurm did not answer: nothing is concluded this round
  std::map<std::string, SlurmJobInfo> by_id, by_name;
  for (const auto& info : *listed) {
    by_id[info.id] = info;
    by_name[info.name] = info;
  }
  int running = 0;
  for (auto job : jobs) {
    std::string slurm_id = store_.slurm_job_id(job.id);
    const JobPaths paths = job_paths(jobs_dir_, job.id);
    if (slurm_id.empty()) {
      // Submission failed after the claim (sbatch may or may not have taken the job): Slurm
      // knows it by its name, or it is queued again.
      if (auto it = by_name.find(batch_job_name(job.id)); it != by_name.end()) {
        slurm_id = it->second.id;
        store_.set_slurm_job_id(job.id, slurm_id, "found Slurm job " + slurm_id + " by name");
        append_job_log(paths.log, "found Slurm job " + slurm_id + " by its name");
      } else if (job.state == JobState::kCancelling) {
        finish(job, JobState::kCancelled, "cancelled", "cancelled before Slurm ran it");
        continue;
      } else if (job.attempt >= options_.max_attempts) {
        finish(job, JobState::kFailed, "worker_error",
               "not submitted to Slurm after " + std::to_string(job.attempt) + " attempt(s)");
        continue;
      } else {
        store_.requeue(job.id, job.resume || has_checkpoint(paths.dir),
                       "not in Slurm after its submission failed: queued again");
        continue;
      }
    }
    const auto it = by_id.find(slurm_id);
    const std::optional<SlurmJobInfo> info =
        it == by_id.end() ? std::nullopt : std::optional<SlurmJobInfo>(it->second);
    if (info && last_state_[job.id] != info->state) {
      last_state_[job.id] = info->state;
      const std::string change =
          "Slurm job " + slurm_id + ": " + info->state +
          (info->reason.empty() || info->reason == "None" ? "" : " (" + info->reason + ")");
      store_.note(job.id, change);
      append_job_log(paths.log, change);
      if (on_change_) on_change_();
    }
    const bool ended = !info || is_terminal_slurm_state(info->state);
    // queued -> running when Slurm has given the job its node, or when a job that ended
    // between two polls left the traces of a run.
    const bool not_started = job.state == JobState::kQueued ||
                             (job.state == JobState::kCancelling && job.started_at.empty());
    if (not_started && (ended ? read_exit_status(paths) || fs::exists(paths.progress)
                              : slurm_state_has_started(info->state))) {
      const std::string detail = "Slurm job " + slurm_id + " started" +
                                 (ended ? " and ended between two polls" : ": " + info->state);
      if (store_.mark_started(job.id, detail)) {
        spdlog::info("job {}: {}", job.id, detail);
        if (auto fresh = store_.get(job.id)) job = *fresh;
        if (on_change_) on_change_();
      }
    }
    // Progress is stored for a running or cancelling job only: none while Slurm holds it.
    if (auto p = read_progress(paths.progress))
      if (store_.update_progress(job.id, *p) && on_change_) on_change_();
    if (ended) {
      settle(job, slurm_id, info);
      continue;
    }
    if (slurm_state_has_started(info->state)) ++running;
    if (job.state == JobState::kCancelling) {
      auto c = cancels_.find(job.id);
      if (c == cancels_.end()) {
        // A job Slurm has not started (PENDING, REQUEUED, ...) has no run to checkpoint:
        // cancelled outright.
        const bool pending = !slurm_state_has_started(info->state);
        const CommandResult r = pending
                                    ? run_command({"scancel", slurm_id})
                                    : run_command({"scancel", "--signal=TERM", "--full", slurm_id});
        append_job_log(paths.log, pending ? "cancel: scancel " + slurm_id
                                          : "cancel: scancel --signal=TERM --full " + slurm_id);
        if (r.status != 0)
          spdlog::warn("job {}: scancel {} failed: {}", job.id, slurm_id, first_line(r.err));
        cancels_[job.id] = {std::chrono::steady_clock::now(), pending};
      } else if (!c->second.killed &&
                 std::chrono::steady_clock::now() - c->second.term_sent > cancel_grace_) {
        run_command({"scancel", slurm_id});
        c->second.killed = true;
        append_job_log(paths.log, "no exit within the grace period: scancel " + slurm_id);
      }
    }
  }
  busy_ = running;
}

void SlurmRunner::settle(const storage::JobRecord& job, const std::string& slurm_id,
                         const std::optional<SlurmJobInfo>& info) {
  const JobPaths paths = job_paths(jobs_dir_, job.id);
  const auto code = read_exit_status(paths);
  const std::string seen =
      info ? "Slurm job " + slurm_id + " ended " + info->state +
                 (info->reason.empty() || info->reason == "None" ? "" : ", reason " + info->reason)
           : "Slurm job " + slurm_id + " is no longer known to Slurm";
  append_job_log(paths.log, seen + (code ? ", run exit status " + std::to_string(*code) : ""));
  cancels_.erase(job.id);
  last_state_.erase(job.id);
  // Slurm's own failures; the run (if it got SIGTERM) left its checkpoint.
  static const std::set<std::string> slurm_failures = {"TIMEOUT",   "NODE_FAIL", "OUT_OF_MEMORY",
                                                       "PREEMPTED", "BOOT_FAIL", "DEADLINE"};
  const bool cancelled = job.state == JobState::kCancelling;
  if (has_final_result(paths)) {
    finish(job, JobState::kSucceeded, "", "");
  } else if (cancelled && job.started_at.empty()) {
    finish(job, JobState::kCancelled, "cancelled", "cancelled before Slurm ran it (" + seen + ")");
  } else if (cancelled) {
    finish(job, JobState::kCancelled, "cancelled",
           "cancelled while running (" + seen + "); partial results are kept");
  } else if (info && slurm_failures.count(info->state)) {
    finish(job, JobState::kFailed, "slurm_" + lower(info->state),
           "Slurm ended the job: " + info->state +
               (info->reason.empty() || info->reason == "None" ? ""
                                                               : " (reason " + info->reason + ")") +
               " (Slurm job " + slurm_id + ")" +
               (has_checkpoint(paths.dir) ? "; its checkpoint is kept" : "") +
               (has_partial_result(paths) ? "; partial results are kept" : ""));
  } else if (code && *code == 0) {
    finish(job, JobState::kFailed, "missing_result",
           "the run exited 0 but did not finalize result.h5 and summary.json");
  } else if (code && *code == 1) {
    const std::string why = last_log_line(paths.log);
    finish(job, JobState::kFailed, "simulation_failed", why.empty() ? "the run failed" : why);
  } else if (code && *code == 2) {
    const std::string why = last_log_line(paths.log);
    finish(job, JobState::kFailed, "invalid_config",
           why.empty() ? "the run refused its config" : why);
  } else if (code && *code == 3) {
    finish(job, JobState::kFailed, "interrupted",
           "the run was stopped by a signal from outside the daemon (" + seen +
               "); its checkpoint is kept");
  } else if (code) {
    finish(job, JobState::kFailed, "worker_error",
           "the run ended with exit status " + std::to_string(*code) + " (" + seen + ")");
  } else if (info) {
    finish(job, JobState::kFailed, "slurm_" + lower(info->state),
           seen + " before the run recorded its exit status");
  } else {
    finish(job, JobState::kFailed, "slurm_lost", seen + " and the run left no exit status");
  }
}

void SlurmRunner::finish(const storage::JobRecord& job, JobState state, const std::string& code,
                         const std::string& message) {
  const auto ended = store_.finish(job.id, state, code, message);
  spdlog::info("job {}: {}{}", job.id, storage::job_state_name(state),
               code.empty() ? "" : " (" + code + ": " + message + ")");
  if (on_job_end_) on_job_end_(ended);
  if (on_change_) on_change_();
}

}  // namespace saltus::server
