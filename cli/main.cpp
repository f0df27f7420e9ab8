// The `saltus` executable: one job without a daemon (`run`), the daemon (`serve`), and
// the client verbs that talk to a daemon. See shared contract "Command line".
#include <string>

#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "server/daemon.hpp"
#include "solver/core/version.hpp"
#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  CLI::App app{"Saltus: DEM simulation of aeolian saltation over cohesive beds", "saltus"};
  app.set_version_flag("--version", saltus::solver::saltus_version());
  app.require_subcommand(1);
  // Every option's help shows its default; subcommands inherit this from the app.
  app.option_defaults()->always_capture_default();
  app.footer(saltus::cli::kExitCodesHelp);

  saltus::cli::RunOptions run;
  auto* run_cmd = app.add_subcommand("run", "run one job without a daemon");
  run_cmd->add_option("config", run.config_path, "job config (JSON)")->required();
  run_cmd->add_option("--out", run.out_dir, "output folder")->required();
  run_cmd->add_flag("--resume", run.resume, "continue from the last checkpoint in --out");
  run_cmd->add_option("--progress", run.progress_path,
                      "write progress JSON here (used by the daemon)");
  run_cmd->add_flag("--quiet", run.quiet, "no progress bar");
  run_cmd->add_option("--threads", run.threads,
                      "threads of a job whose numerics.threads is 0 (0 = every core)")
      ->check(CLI::Range(0, 1024));
  run_cmd->add_option("--bed-cache", run.bed_cache_dir,
                      "reuse settled beds stored in this folder, and store new ones there");
  run_cmd->add_option("--bed-cache-max-mb", run.bed_cache_max_mb,
                      "size cap of the bed cache (least recently used beds go first; 0 = none)")
      ->check(CLI::NonNegativeNumber);

  saltus::cli::ServeOptions serve;
  {  // the daemon's own defaults, so that --help shows them
    const saltus::server::DaemonOptions defaults;
    serve.max_particles = defaults.limits.max_particles;
    serve.max_particle_steps = defaults.limits.max_particle_steps;
    serve.max_queued_jobs = defaults.limits.max_queued_jobs;
    serve.cancel_grace_seconds = std::chrono::duration<double>(defaults.cancel_grace).count();
  }
  auto* serve_cmd = app.add_subcommand("serve", "start the daemon");
  serve_cmd->add_option("--port", serve.port, "TCP port (0 picks a free one and prints it)");
  serve_cmd->add_option("--host", serve.host, "address to listen on");
  serve_cmd->add_option("--data", serve.data_dir, "data folder (job store and results)");
  serve_cmd->add_option("--workers", serve.workers, "concurrent jobs")->check(CLI::Range(1, 256));
  serve_cmd->add_option("--token-file", serve.token_file,
                        "bearer tokens, one per line (enables auth)");
  serve_cmd->add_option("--log-format", serve.log_format, "text or json (JSON lines)");
  serve_cmd->add_option("--log-level", serve.log_level, "trace, debug, info, warn, error");
  serve_cmd->add_option("--max-particles", serve.max_particles, "limit: particles per job");
  serve_cmd->add_option("--max-particle-steps", serve.max_particle_steps,
                        "limit: particle-steps per job");
  serve_cmd->add_option("--max-queued", serve.max_queued_jobs, "limit: queued jobs (beyond: 429)");
  serve_cmd->add_option("--cancel-grace", serve.cancel_grace_seconds,
                        "seconds between SIGTERM and SIGKILL");
  serve_cmd
      ->add_option("--stall-timeout", serve.stall_timeout_seconds,
                   "seconds without a progress heartbeat after which a run is killed and its "
                   "job failed as stalled (0 = never)")
      ->check(CLI::NonNegativeNumber);
  serve_cmd
      ->add_option("--min-free-mb", serve.min_free_mb,
                   "free space the data folder keeps: below it new jobs get 507 and runs fail "
                   "as no_space")
      ->check(CLI::NonNegativeNumber);

  // The backend (docs/deployment.md, "Running on a Slurm cluster").
  serve_cmd->add_option("--backend", serve.backend, "where jobs run: local (worker pool) or slurm")
      ->check(CLI::IsMember({"local", "slurm"}));
  serve_cmd
      ->add_option("--shared-dir", serve.shared_dir,
                   "job folders and bed cache here, mounted at the same path on every "
                   "Slurm node (default: the data folder)")
      ->check(CLI::ExistingDirectory);
  serve_cmd->add_option("--slurm-partition", serve.slurm_partition, "sbatch --partition");
  serve_cmd->add_option("--slurm-account", serve.slurm_account, "sbatch --account");
  serve_cmd
      ->add_option("--slurm-cpus-per-job", serve.slurm_cpus_per_job,
                   "sbatch --cpus-per-task, OMP_NUM_THREADS and saltus run --threads")
      ->check(CLI::Range(1, 1024));
  serve_cmd
      ->add_option("--slurm-time-margin", serve.slurm_time_margin,
                   "time limit per job = this x the job's estimated run time")
      ->check(CLI::Range(1.0, 100.0));
  serve_cmd
      ->add_option("--slurm-min-time", serve.slurm_min_time_minutes,
                   "shortest time limit per job, minutes")
      ->check(CLI::Range(1, 525600));
  serve_cmd->add_option("--slurm-extra-args", serve.slurm_extra_args,
                        "more sbatch options, split on spaces (e.g. \"--qos=long --mem=4G\")");
  serve_cmd->add_option("--slurm-poll", serve.slurm_poll_seconds, "seconds between squeue polls")
      ->check(CLI::Range(0.1, 600.0));

  saltus::cli::MergeOptions merge;
  auto* merge_cmd = app.add_subcommand(
      "merge-calibrations",
      "pool the calibration tables of several jobs (same material and setup, other seeds) "
      "into one table for splash_function.calibration");
  merge_cmd
      ->add_option("inputs", merge.inputs,
                   "splash_calibration summaries (or saltation summaries with a "
                   "splash_table, or tables)")
      ->required()
      ->expected(2, -1)
      ->check(CLI::ExistingFile);
  merge_cmd->add_option("--out", merge.out_path, "the pooled table (JSON)")->required();

  saltus::cli::ClientOptions client;
  auto add_client = [&](const char* name, const char* help) {
    auto* cmd = app.add_subcommand(name, help);
    cmd->add_option("--server", client.server, "daemon URL")->envname("SALTUS_SERVER");
    cmd->add_option("--token", client.token, "bearer token (or SALTUS_TOKEN)");
    return cmd;
  };
  auto* submit_cmd = add_client("submit", "queue a job on a daemon; prints its id");
  submit_cmd->add_option("config", client.config_path, "job config (JSON)")->required();
  submit_cmd->add_option("--idempotency-key", client.idempotency_key, "retry-safe key");
  submit_cmd->add_flag("--wait", client.wait, "then wait for it, with a progress bar");
  auto* status_cmd = add_client("status", "print a job");
  status_cmd->add_option("id", client.job_id, "job id")->required();
  auto* wait_cmd = add_client("wait", "wait for a job to finish, with a progress bar");
  wait_cmd->add_option("id", client.job_id, "job id")->required();
  wait_cmd->add_option("--timeout", client.timeout_seconds,
                       "give up after this many seconds (exit 4; 0 = never)");
  wait_cmd->add_flag("--quiet", client.quiet, "no progress bar");
  auto* fetch_cmd =
      add_client("fetch", "download a job's summary, result.h5 and result.xmf (as ID.*)");
  fetch_cmd->add_option("id", client.job_id, "job id")->required();
  fetch_cmd->add_option("--out", client.out_dir,
                        "folder for ID.summary.json, ID.h5 and ID.xmf (which names ID.h5)");

  saltus::cli::ListOptions list;
  auto* list_cmd = add_client("list", "list jobs, newest first");
  list_cmd->add_option("--state", list.state, "only jobs in this state");
  list_cmd->add_option("--limit", list.limit, "at most this many")->check(CLI::Range(1, 500));
  auto* cancel_cmd = add_client("cancel", "cancel a queued or running job");
  cancel_cmd->add_option("id", client.job_id, "job id")->required();
  auto* log_cmd = add_client("log", "print a job's log");
  log_cmd->add_option("id", client.job_id, "job id")->required();

  // saltus sweep submit|status|wait|table|cancel (docs/sweeps.md)
  saltus::cli::SweepClientOptions sweep;
  auto* sweep_cmd = app.add_subcommand("sweep", "grids of jobs on a daemon");
  sweep_cmd->require_subcommand(1);
  auto add_sweep = [&](const char* name, const char* help) {
    auto* cmd = sweep_cmd->add_subcommand(name, help);
    cmd->add_option("--server", client.server, "daemon URL")->envname("SALTUS_SERVER");
    cmd->add_option("--token", client.token, "bearer token (or SALTUS_TOKEN)");
    return cmd;
  };
  auto* sweep_submit = add_sweep("submit", "queue a sweep; prints its id");
  sweep_submit->add_option("file", sweep.file, "sweep request (JSON: base, axes, seeds)")->required();
  sweep_submit->add_option("--idempotency-key", client.idempotency_key, "retry-safe key");
  sweep_submit->add_flag("--wait", client.wait, "then wait for it, with a progress bar");
  auto* sweep_status = add_sweep("status", "print a sweep");
  sweep_status->add_option("id", sweep.sweep_id, "sweep id")->required();
  auto* sweep_wait = add_sweep("wait", "wait for a sweep to finish, with a progress bar");
  sweep_wait->add_option("id", sweep.sweep_id, "sweep id")->required();
  sweep_wait->add_option("--timeout", client.timeout_seconds, "give up after this many seconds");
  sweep_wait->add_flag("--quiet", client.quiet, "no progress bar");
  auto* sweep_table = add_sweep("table", "print a sweep's aggregate table");
  sweep_table->add_option("id", sweep.sweep_id, "sweep id")->required();
  sweep_table->add_flag("--csv", sweep.csv, "CSV instead of JSON");
  sweep_table->add_option("--out", sweep.out_path, "write to this file");
  auto* sweep_cancel = add_sweep("cancel", "cancel every child of a sweep that has not ended");
  sweep_cancel->add_option("id", sweep.sweep_id, "sweep id")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version end here with 0; a usage error is exit 2 (docs/cli.md).
    return app.exit(e) == 0 ? saltus::cli::kExitOk : saltus::cli::kExitInvalid;
  }
  try {
    if (*run_cmd) return saltus::cli::run_command(run);
    if (*serve_cmd) return saltus::cli::serve_command(serve);
    if (*merge_cmd) return saltus::cli::merge_command(merge);
    if (*submit_cmd) return saltus::cli::submit_command(client);
    if (*status_cmd) return saltus::cli::status_command(client);
    if (*wait_cmd) return saltus::cli::wait_command(client);
    if (*fetch_cmd) return saltus::cli::fetch_command(client);
    if (*list_cmd) return saltus::cli::list_command(client, list);
    if (*cancel_cmd) return saltus::cli::cancel_command(client);
    if (*log_cmd) return saltus::cli::log_command(client);
    if (*sweep_submit) return saltus::cli::sweep_submit_command(client, sweep);
    if (*sweep_status) return saltus::cli::sweep_status_command(client, sweep);
    if (*sweep_wait) return saltus::cli::sweep_wait_command(client, sweep);
    if (*sweep_table) return saltus::cli::sweep_table_command(client, sweep);
    if (*sweep_cancel) return saltus::cli::sweep_cancel_command(client, sweep);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return saltus::cli::kExitJobFailed;
  }
  return 0;
}
