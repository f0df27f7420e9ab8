// WorkerPool: N threads, each taking the oldest queued job from the JobStore and running it
// as a child process `saltus run CONFIG --out DIR --progress FILE [--resume]`, so a crash, a
// NaN or a runaway job ends only that job (docs/design.md, "The daemon"). The child's stdout and
// stderr go to the job's log file; its progress file (rewritten atomically about once a second) is
// read back into the store. Cancel sends SIGTERM to the child's process group, then SIGKILL after a
// grace period; partial results stay in the job folder. A run whose progress heartbeats stop for
// stall_timeout (stopped by SIGSTOP, hung) is killed and its job failed with the reason
// `stalled`; its checkpoint and partial result stay.
//
// Child exit status (cli/run_command.cpp): 0 success, 1 failed run (the last stderr line says
// why), 2 invalid config, 3 stopped by SIGTERM after a checkpoint (resume with --resume).
// The child asks the kernel for SIGTERM when the daemon dies (PR_SET_PDEATHSIG), so after
// a kill -9 of the daemon it checkpoints and stops, and the next daemon resumes it.
//
// Thread-safety: wake(), cancel() and shutdown() may be called from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "server/job_runner.hpp"
#include "storage/disk_space.hpp"
#include "storage/job_store.hpp"

namespace saltus::server {

struct WorkerOptions {
  int workers = 1;
  // The program and its first arguments; the pool appends CONFIG --out DIR --progress FILE.
  std::vector<std::string> command;
  std::filesystem::path jobs_dir;  // one folder per job: jobs_dir/<id>/
  // Settled beds shared by the jobs (passed as --bed-cache; empty = none) and its size cap.
  std::filesystem::path bed_cache_dir;
  long long bed_cache_max_mb = 1024;
  std::chrono::milliseconds cancel_grace{10000};
  std::chrono::milliseconds poll_interval{250};
  // Called with the job's record after a worker is done with it (for metrics); may be empty.
  std::function<void(const storage::JobRecord&)> on_job_end;
  // A run without a progress heartbeat for this long is killed and its job failed with
  // the reason `stalled` (server/watchdog.hpp); 0 = no watchdog.
  std::chrono::milliseconds stall_timeout{300000};
  // Full disk: a run that ends for want of space fails with the reason `no_space`; so does
  // a job taken while the data folder has less than min_free_bytes. The reserve (may be
  // null) is freed to record that, and refilled when there is room again.
  std::uint64_t min_free_bytes = 64ull << 20;
  storage::SpaceReserve* space_reserve = nullptr;
};

// The files of one job, all inside jobs_dir/<id>/.
struct JobPaths {
  std::filesystem::path dir, config, log, progress, result, result_partial, xmf, summary;
};
JobPaths job_paths(const std::filesystem::path& jobs_dir, const std::string& id);

// The run finalized its result (storage/hdf5_result_writer.hpp: result.h5 renamed from the
// .partial, then summary.json written durably, last): result.h5 exists and summary.json
// holds a JSON object. Such a job succeeded, whatever happened to its process afterwards.
bool has_final_result(const JobPaths& paths);
// The run ended without finalizing: result.h5.partial holds what it wrote up to then (its
// frames and rows through the last flush), and no result.h5 exists.
bool has_partial_result(const JobPaths& paths);

// Appends one line, prefixed with the time, to a job's log (the daemon's own notes).
void append_job_log(const std::filesystem::path& log, const std::string& line);
// The last non-empty line of a log that is not the daemon's own note (the run's reason for
// failing), at most 500 characters; "" when there is none.
std::string last_log_line(const std::filesystem::path& log);
// The run's progress file (cli/run_command.cpp); nullopt while it is absent or torn.
std::optional<storage::JobProgress> read_progress(const std::filesystem::path& file);

class WorkerPool final : public JobRunner {
 public:
  // on_change is called after every state or progress change a worker commits.
  WorkerPool(storage::JobStore& store, WorkerOptions options, std::function<void()> on_change);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  std::string name() const override { return "local"; }
  void start() override;
  void wake() override;                         // a job was queued
  void cancel(const std::string& id) override;  // the store already says cancelling
  // Stops taking jobs; running children get SIGTERM (then SIGKILL after the grace period);
  // jobs that stopped with a checkpoint go back to the queue with resume set. Joins.
  void shutdown() override;
  int busy() const override { return busy_.load(); }

 private:
  void worker_loop();
  void run_job(storage::JobRecord job);
  // store_.finish that, when the store cannot write (a full disk), frees the space reserve
  // and tries once more.
  void finish(const std::string& id, storage::JobState state, const std::string& code,
              const std::string& message);

  storage::JobStore& store_;
  WorkerOptions options_;
  std::function<void()> on_change_;
  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::uint64_t wakeups_ = 0;
  std::set<std::string> cancel_requests_;
  std::atomic<int> busy_{0};
};

}  // namespace saltus::server
