// The subcommands of `saltus`; each returns the process exit status
// (0 success, 1 failed run, 2 invalid input).
#pragma once

#include <string>

namespace saltus::cli {

struct RunOptions {
  std::string config_path;
  std::string out_dir;
  std::string progress_path;
  bool resume = false;
  bool quiet = false;
};
int run_command(const RunOptions& options);

struct ServeOptions {
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string data_dir = "./saltus-data";
  int workers = 1;
  std::string token_file;
};
int serve_command(const ServeOptions& options);

}  // namespace saltus::cli
