// Daemon: `saltus serve` as an object, so tests run it in-process on 127.0.0.1 port 0. It
// owns the job store (data_dir/jobs.sqlite), the worker pool and the HTTP API.
//
// Start-up: locks the data folder (server/data_lock.hpp; a second daemon on it fails),
// opens the store, then reconciles jobs a previous daemon left running or cancelling (its
// children got SIGTERM when it died and checkpointed): a job whose run had finalized its
// result (worker_pool.hpp, has_final_result) becomes succeeded without running again; any
// other running job is queued again (resumed with --resume when its folder holds a
// checkpoint) until it has had max_attempts attempts, then failed with the reason
// `daemon_restart`; a cancelling one becomes cancelled. With the Slurm backend the jobs keep
// running in Slurm and are found again instead (server/slurm_runner.hpp, recover()). stop(): stops
// accepting requests, lets running jobs checkpoint, and returns once every worker has ended; the
// next start continues them.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "server/connection_guard.hpp"
#include "server/slurm_runner.hpp"

namespace saltus::server {

struct Limits {
  std::int64_t max_particles = 2'000'000;
  // particles x steps x impacts (solver/scenes/job_estimate.hpp). Every scene's defaults fit: the
  // largest, DEM saltation, is about 9e12 (its 2 s projected at ~20 h on 2 cores); a
  // default calibration about 4e12 (23 min on 2 cores, its resting bed asleep).
  double max_particle_steps = 1.0e13;
  std::size_t max_body_bytes = 1024 * 1024;  // POST /v1/jobs body
  std::int64_t max_queued_jobs = 1000;       // beyond: 429
  // Sweeps (docs/sweeps.md): points per sweep, and particle-steps summed over its children.
  int max_sweep_points = 1000;
  double max_sweep_particle_steps = 1.0e14;
};

struct DaemonOptions {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0 picks a free port
  std::filesystem::path data_dir = "./saltus-data";
  int workers = 1;
  std::string token_file;  // non-empty: bearer-token auth on
  // One thread per connection up to connections.max_connections (server/connection_guard.hpp);
  // connections.max_body_bytes follows limits.max_body_bytes.
  ConnectionLimits connections;
  int max_long_polls = 256;  // waiting at once; more answer at once (LongPollSlots)
  Limits limits;
  // Program and first arguments of a worker; empty = {/proc/self/exe, "run"}. The
  // environment variable SALTUS_WORKER_COMMAND (a /bin/sh command line; tests only)
  // overrides it.
  std::vector<std::string> worker_command;
  std::chrono::milliseconds cancel_grace{10000};
  int max_attempts = 3;
  // Silence of a run's progress heartbeats after which it is killed and failed as `stalled`
  // (server/watchdog.hpp); 0 = no watchdog.
  std::chrono::milliseconds stall_timeout{300000};
  // Below this many free bytes on the data folder's file system new jobs get 507 and
  // /readyz says 503 (storage/disk_space.hpp).
  std::uint64_t min_free_bytes = 64ull << 20;
  // Kept allocated in the data folder and freed when the disk fills, so that the store can
  // still record a job's `no_space` failure; 0 = none.
  std::uint64_t space_reserve_bytes = 4ull << 20;
  // Where queued jobs run (server/job_runner.hpp): "local" (the worker pool) or "slurm"
  // (server/slurm_runner.hpp; `workers` and the watchdog do not apply).
  std::string backend = "local";
  SlurmOptions slurm;
  // The job folders and the bed cache: shared_dir/jobs and shared_dir/bed-cache, a folder
  // every Slurm node mounts at the same path; empty = the data folder. The job store stays
  // in the data folder.
  std::filesystem::path shared_dir;
};

class Daemon {
 public:
  // Opens the store, reads the token file and reconciles interrupted jobs. Throws.
  explicit Daemon(DaemonOptions options);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Binds, starts the workers and the HTTP thread; returns the bound port. Throws.
  int start();
  // Graceful stop (idempotent): see the file comment.
  void stop();
  int port() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace saltus::server
