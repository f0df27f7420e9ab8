#include "server/daemon.hpp"

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <httplib.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include "server/data_lock.hpp"
#include "server/http_api.hpp"
#include "server/local_pool_backend.hpp"
#include "server/sweep_api.hpp"
#include "storage/sweep_store.hpp"

namespace saltus::server {

namespace fs = std::filesystem;
using storage::JobState;

namespace {

std::vector<std::string> worker_command(const DaemonOptions& o) {
  if (const char* shell = std::getenv("SALTUS_WORKER_COMMAND"); shell && *shell)
    return {"/bin/sh", "-c", "exec " + std::string(shell) + " \"$@\"", "saltus-worker"};
  if (!o.worker_command.empty()) return o.worker_command;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error("cannot find the saltus executable: " + ec.message());
  return {self.string(), "run"};
}

// The run's checkpoint (storage/hdf5_checkpoint_store.hpp: <folder>/checkpoint.h5, replaced
// durably, so its presence means a complete one).
bool has_checkpoint(const fs::path& dir) {
  std::error_code ec;
  return fs::exists(dir / "checkpoint.h5", ec);
}

// The process `pid` is still the child of a previous daemon working in `dir`.
bool is_old_child(std::int64_t pid, const fs::path& dir) {
  if (pid <= 0) return false;
  std::ifstream in("/proc/" + std::to_string(pid) + "/cmdline", std::ios::binary);
  if (!in) return false;
  std::string cmdline((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return cmdline.find(dir.string()) != std::string::npos;
}

// Who listens on TCP `port` (from /proc/net/tcp{,6} and /proc/<pid>/fd), for the message
// of a failed bind.
std::string port_holder(int port) {
  std::set<std::string> inodes;
  for (const char* table : {"/proc/net/tcp", "/proc/net/tcp6"}) {
    std::ifstream in(table);
    std::string line;
    std::getline(in, line);  // the column names
    while (std::getline(in, line)) {
      std::istringstream fields(line);
      std::string slot, local, remote, state, queues, timer, retransmits, uid, timeout, inode;
      fields >> slot >> local >> remote >> state >> queues >> timer >> retransmits >> uid >>
          timeout >> inode;
      const auto colon = local.rfind(':');
      if (state != "0A" || colon == std::string::npos) continue;  // 0A: LISTEN
      if (std::stoi(local.substr(colon + 1), nullptr, 16) == port) inodes.insert(inode);
    }
  }
  if (inodes.empty()) return "the address is not available";
  // Explicit increments with an error code: /proc entries vanish while they are listed.
  std::error_code ec;
  for (fs::directory_iterator proc("/proc", ec), end; !ec && proc != end; proc.increment(ec)) {
    const std::string pid = proc->path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::error_code fd_ec;
    for (fs::directory_iterator fd(proc->path() / "fd", fd_ec); !fd_ec && fd != end;
         fd.increment(fd_ec)) {
      std::error_code link_ec;
      const std::string target = fs::read_symlink(fd->path(), link_ec).string();
      if (target.size() < 9 || target.compare(0, 8, "socket:[") != 0) continue;
      if (!inodes.count(target.substr(8, target.size() - 9))) continue;
      std::ifstream cmd(proc->path() / "cmdline", std::ios::binary);
      std::string cmdline((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
      std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
      while (!cmdline.empty() && cmdline.back() == ' ') cmdline.pop_back();
      return "in use by pid " + pid + " (" + cmdline + ")";
    }
  }
  return "in use by another process";
}

}  // namespace

struct Daemon::Impl {
  DaemonOptions options;
  std::unique_ptr<DataFolderLock> lock;  // first to be taken, last to go
  fs::path jobs_dir;
  std::unique_ptr<storage::JobStore> store;
  std::unique_ptr<storage::SpaceReserve> space_reserve;
  TokenList tokens;
  ChangeNotifier changes;
  RequestCounter requests;
  JobMetrics job_metrics;
  ListCache list_cache;
  std::atomic<bool> stopping{false};
  std::unique_ptr<JobRunner> pool;  // WorkerPool or SlurmRunner
  SlurmRunner* slurm = nullptr;     // = pool with --backend slurm
  std::unique_ptr<ApiContext> context;
  std::unique_ptr<storage::SweepStore> sweep_store;
  std::unique_ptr<LocalPoolBackend> backend;
  std::unique_ptr<SweepService> sweeps;
  std::unique_ptr<LongPollSlots> long_polls;
  std::unique_ptr<GuardedServer> http;
  std::thread http_thread;
  std::atomic<bool> listen_ended{false};
  int port = -1;
  bool started = false;
  bool stopped = false;

  void recover();
};

void Daemon::Impl::recover() {
  for (const auto& job : store->interrupted()) {
    const JobPaths paths = job_paths(jobs_dir, job.id);
    // The old child got SIGTERM when its daemon died and may still be writing its
    // checkpoint: give it the grace period, then make sure it is gone.
    if (is_old_child(job.pid, paths.dir)) {
      spdlog::info("job {}: waiting for process {} of the previous daemon", job.id, job.pid);
      ::kill(static_cast<pid_t>(-job.pid), SIGTERM);
      const auto deadline = std::chrono::steady_clock::now() + options.cancel_grace;
      while (is_old_child(job.pid, paths.dir) && std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (is_old_child(job.pid, paths.dir)) ::kill(static_cast<pid_t>(-job.pid), SIGKILL);
    }
    // The run had finalized its result when the daemon died: it is done, not to run again.
    if (has_final_result(paths)) {
      store->finish(job.id, JobState::kSucceeded, "", "");
      append_job_log(paths.log, "daemon_restart: the result was final, succeeded");
      spdlog::info("job {}: its result was final before the daemon restart: succeeded", job.id);
      continue;
    }
    if (job.state == JobState::kCancelling) {
      store->finish(job.id, JobState::kCancelled, "cancelled",
                    "the daemon stopped while the job was cancelling; partial results are kept");
      append_job_log(paths.log, "daemon_restart: cancel completed");
      continue;
    }
    if (job.attempt >= options.max_attempts) {
      store->finish(job.id, JobState::kFailed, "daemon_restart",
                    "the daemon stopped while the job ran, " + std::to_string(job.attempt) +
                        " attempt(s) and none left");
      append_job_log(paths.log, "daemon_restart: no attempts left, failed");
      continue;
    }
    const bool resume = has_checkpoint(paths.dir);
    store->requeue(job.id, resume,
                   resume ? "daemon_restart: queued again, resumes from its checkpoint"
                          : "daemon_restart: queued again, no checkpoint, starts over");
    append_job_log(paths.log, resume ? "daemon_restart: queued again (resume)"
                                     : "daemon_restart: queued again");
    spdlog::info("job {}: interrupted by a daemon restart, queued again{}", job.id,
                 resume ? " to resume" : "");
  }
}

Daemon::Daemon(DaemonOptions options) : impl_(std::make_unique<Impl>()) {
  auto& d = *impl_;
  d.options = std::move(options);
  d.jobs_dir = d.options.data_dir / "jobs";
  fs::create_directories(d.options.data_dir);
  d.lock = std::make_unique<DataFolderLock>(d.options.data_dir);
  fs::create_directories(d.jobs_dir);
  d.store = std::make_unique<storage::JobStore>(d.options.data_dir / "jobs.sqlite");
  d.space_reserve = std::make_unique<storage::SpaceReserve>(d.options.data_dir / "space-reserve",
                                                            d.options.space_reserve_bytes);
  if (!d.options.token_file.empty()) d.tokens = TokenList::from_file(d.options.token_file);
  const fs::path shared = d.options.shared_dir.empty() ? d.options.data_dir : d.options.shared_dir;
  if (d.options.backend == "slurm") {
    d.jobs_dir = shared / "jobs";
    fs::create_directories(d.jobs_dir);
    SlurmOptions slurm_options = d.options.slurm;
    slurm_options.max_attempts = d.options.max_attempts;
    auto slurm = std::make_unique<SlurmRunner>(
        *d.store, slurm_options, worker_command(d.options), d.jobs_dir, shared / "bed-cache",
        d.options.cancel_grace, [&d] { d.changes.notify(); },
        [&d](const storage::JobRecord& job) { d.job_metrics.job_finished(job); });
    d.slurm = slurm.get();
    d.pool = std::move(slurm);
  } else if (d.options.backend == "local") {
    // Jobs a Slurm daemon handed to Slurm may still wait or run there: the local pool would
    // run them a second time, into the same folders. Only a Slurm daemon can follow them.
    std::vector<std::string> in_slurm;
    for (const auto& job : d.store->supervised())
      if (job.submitted || !d.store->slurm_job_id(job.id).empty()) in_slurm.push_back(job.id);
    if (!in_slurm.empty()) {
      std::string ids;
      for (std::size_t i = 0; i < in_slurm.size() && i < 5; ++i) ids += (i ? ", " : "") + in_slurm[i];
      if (in_slurm.size() > 5) ids += ", ...";
      throw std::invalid_argument(
          "the data folder " + d.options.data_dir.string() + " has " +
          std::to_string(in_slurm.size()) + " job(s) handed to Slurm and not yet settled (" + ids +
          "): start it with --backend slurm (and the same --shared-dir) to follow them; "
          "nothing was changed");
    }
    if (!d.options.shared_dir.empty()) {
      d.jobs_dir = shared / "jobs";
      fs::create_directories(d.jobs_dir);
    }
    WorkerOptions w;
    w.workers = d.options.workers;
    w.command = worker_command(d.options);
    w.jobs_dir = d.jobs_dir;
    w.bed_cache_dir = shared / "bed-cache";  // repeated jobs reuse their beds
    w.cancel_grace = d.options.cancel_grace;
    w.on_job_end = [&d](const storage::JobRecord& job) { d.job_metrics.job_finished(job); };
    w.stall_timeout = d.options.stall_timeout;
    w.min_free_bytes = d.options.min_free_bytes;
    w.space_reserve = d.space_reserve.get();
    d.pool = std::make_unique<WorkerPool>(*d.store, w, [&d] { d.changes.notify(); });
  } else {
    throw std::invalid_argument("backend must be local or slurm, not \"" + d.options.backend +
                                "\"");
  }
  ConnectionLimits connections = d.options.connections;
  connections.max_body_bytes = d.options.limits.max_body_bytes;
  d.http = std::make_unique<GuardedServer>(connections);
  d.long_polls = std::make_unique<LongPollSlots>(d.options.max_long_polls);
  d.context = std::make_unique<ApiContext>(
      ApiContext{*d.store, *d.pool, d.options, d.tokens, d.changes, d.requests, d.jobs_dir,
                 d.stopping, *d.long_polls, *d.http, d.job_metrics, d.list_cache});
  if (d.slurm)
    d.slurm->recover();
  else
    d.recover();
  // Sweeps (docs/sweeps.md) run their children through the same runner as single jobs.
  d.sweep_store = std::make_unique<storage::SweepStore>(d.options.data_dir / "sweeps.sqlite");
  d.backend = std::make_unique<LocalPoolBackend>(*d.store, *d.pool, d.jobs_dir,
                                                 [&d] { d.changes.notify(); });
  SweepLimits sweep_limits;
  sweep_limits.max_points = d.options.limits.max_sweep_points;
  sweep_limits.max_children = d.options.limits.max_queued_jobs;
  sweep_limits.max_particle_steps = d.options.limits.max_sweep_particle_steps;
  sweep_limits.max_job_particles = d.options.limits.max_particles;
  sweep_limits.max_job_particle_steps = d.options.limits.max_particle_steps;
  ApiContext& ctx = *d.context;
  d.sweeps = std::make_unique<SweepService>(
      *d.sweep_store, *d.backend, sweep_limits, [&ctx](nlohmann::json& doc) {
        auto errors = resolve_calibration_jobs(ctx, doc);
        return errors.empty() ? validate_child_config(doc) : errors;
      });
  d.sweeps->reconcile();
  d.http->set_keep_alive_timeout(5);
  d.http->set_keep_alive_max_count(1000);  // pollers reuse their connection
  // Headers and body leave in two writes; without TCP_NODELAY Nagle's algorithm and the
  // client's delayed ACK hold every small answer ~40 ms (measured with wrk).
  d.http->set_tcp_nodelay(true);
  install_routes(*d.http, *d.context);
  install_sweep_routes(*d.http, *d.context, *d.sweeps);
}

Daemon::~Daemon() {
  stop();
}

int Daemon::start() {
  auto& d = *impl_;
  const auto& o = d.options;
  d.port = o.port == 0 ? d.http->bind_to_any_port(o.host)
                       : (d.http->bind_to_port(o.host, o.port) ? o.port : -1);
  if (d.port < 0)
    throw std::runtime_error("cannot listen on " + o.host + ":" + std::to_string(o.port) + ": " +
                             port_holder(o.port));
  d.http->widen_backlog();
  d.lock->describe("pid " + std::to_string(::getpid()) + ", http://" + o.host + ":" +
                   std::to_string(d.port));
  d.pool->start();
  d.listen_ended = false;
  d.http_thread = std::thread([&d] {
    d.http->listen_after_bind();
    d.listen_ended = true;
  });
  // cpp-httplib 0.11.4's stop() does nothing until listen_after_bind has marked the server
  // running, and its accept loop then never ends: a stop() right after start() would hang.
  while (!d.http->is_running() && !d.listen_ended)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  d.started = true;
  spdlog::info("listening on http://{}:{} ({}, data {}, auth {})", o.host, d.port,
               d.slurm ? std::string("Slurm backend, jobs in ") + d.jobs_dir.string()
                       : std::to_string(o.workers) + " worker(s)",
               o.data_dir.string(), d.tokens.enabled() ? "on" : "off");
  return d.port;
}

int Daemon::port() const {
  return impl_->port;
}

void Daemon::stop() {
  auto& d = *impl_;
  if (d.stopped) return;
  d.stopped = true;
  d.stopping = true;
  d.changes.close();  // long polls answer now
  if (d.started) {
    d.http->stop();
    if (d.http_thread.joinable()) d.http_thread.join();
  }
  d.pool->shutdown();  // running children checkpoint and go back to the queue
  spdlog::info("stopped");
}

}  // namespace saltus::server
