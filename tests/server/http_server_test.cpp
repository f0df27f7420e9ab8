#include "server/http_server.hpp"

#include <gtest/gtest.h>
#include <httplib.h>

#include <thread>

namespace saltus::server {
namespace {

TEST(HttpServer, AnswersHealthzOnAFreePort) {
  HttpServer server({"127.0.0.1", 0, 2});
  const int port = server.bind();
  ASSERT_GT(port, 0);
  std::thread serving([&] { server.serve(); });
  httplib::Client client("127.0.0.1", port);
  auto res = client.Get("/healthz");
  for (int attempt = 0; attempt < 50 && !res; ++attempt) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    res = client.Get("/healthz");
  }
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->body, R"({"status":"ok"})");
  server.stop();
  serving.join();
}

}  // namespace
}  // namespace saltus::server
