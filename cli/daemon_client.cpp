#include "cli/daemon_client.hpp"

#include <cstdlib>
#include <string>

#include <signal.h>
#include <unistd.h>

namespace saltus::cli {
namespace {

// SIGINT or SIGTERM while a client verb waits on the daemon: end with status 3. Only
// async-signal-safe calls (write, _exit) in the handler.
extern "C" void on_client_interrupt(int) {
  static const char text[] = "\nsaltus: interrupted\n";
  [[maybe_unused]] const auto n = ::write(STDERR_FILENO, text, sizeof text - 1);
  ::_exit(kExitInterrupted);
}

}  // namespace

void exit_3_when_interrupted() {
  struct sigaction action {};
  action.sa_handler = on_client_interrupt;
  sigemptyset(&action.sa_mask);
  ::sigaction(SIGINT, &action, nullptr);
  ::sigaction(SIGTERM, &action, nullptr);
}

int exit_status_for(const httplib::Result& res) {
  if (!res) return kExitUnreachable;
  if (res->status == 400 || res->status == 413 || res->status == 422) return kExitInvalid;
  return kExitJobFailed;
}

httplib::Headers auth_headers(const ClientOptions& o) {
  std::string token = o.token;
  if (token.empty())
    if (const char* env = std::getenv("SALTUS_TOKEN")) token = env;
  httplib::Headers headers;
  if (!token.empty()) headers.emplace("Authorization", "Bearer " + token);
  return headers;
}

httplib::Client make_client(const ClientOptions& o) {
  httplib::Client client(o.server);
  client.set_connection_timeout(5);
  client.set_read_timeout(40);  // longer than the longest long poll (30 s)
  return client;
}

}  // namespace saltus::cli
