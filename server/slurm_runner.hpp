// SlurmRunner: `saltus serve --backend slurm` (docs/deployment.md, "Running on a Slurm
// cluster"). The JobRunner (server/job_runner.hpp) that sends every queued job, single or
// sweep child, to Slurm: one `sbatch --parsable` of a batch script in the job's folder that
// runs `saltus run CONFIG --out DIR --progress FILE --threads N [--resume]` and writes the
// run's exit status to DIR/exit_status; Slurm appends the job's output to DIR/job.log. The
// job folders live in the shared folder (--shared-dir), which every node mounts at the same
// path; the store stays on the daemon's own disk.
//
// One thread submits and polls. A job handed to Slurm stays queued in the store
// (JobStore::claim_for_submission) until Slurm runs it. Every poll reads `squeue --json` once
// (Slurm 22.05's JSON; it lists the jobs slurmctld still holds, finished ones included until
// MinJobAge) and, for each job the store has submitted (queued), running or cancelling:
//   - copies its progress file into the store, as the local pool does;
//   - maps Slurm's state (service notes, "Slurm job states"; docs/deployment.md): PENDING
//     (held, waiting for resources or priority) keeps the job queued; RUNNING, CONFIGURING
//     (allocated, nodes booting) and the later states of a started job (COMPLETING,
//     SUSPENDED, ...) make it running, started_at set the first time the daemon sees it so
//     (JobStore::mark_started); none of these is terminal; COMPLETED, FAILED, CANCELLED,
//     TIMEOUT, NODE_FAIL, OUT_OF_MEMORY, PREEMPTED, BOOT_FAIL and DEADLINE are;
//   - records a terminal state itself (without accounting, Slurm forgets a job after
//     MinJobAge): a finalized result is `succeeded`; a cancel the store asked for is
//     `cancelled`; a Slurm failure (time limit, node failure, out of memory, ...) is
//     `failed` with the code slurm_<state> and Slurm's state and reason in the message,
//     the checkpoint kept; otherwise the run's exit status decides as for a local child.
//   - A job Slurm no longer knows ended: its folder's files (result, exit_status) decide.
// Cancel: `scancel --signal=TERM --full` (the run checkpoints and exits 3), then `scancel`
// after the grace period; a job still pending in Slurm (queued in the store, which makes it
// cancelling) is just `scancel`led, and ends cancelled once Slurm has dropped it.
//
// Restart: the Slurm job id is recorded in the store (JobStore::set_slurm_job_id) right
// after sbatch answers; each batch job is named saltus-<job id>. recover() finds again the
// jobs a previous daemon left in Slurm, pending (queued) or running: by their recorded id,
// or by name when the daemon died between sbatch and recording the id, so none is
// submitted twice. A job that Slurm does not know and whose folder shows no end is queued
// again (resumed from its checkpoint when there is one).
//
// Thread-safety: as JobRunner.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/job_runner.hpp"
#include "storage/job_store.hpp"

namespace saltus::server {

struct SlurmOptions {
  std::string partition;  // --partition; "" = the cluster's default
  std::string account;    // --account; "" = the user's default
  int cpus_per_job = 1;   // --cpus-per-task, OMP_NUM_THREADS and `saltus run --threads`
  // Time limit per job: time_margin x the job's estimated run time (its particle-steps at
  // kParticleStepsPerCpuSecond per CPU), at least min_time_minutes.
  double time_margin = 2.0;
  int min_time_minutes = 10;
  std::vector<std::string> extra_args;  // passed to sbatch before the script
  std::chrono::milliseconds poll_interval{1000};
  // A job not in Slurm after a restart or a failed submission is queued again until it has
  // had this many attempts (the daemon's max_attempts), then failed.
  int max_attempts = 3;
};

// A conservative DEM rate for the time limit: the default DEM saltation's ~9e12
// particle-steps take ~20 h on 2 cores (server/daemon.hpp, Limits), ~6e7 per CPU second.
inline constexpr double kParticleStepsPerCpuSecond = 6.0e7;

// The time limit, in whole minutes, of a job estimated at `particle_steps`.
int slurm_time_limit_minutes(double particle_steps, const SlurmOptions& options);

// A Slurm job as `squeue --json` shows it.
struct SlurmJobInfo {
  std::string id;      // "123", or "123_4" for an array task
  std::string name;    // --job-name
  std::string state;   // job_state, e.g. RUNNING, COMPLETING, TIMEOUT
  std::string reason;  // state_reason, e.g. None, Resources, TimeLimit
  int exit_code = 0;
};
// The jobs of a `squeue --json` document; throws std::runtime_error on a foreign one or
// one whose "errors" is not empty (22.05 answers so, exit status 0, when slurmctld is down).
std::vector<SlurmJobInfo> parse_squeue_json(const nlohmann::json& document);
// COMPLETED, FAILED, CANCELLED, TIMEOUT, NODE_FAIL, OUT_OF_MEMORY, PREEMPTED, BOOT_FAIL,
// DEADLINE; every other state and flag (PENDING, RUNNING, COMPLETING, CONFIGURING, ...) is not.
bool is_terminal_slurm_state(const std::string& state);
// Whether a job in this non-terminal state has been given its nodes: RUNNING, CONFIGURING,
// COMPLETING, SUSPENDED, SIGNALING, STAGE_OUT, RESIZING. PENDING and the requeue states
// (REQUEUED, REQUEUE_HOLD, REQUEUE_FED, ...) have not.
bool slurm_state_has_started(const std::string& state);

class SlurmRunner final : public JobRunner {
 public:
  // command: the program and first arguments of a run (as WorkerOptions::command);
  // jobs_dir: the job folders, in the shared folder; bed_cache_dir: "" = none.
  SlurmRunner(storage::JobStore& store, SlurmOptions options, std::vector<std::string> command,
              std::filesystem::path jobs_dir, std::filesystem::path bed_cache_dir,
              std::chrono::milliseconds cancel_grace, std::function<void()> on_change,
              std::function<void(const storage::JobRecord&)> on_job_end);
  ~SlurmRunner() override;
  SlurmRunner(const SlurmRunner&) = delete;
  SlurmRunner& operator=(const SlurmRunner&) = delete;

  // Checks that Slurm answers (squeue --json) and finds again the jobs a previous daemon
  // left running (see the file comment). Throws std::runtime_error when Slurm does not answer.
  void recover();

  std::string name() const override { return "slurm"; }
  void start() override;
  void wake() override;
  void cancel(const std::string& id) override;
  // Stops polling; the Slurm jobs run on, and the next daemon finds them again.
  void shutdown() override;
  int busy() const override { return busy_.load(); }

 private:
  void loop();
  void submit(const storage::JobRecord& job);
  void poll_once();
  // The job's Slurm job ended (info: Slurm's last word, nullopt when Slurm forgot it).
  void settle(const storage::JobRecord& job, const std::string& slurm_id,
              const std::optional<SlurmJobInfo>& info);
  std::optional<std::vector<SlurmJobInfo>> squeue() const;
  void finish(const storage::JobRecord& job, storage::JobState state, const std::string& code,
              const std::string& message);

  storage::JobStore& store_;
  SlurmOptions options_;
  std::vector<std::string> command_;
  std::filesystem::path jobs_dir_;
  std::filesystem::path bed_cache_dir_;
  std::chrono::milliseconds cancel_grace_;
  std::function<void()> on_change_;
  std::function<void(const storage::JobRecord&)> on_job_end_;

  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::uint64_t wakeups_ = 0;
  std::atomic<int> busy_{0};
  // Poll thread only: when SIGTERM went to a cancelled job, and whether scancel followed.
  struct CancelState {
    std::chrono::steady_clock::time_point term_sent;
    bool killed = false;
  };
  std::map<std::string, CancelState> cancels_;
  std::map<std::string, std::string> last_state_;  // job id -> Slurm state last noted
};

}  // namespace saltus::server
