// JobRunner: how the daemon executes the jobs its store holds as queued (docs/design.md,
// "Backends"). The job store, the HTTP API, sweeps, progress, logs and results are the same
// for every runner; only the execution differs:
//   WorkerPool (server/worker_pool.hpp)    `--backend local`: child processes on this machine
//   SlurmRunner (server/slurm_runner.hpp)  `--backend slurm`: one sbatch per job, polled
// A runner takes a queued job from the store (JobStore::claim_next; the Slurm runner
// JobStore::claim_for_submission, the job queued until Slurm runs it), runs
// `saltus run CONFIG --out DIR --progress FILE [--resume]` for it somewhere, copies its
// progress file into the store and records how it ended (JobStore::finish).
//
// Thread-safety: wake(), cancel() and shutdown() may be called from any thread.
#pragma once

#include <string>

namespace saltus::server {

class JobRunner {
 public:
  virtual ~JobRunner() = default;
  // "local" or "slurm": the `backend` of a sweep (docs/sweeps.md).
  virtual std::string name() const = 0;
  virtual void start() = 0;
  virtual void wake() = 0;                         // a job was queued
  virtual void cancel(const std::string& id) = 0;  // the store already says cancelling
  // Stops taking jobs and returns once the runner's threads have ended (the local pool
  // first checkpoints its running children; Slurm jobs keep running).
  virtual void shutdown() = 0;
  // Jobs being executed now (the Slurm runner: jobs running in Slurm).
  virtual int busy() const = 0;
};

}  // namespace saltus::server
