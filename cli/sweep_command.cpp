// The client verbs `saltus list | cancel | log` (jobs) and `saltus sweep submit | status |
// wait | table | cancel` (docs/sweeps.md), over the daemon's REST API. Exit status
// (ExitCode, docs/cli.md): 0 success, 1 a failed sweep, job or refused request, 2 an invalid
// request (400, 413, 422) or arguments, 3 interrupted, 4 `sweep wait --timeout` passed, 5 no
// answer from the daemon.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include <httplib.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "cli/commands.hpp"
#include "cli/daemon_client.hpp"
#include "cli/progress_bar.hpp"

namespace saltus::cli {
namespace {

using nlohmann::json;

// Prints a problem+json answer (detail, then each error's pointer) to stderr; returns the
// exit status it stands for.
int fail(const std::string& what, const httplib::Result& res) {
  if (!res) {
    std::cerr << "saltus: " << what << ": " << httplib::to_string(res.error())
              << " (is the daemon running at this --server?)\n";
    return exit_status_for(res);
  }
  std::cerr << "saltus: " << what << ": HTTP " << res->status;
  try {
    const auto problem = json::parse(res->body);
    if (problem.contains("detail")) std::cerr << ": " << problem["detail"].get<std::string>();
    std::cerr << "\n";
    if (problem.contains("errors"))
      for (const auto& e : problem["errors"]) {
        std::cerr << "  " << e.value("path", "") << ": " << e.value("message", "");
        if (e.contains("point")) std::cerr << " (point " << e["point"].dump() << ")";
        std::cerr << "\n";
      }
  } catch (const json::exception&) {
    std::cerr << "\n";
  }
  return exit_status_for(res);
}

bool terminal(const std::string& state) {
  return state == "succeeded" || state == "failed" || state == "cancelled";
}

void draw_sweep(const json& sweep, ProgressBar& bar) {
  const double fraction = sweep.value("progress", 0.0);
  std::optional<double> eta;
  if (sweep.contains("eta_seconds") && sweep["eta_seconds"].is_number())
    eta = sweep["eta_seconds"].get<double>();
  const json counts = sweep.value("counts", json::object());
  const std::string done = std::to_string(counts.value("succeeded", 0)) + "/" +
                           std::to_string(sweep.value("children", json::array()).size());
  if (!bar.enabled()) {
    std::cerr << sweep.value("id", "") << ": " << sweep.value("state", "") << " "
              << static_cast<int>(100 * fraction) << "% (" << done << " succeeded)\n";
    return;
  }
  bar.draw(fraction, sweep.value("id", ""), sweep.value("state", "") + " " + done, eta);
}

}  // namespace

int list_command(const ClientOptions& o, const ListOptions& list) {
  std::string path = "/v1/jobs?view=basic&limit=" + std::to_string(list.limit);
  if (!list.state.empty()) path += "&state=" + httplib::detail::encode_query_param(list.state);
  auto res = make_client(o).Get(path.c_str(), auth_headers(o));
  if (!res || res->status != 200) return fail("list", res);
  const json page = json::parse(res->body);
  for (const auto& job : page["jobs"]) {
    std::printf("%s  %-10s %-18s %5.1f%%  %s  %s\n", job.value("id", "").c_str(),
                job.value("state", "").c_str(), job.value("scene", "").c_str(),
                100.0 * job.value("progress", 0.0), job.value("created_at", "").c_str(),
                job.value("name", "").c_str());
  }
  return 0;
}

int cancel_command(const ClientOptions& o) {
  auto res = make_client(o).Post(("/v1/jobs/" + o.job_id + "/cancel").c_str(), auth_headers(o), "",
                                 "application/json");
  if (!res || (res->status != 202 && res->status != 200)) return fail("cancel", res);
  std::cout << o.job_id << " " << json::parse(res->body).value("state", "") << std::endl;
  return 0;
}

int log_command(const ClientOptions& o) {
  auto res = make_client(o).Get(("/v1/jobs/" + o.job_id + "/log").c_str(), auth_headers(o));
  if (!res || res->status != 200) return fail("log", res);
  std::cout << res->body << std::flush;
  return 0;
}

int sweep_submit_command(const ClientOptions& o, const SweepClientOptions& s) {
  std::ifstream in(s.file);
  if (!in) {
    std::cerr << "saltus sweep submit: cannot read " << s.file << "\n";
    return 2;
  }
  std::stringstream body;
  body << in.rdbuf();
  auto headers = auth_headers(o);
  if (!o.idempotency_key.empty())
    headers.emplace("Idempotency-Key", "\"" + o.idempotency_key + "\"");
  auto res = make_client(o).Post("/v1/sweeps", headers, body.str(), "application/json");
  if (!res || res->status != 202) return fail("sweep submit", res);
  const json sweep = json::parse(res->body);
  std::cout << sweep["id"].get<std::string>() << std::endl;
  if (!o.wait) return 0;
  SweepClientOptions w = s;
  w.sweep_id = sweep["id"];
  return sweep_wait_command(o, w);
}

int sweep_status_command(const ClientOptions& o, const SweepClientOptions& s) {
  auto res = make_client(o).Get(("/v1/sweeps/" + s.sweep_id).c_str(), auth_headers(o));
  if (!res || res->status != 200) return fail("sweep status", res);
  std::cout << json::parse(res->body).dump(2) << std::endl;
  return 0;
}

int sweep_wait_command(const ClientOptions& o, const SweepClientOptions& s) {
  exit_3_when_interrupted();
  auto client = make_client(o);
  ProgressBar bar(std::cerr, !o.quiet && ::isatty(STDERR_FILENO));
  const auto started = std::chrono::steady_clock::now();
  json sweep;
  // A daemon that restarts answers again within seconds; one silent for this long is gone.
  constexpr auto kUnreachableAfter = std::chrono::seconds(30);
  auto silent_since = std::chrono::steady_clock::time_point::min();
  for (;;) {
    auto res = client.Get(("/v1/sweeps/" + s.sweep_id + "?wait=30").c_str(), auth_headers(o));
    if (!res) {
      const auto now = std::chrono::steady_clock::now();
      if (silent_since == std::chrono::steady_clock::time_point::min()) silent_since = now;
      if (now - silent_since >= kUnreachableAfter) {
        bar.finish();
        return fail("sweep wait", res);
      }
      std::this_thread::sleep_for(std::chrono::seconds(1));
    } else if (res->status != 200) {
      return fail("sweep wait", res);
    } else {
      silent_since = std::chrono::steady_clock::time_point::min();
      sweep = json::parse(res->body);
      if (!o.quiet) draw_sweep(sweep, bar);
      if (terminal(sweep.value("state", ""))) break;
    }
    if (o.timeout_seconds > 0 &&
        std::chrono::steady_clock::now() - started > std::chrono::seconds(o.timeout_seconds)) {
      bar.finish();
      std::cerr << "saltus sweep wait: " << s.sweep_id << " still " << sweep.value("state", "?")
                << " after " << o.timeout_seconds << " s\n";
      return kExitTimeout;
    }
  }
  bar.finish();
  const std::string state = sweep.value("state", "");
  std::cout << s.sweep_id << " " << state << std::endl;
  return state == "succeeded" ? kExitOk : kExitJobFailed;
}

int sweep_table_command(const ClientOptions& o, const SweepClientOptions& s) {
  auto headers = auth_headers(o);
  headers.emplace("Accept", s.csv ? "text/csv" : "application/json");
  auto res = make_client(o).Get(("/v1/sweeps/" + s.sweep_id + "/table").c_str(), headers);
  if (!res || res->status != 200) return fail("sweep table", res);
  const std::string text = s.csv ? res->body : json::parse(res->body).dump(2) + "\n";
  if (s.out_path.empty()) {
    std::cout << text << std::flush;
  } else {
    std::ofstream out(s.out_path, std::ios::binary);
    out << text;
    if (!out) {
      std::cerr << "saltus sweep table: cannot write " << s.out_path << "\n";
      return 1;
    }
  }
  return 0;
}

int sweep_cancel_command(const ClientOptions& o, const SweepClientOptions& s) {
  auto res = make_client(o).Post(("/v1/sweeps/" + s.sweep_id + "/cancel").c_str(), auth_headers(o),
                                 "", "application/json");
  if (!res || (res->status != 202 && res->status != 200)) return fail("sweep cancel", res);
  std::cout << s.sweep_id << " " << json::parse(res->body).value("state", "") << std::endl;
  return 0;
}

}  // namespace saltus::cli
