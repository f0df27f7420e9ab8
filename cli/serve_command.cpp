#include <spdlog/spdlog.h>

#include <csignal>
#include <iostream>

#include "cli/commands.hpp"
#include "server/http_server.hpp"

namespace saltus::cli {

int serve_command(const ServeOptions& options) {
  server::HttpServer http({options.host, options.port, 8});
  const int port = http.bind();
  std::cout << "saltus serve: listening on http://" << options.host << ":" << port << std::endl;
  http.serve();
  return 0;
}

}  // namespace saltus::cli
