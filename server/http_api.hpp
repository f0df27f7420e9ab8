// The REST surface of docs/api.md on cpp-httplib 0.11.4 regex routes (0.11 has no
// named path parameters). Error answers are problem+json; job status carries a weak ETag
// (W/"<id>.<version>") and answers If-None-Match with 304; `?wait=S` long-polls for a
// change. Handlers never run a simulation: they read and write the store and wake the
// worker pool.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "server/auth.hpp"
#include "server/connection_guard.hpp"
#include "server/daemon.hpp"
#include "server/metrics.hpp"
#include "server/worker_pool.hpp"
#include "solver/core/errors.hpp"
#include "storage/job_store.hpp"

namespace saltus::server {

// Wakes long polls when any job changes.
class ChangeNotifier {
 public:
  void notify();
  // Waits until notify() after `seen` or the deadline; returns the current generation.
  std::uint64_t wait(std::uint64_t seen, std::chrono::steady_clock::time_point deadline);
  std::uint64_t generation();
  void close();  // wakes every waiter for good (shutdown)

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::uint64_t generation_ = 0;
  bool closed_ = false;
};

// Answers of GET /v1/jobs by query string, valid while no job has changed (the
// ChangeNotifier generation they were built at): a poller of the list costs neither a query
// nor 50 serialisations, and the body is sent from the cache itself, not copied (a page of
// 50 jobs is ~80 KB, and copying it into every response cost more than sending it). Every
// change to the store notifies, as long polls need too.
class ListCache {
 public:
  using Body = std::shared_ptr<const std::string>;
  Body find(const std::string& query, std::uint64_t generation);
  void store(const std::string& query, std::uint64_t generation, Body body);

 private:
  static constexpr std::size_t kMaxEntries = 64;
  std::mutex mutex_;
  std::map<std::string, std::pair<std::uint64_t, Body>> entries_;
};

// Counts of answered requests for /metrics.
class RequestCounter {
 public:
  void count(const std::string& method, const std::string& route, int status);
  std::string prometheus_text();

 private:
  std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, std::uint64_t> counts_;
};

struct ApiContext {
  storage::JobStore& store;
  JobRunner& pool;  // the local worker pool or the Slurm runner (server/job_runner.hpp)
  const DaemonOptions& options;
  const TokenList& tokens;
  ChangeNotifier& changes;
  RequestCounter& requests;
  std::filesystem::path jobs_dir;
  std::atomic<bool>& stopping;
  LongPollSlots& long_polls;
  const GuardedServer& http;  // its connection counters, for /metrics
  JobMetrics& job_metrics;
  ListCache& list_cache;
};

void install_routes(httplib::Server& http, ApiContext& context);

// The job object of the contract, as JSON and as the text that status and list answers send.
nlohmann::json job_to_json(const storage::JobRecord& job);
std::string job_json_text(const storage::JobRecord& job);
// A route template for metrics: "/v1/jobs/{id}/summary" for "/v1/jobs/j_.../summary".
std::string route_template(const std::string& path);
// True for ids this daemon could have made (j_ and 16 hex digits): nothing else reaches
// the file system.
bool valid_job_id(const std::string& id);

// Shared with the sweep routes (server/sweep_api.hpp).
// Resolves splash_function.calibration_jobs into splash_function.calibration (POST /v1/jobs).
std::vector<solver::FieldError> resolve_calibration_jobs(ApiContext& ctx, nlohmann::json& doc);
// A POST with an Idempotency-Key header (docs/api.md): parses the key, scopes it to the
// owner and `route`, and looks it up with the body's SHA-256. Answers 400 (bad key), 422
// (the key was used with another body) or 409 (still in flight) and returns nullopt;
// otherwise the scope and the lookup (new or replay) for the caller to finish.
struct IdempotentRequest {
  std::string scope;
  storage::IdempotencyLookup lookup;
};
std::optional<IdempotentRequest> begin_idempotent_request(ApiContext& ctx,
                                                          const httplib::Request& req,
                                                          httplib::Response& res,
                                                          const std::string& owner,
                                                          const std::string& route,
                                                          const std::string& body);
// With authentication on, a job or a sweep (`what`, e.g. "job j_..."; problem type
// `problem_type`) is changed by the token that submitted it (`owner`) or by an admin
// (server/auth.hpp); otherwise answers 403 and returns false.
bool may_change_owned(ApiContext& ctx, const httplib::Request& req, httplib::Response& res,
                      const std::string& what, const std::string& owner,
                      const std::string& problem_type);
// An Idempotency-Key header's key (RFC 8941 sf-string or bare token); nullopt if malformed.
std::optional<std::string> parse_idempotency_key(const std::string& header);

}  // namespace saltus::server
