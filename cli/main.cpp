// The `saltus` executable: one job without a daemon (`run`), the daemon (`serve`), and
// the client verbs that talk to a daemon. See shared contract "Command line".
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <string>

#include "cli/commands.hpp"
#include "solver/version.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Saltus: DEM simulation of aeolian saltation over cohesive beds", "saltus"};
  app.set_version_flag("--version", saltus::solver::saltus_version());
  app.require_subcommand(1);

  saltus::cli::RunOptions run;
  auto* run_cmd = app.add_subcommand("run", "run one job without a daemon");
  run_cmd->add_option("config", run.config_path, "job config (JSON)")->required();
  run_cmd->add_option("--out", run.out_dir, "output folder")->required();
  run_cmd->add_flag("--resume", run.resume, "continue from the last checkpoint in --out");
  run_cmd->add_option("--progress", run.progress_path, "write progress JSON here (used by the daemon)");
  run_cmd->add_flag("--quiet", run.quiet, "no progress bar");

  saltus::cli::ServeOptions serve;
  auto* serve_cmd = app.add_subcommand("serve", "start the daemon");
  serve_cmd->add_option("--port", serve.port, "TCP port (0 picks a free one and prints it)");
  serve_cmd->add_option("--host", serve.host, "address to listen on");
  serve_cmd->add_option("--data", serve.data_dir, "data folder (job store and results)");
  serve_cmd->add_option("--workers", serve.workers, "concurrent jobs");
  serve_cmd->add_option("--token-file", serve.token_file, "bearer tokens, one per line (enables auth)");

  CLI11_PARSE(app, argc, argv);
  try {
    if (*run_cmd) return saltus::cli::run_command(run);
    if (*serve_cmd) return saltus::cli::serve_command(serve);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
