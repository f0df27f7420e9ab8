// The HTTP client every client verb of `saltus` (submit, wait, sweep ...) talks to the
// daemon with: its URL and timeouts, and the bearer token from --token or SALTUS_TOKEN
// (docs/cli.md).
#pragma once

#include <httplib.h>

#include "cli/commands.hpp"

namespace saltus::cli {

// Authorization: Bearer <token> when a token is given, else no header.
httplib::Headers auth_headers(const ClientOptions& options);
// A client for options.server, its read timeout longer than the longest long poll (30 s).
httplib::Client make_client(const ClientOptions& options);
// The exit status (ExitCode, docs/cli.md) for an answer that was not the expected one:
// 5 no answer, 2 an invalid request (400, 413, 422), else 1.
int exit_status_for(const httplib::Result& res);
// From now on SIGINT or SIGTERM ends the process with status 3 (kExitInterrupted).
void exit_3_when_interrupted();

}  // namespace saltus::cli
