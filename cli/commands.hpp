// The subcommands of `saltus`; each returns the process exit status (ExitCode, documented
// in docs/cli.md and in `saltus --help`).
#pragma once

#include <string>
#include <vector>

namespace saltus::cli {

enum ExitCode : int {
  kExitOk = 0,
  kExitJobFailed = 1,    // the job (or run) failed, or the daemon refused the request
  kExitInvalid = 2,      // usage error or invalid input (config, arguments)
  kExitInterrupted = 3,  // stopped by SIGINT or SIGTERM (`run`: after a checkpoint)
  kExitTimeout = 4,      // `wait --timeout` passed before the job ended
  kExitUnreachable = 5,  // no answer from the daemon
};
inline constexpr const char* kExitCodesHelp =
    "Exit status: 0 ok, 1 job failed (or request refused), 2 usage or invalid input, "
    "3 interrupted, 4 timeout, 5 server unreachable (docs/cli.md).";

struct RunOptions {
  std::string config_path;
  std::string out_dir;
  std::string progress_path;
  bool resume = false;
  bool quiet = false;
  std::string bed_cache_dir;         // settled beds kept here (storage/hdf5_bed_cache.hpp)
  long long bed_cache_max_mb = 0;    // 0 = no size cap
  int threads = 0;                   // for numerics.threads 0; 0 = every core
};
int run_command(const RunOptions& options);

struct ServeOptions {
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string data_dir = "./saltus-data";
  int workers = 1;
  std::string token_file;
  std::string log_format = "text";  // text | json (JSON lines)
  std::string log_level = "info";
  long long max_particles = 0;  // 0 = the daemon's default limit
  double max_particle_steps = 0;
  long long max_queued_jobs = 0;
  double cancel_grace_seconds = -1;    // < 0 = the default (10 s)
  double stall_timeout_seconds = 300;  // watchdog on progress heartbeats; 0 = off
  long long min_free_mb = 64;          // below: new jobs get 507, /readyz 503
  std::string backend = "local";       // local | slurm (server/job_runner.hpp)
  std::string shared_dir;              // "" = the data folder
  std::string slurm_partition, slurm_account, slurm_extra_args;
  int slurm_cpus_per_job = 1;
  double slurm_time_margin = 2.0;
  int slurm_min_time_minutes = 10;
  double slurm_poll_seconds = 1.0;
};
int serve_command(const ServeOptions& options);

// Pools calibration tables (cli/merge_command.cpp).
struct MergeOptions {
  std::vector<std::string> inputs;  // summaries or tables, at least two
  std::string out_path;             // the pooled table (JSON)
};
int merge_command(const MergeOptions& options);

// The client verbs: talk to a daemon over REST (docs/api.md "Command line").
struct ClientOptions {
  std::string server = "http://127.0.0.1:8080";
  std::string token;            // or SALTUS_TOKEN
  std::string config_path;      // submit
  std::string job_id;           // status, wait, fetch
  std::string out_dir = ".";    // fetch
  std::string idempotency_key;  // submit
  int timeout_seconds = 0;      // wait: 0 = no limit
  bool quiet = false;
  bool wait = false;  // submit --wait
};
int submit_command(const ClientOptions& options);
int status_command(const ClientOptions& options);
int wait_command(const ClientOptions& options);
int fetch_command(const ClientOptions& options);

// More client verbs (cli/sweep_command.cpp): `saltus list | cancel | log` for jobs and
// `saltus sweep submit | status | wait | table | cancel` for sweeps (docs/sweeps.md).
struct ListOptions {
  std::string state;  // "" = every state
  int limit = 50;
};
int list_command(const ClientOptions& options, const ListOptions& list);
int cancel_command(const ClientOptions& options);
int log_command(const ClientOptions& options);

struct SweepClientOptions {
  std::string file;             // sweep submit: the sweep request (JSON)
  std::string sweep_id;         // status, wait, table, cancel
  bool csv = false;             // table: CSV instead of JSON
  std::string out_path;         // table: write here instead of stdout
};
int sweep_submit_command(const ClientOptions& options, const SweepClientOptions& sweep);
int sweep_status_command(const ClientOptions& options, const SweepClientOptions& sweep);
int sweep_wait_command(const ClientOptions& options, const SweepClientOptions& sweep);
int sweep_table_command(const ClientOptions& options, const SweepClientOptions& sweep);
int sweep_cancel_command(const ClientOptions& options, const SweepClientOptions& sweep);

}  // namespace saltus::cli
