// HttpServer: the daemon's HTTP front end on cpp-httplib 0.11.4 (Debian). It owns the
// listening socket and its thread pool; simulations never run on its threads.
#pragma once

#include <memory>
#include <string>

namespace saltus::server {

struct HttpServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0 picks a free port
  int threads = 8;
};

class HttpServer {
 public:
  explicit HttpServer(HttpServerOptions options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds the socket; returns the port actually bound. Throws std::runtime_error.
  int bind();
  // Serves until stop() is called (blocking).
  void serve();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace saltus::server
