// Runs the real `saltus` executable (SALTUS_BINARY, set by tests/CMakeLists.txt) with a
// command line, as a user's shell would, and returns its exit status and what it printed
// (standard output and error together).
#pragma once

#include <cstdio>
#include <string>

#include <sys/wait.h>

namespace saltus::testing {

struct CommandOutput {
  int status = -1;  // the exit status; -1 when it could not start or was killed by a signal
  std::string text;
};

// `args` is appended to the binary's path as shell words (quote them as a shell would).
inline CommandOutput run_saltus(const std::string& args) {
  const std::string command = std::string(SALTUS_BINARY) + " " + args + " 2>&1";
  CommandOutput out;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) return out;
  char buffer[4096];
  size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) out.text.append(buffer, n);
  const int status = ::pclose(pipe);
  out.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

}  // namespace saltus::testing
