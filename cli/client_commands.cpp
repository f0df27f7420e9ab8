// The client verbs `saltus submit | status | wait | fetch`, which talk to a daemon over
// its REST API (docs/api.md). Exit status (ExitCode, docs/cli.md): 0 success, 1 a
// failed job or a refused request, 2 an invalid config (400, 413, 422) or bad arguments,
// 3 interrupted (SIGINT, SIGTERM), 4 `wait --timeout` passed, 5 no answer from the daemon.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <unistd.h>

#include "cli/commands.hpp"
#include "cli/daemon_client.hpp"
#include "cli/progress_bar.hpp"
#include "storage/xdmf_sidecar.hpp"

namespace saltus::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Prints a problem+json answer (or whatever came back) to stderr.
void report_error(const std::string& what, const httplib::Result& res) {
  if (!res) {
    std::cerr << "saltus: " << what << ": " << httplib::to_string(res.error())
              << " (is the daemon running at this --server?)\n";
    return;
  }
  std::cerr << "saltus: " << what << ": HTTP " << res->status;
  try {
    const auto problem = json::parse(res->body);
    if (problem.contains("detail")) std::cerr << ": " << problem["detail"].get<std::string>();
    std::cerr << "\n";
    if (problem.contains("errors"))
      for (const auto& e : problem["errors"])
        std::cerr << "  " << e.value("path", "") << ": " << e.value("message", "") << "\n";
  } catch (const json::exception&) {
    std::cerr << "\n";
  }
}

// "  eta 1 min 05 s" from the job's eta_seconds; "" while the daemon has no estimate.
std::string eta_text(const json& job) {
  if (!job.contains("eta_seconds") || !job["eta_seconds"].is_number()) return {};
  const long seconds = std::lround(std::max(0.0, job["eta_seconds"].get<double>()));
  char text[64];
  if (seconds >= 3600)
    std::snprintf(text, sizeof text, "  eta %ld h %02ld min", seconds / 3600, seconds / 60 % 60);
  else if (seconds >= 60)
    std::snprintf(text, sizeof text, "  eta %ld min %02ld s", seconds / 60, seconds % 60);
  else
    std::snprintf(text, sizeof text, "  eta %ld s", seconds);
  return text;
}

void draw_bar(ProgressBar& bar, const json& job) {
  std::optional<double> eta;
  if (job.contains("eta_seconds") && job["eta_seconds"].is_number())
    eta = job["eta_seconds"].get<double>();
  bar.draw(job.value("progress", 0.0), job.value("id", ""), job.value("state", ""), eta);
}

bool terminal(const std::string& state) {
  return state == "succeeded" || state == "failed" || state == "cancelled";
}

}  // namespace

int submit_command(const ClientOptions& o) {
  exit_3_when_interrupted();
  std::ifstream in(o.config_path);
  if (!in || fs::is_directory(o.config_path)) {
    std::cerr << "saltus submit: cannot read " << o.config_path << "\n";
    return kExitInvalid;
  }
  std::stringstream body;
  body << in.rdbuf();
  auto client = make_client(o);
  auto headers = auth_headers(o);
  if (!o.idempotency_key.empty())
    headers.emplace("Idempotency-Key", "\"" + o.idempotency_key + "\"");
  auto res = client.Post("/v1/jobs", headers, body.str(), "application/json");
  if (!res || res->status != 202) {
    report_error("submit", res);
    return exit_status_for(res);
  }
  const auto job = json::parse(res->body);
  std::cout << job["id"].get<std::string>() << std::endl;
  if (!o.wait) return 0;
  ClientOptions w = o;
  w.job_id = job["id"];
  return wait_command(w);
}

int status_command(const ClientOptions& o) {
  exit_3_when_interrupted();
  auto client = make_client(o);
  auto res = client.Get(("/v1/jobs/" + o.job_id).c_str(), auth_headers(o));
  if (!res || res->status != 200) {
    report_error("status", res);
    return exit_status_for(res);
  }
  std::cout << json::parse(res->body).dump(2) << std::endl;
  return 0;
}

int wait_command(const ClientOptions& o) {
  exit_3_when_interrupted();
  auto client = make_client(o);
  ProgressBar bar(std::cerr, !o.quiet && ::isatty(STDERR_FILENO));
  const auto started = std::chrono::steady_clock::now();
  // A daemon that restarts is back within seconds; one silent this long is unreachable.
  constexpr auto kUnreachableAfter = std::chrono::seconds(30);
  auto silent_since = std::chrono::steady_clock::time_point::min();  // min: answering
  std::string etag;
  json job;
  for (;;) {
    auto headers = auth_headers(o);
    if (!etag.empty()) headers.emplace("If-None-Match", etag);
    auto res = client.Get(("/v1/jobs/" + o.job_id + "?wait=30").c_str(), headers);
    if (!res) {
      const auto now = std::chrono::steady_clock::now();
      if (silent_since == std::chrono::steady_clock::time_point::min()) silent_since = now;
      if (now - silent_since >= kUnreachableAfter) {
        bar.finish();
        report_error("wait", res);
        return kExitUnreachable;
      }
      std::this_thread::sleep_for(std::chrono::seconds(1));
    } else if (res->status != 200 && res->status != 304) {
      bar.finish();
      report_error("wait", res);
      return exit_status_for(res);
    } else if (res->status == 200) {
      silent_since = std::chrono::steady_clock::time_point::min();
      job = json::parse(res->body);
      etag = res->get_header_value("ETag");
      if (bar.enabled())
        draw_bar(bar, job);
      else if (!o.quiet)
        std::cerr << o.job_id << ": " << job.value("state", "") << " "
                  << static_cast<int>(100 * job.value("progress", 0.0)) << "%" << eta_text(job)
                  << "\n";
      if (terminal(job.value("state", ""))) break;
    }
    if (o.timeout_seconds > 0 &&
        std::chrono::steady_clock::now() - started > std::chrono::seconds(o.timeout_seconds)) {
      bar.finish();
      std::cerr << "saltus wait: " << o.job_id << " still " << job.value("state", "?") << " after "
                << o.timeout_seconds << " s\n";
      return kExitTimeout;
    }
  }
  bar.finish();
  const std::string state = job.value("state", "");
  std::cout << o.job_id << " " << state;
  if (job.contains("error") && job["error"].is_object())
    std::cout << ": " << job["error"].value("code", "") << ": "
              << job["error"].value("message", "");
  std::cout << std::endl;
  return state == "succeeded" ? kExitOk : kExitJobFailed;
}

int fetch_command(const ClientOptions& o) {
  exit_3_when_interrupted();
  auto client = make_client(o);
  fs::create_directories(o.out_dir);
  std::vector<fs::path> written;
  auto summary = client.Get(("/v1/jobs/" + o.job_id + "/summary").c_str(), auth_headers(o));
  if (summary && summary->status == 200) {
    const fs::path summary_path = fs::path(o.out_dir) / (o.job_id + ".summary.json");
    std::ofstream(summary_path) << json::parse(summary->body).dump(2) << "\n";
    written.push_back(summary_path);
  } else if (summary && summary->status == 409) {
    // A job that did not succeed has no summary; its partial result may still be served.
    std::cerr << "saltus fetch: " << o.job_id << " has no summary (it did not succeed)\n";
  } else {
    report_error("fetch summary", summary);
    return exit_status_for(summary);
  }

  // result.h5, resumable: a .part file continues with Range and If-Range (the ETag saved
  // beside it), so an interrupted download of a large file does not start over.
  const fs::path final_path = fs::path(o.out_dir) / (o.job_id + ".h5");
  const fs::path part = final_path.string() + ".part";
  const fs::path part_etag = final_path.string() + ".part.etag";
  std::uintmax_t have = 0;
  std::string etag;
  if (fs::exists(part) && fs::exists(part_etag)) {
    have = fs::file_size(part);
    std::ifstream(part_etag) >> etag;
  }
  auto headers = auth_headers(o);
  if (have > 0 && !etag.empty()) {
    headers.emplace("Range", "bytes=" + std::to_string(have) + "-");
    headers.emplace("If-Range", etag);
  }
  std::ofstream out;
  int status = 0;
  bool partial = false;
  auto res = client.Get(("/v1/jobs/" + o.job_id + "/result.h5").c_str(), headers,
                        [&](const httplib::Response& r) {
                          status = r.status;
                          partial = r.get_header_value("Saltus-Result-Partial") == "true";
                          if (r.status == 206)
                            out.open(part, std::ios::binary | std::ios::app);
                          else if (r.status == 200) {
                            out.open(part, std::ios::binary | std::ios::trunc);
                            std::ofstream(part_etag) << r.get_header_value("ETag");
                          }
                          return r.status == 200 || r.status == 206;
                        },
                        [&](const char* data, size_t n) {
                          out.write(data, static_cast<std::streamsize>(n));
                          return static_cast<bool>(out);
                        });
  out.close();
  if (!res || (status != 200 && status != 206)) {
    report_error("fetch result.h5", res);
    return exit_status_for(res);
  }
  // A partial result keeps its own name, so it is never taken for a finished one.
  const fs::path h5_path = partial ? fs::path(o.out_dir) / (o.job_id + ".partial.h5") : final_path;
  fs::rename(part, h5_path);
  std::error_code ec;
  fs::remove(part_etag, ec);
  written.push_back(h5_path);
  if (partial)
    std::cerr << "saltus fetch: " << o.job_id
              << " ended before finalizing its result: " << h5_path.string()
              << " holds what the run wrote up to its last flush\n";

  // result.xmf, renamed to match: ID.xmf names ID.h5 (storage/xdmf_sidecar.hpp).
  if (!partial) {
    auto xmf = client.Get(("/v1/jobs/" + o.job_id + "/result.xmf").c_str(), auth_headers(o));
    if (xmf && xmf->status == 200) {
      const fs::path xmf_path = fs::path(o.out_dir) / (o.job_id + ".xmf");
      std::ofstream(xmf_path, std::ios::binary)
          << storage::rename_xdmf_h5_file(xmf->body, "result.h5", h5_path.filename().string());
      written.push_back(xmf_path);
    } else if (!xmf || xmf->status != 404) {
      report_error("fetch result.xmf", xmf);
      return exit_status_for(xmf);
    }
  }
  for (const auto& path : written) std::cout << path.string() << "\n";
  std::cout << std::flush;
  return kExitOk;
}

}  // namespace saltus::cli
