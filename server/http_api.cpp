#include "server/http_api.hpp"

#include <algorithm>
#include <fstream>
#include <random>
#include <regex>

#include <spdlog/spdlog.h>
#include <sys/statvfs.h>

#include "server/embedded_spec.hpp"
#include "server/file_download.hpp"
#include "server/json_document.hpp"
#include "server/problem.hpp"
#include "solver/config/job_config.hpp"
#include "solver/config/job_config_schema.hpp"
#include "solver/config/scene_registry.hpp"
#include "solver/core/sha256.hpp"
#include "solver/scenes/job_estimate.hpp"
#include "solver/splash/splash_function.hpp"
#include "solver/core/version.hpp"
#include "storage/atomic_file.hpp"
#include "storage/disk_space.hpp"

namespace saltus::server {

namespace fs = std::filesystem;
using nlohmann::json;
using storage::JobRecord;
using storage::JobState;

// ---------------------------------------------------------------- helpers

void ChangeNotifier::notify() {
  std::lock_guard lock(mutex_);
  ++generation_;
  cv_.notify_all();
}

std::uint64_t ChangeNotifier::wait(std::uint64_t seen,
                                   std::chrono::steady_clock::time_point deadline) {
  std::unique_lock lock(mutex_);
  cv_.wait_until(lock, deadline, [&] { return closed_ || generation_ != seen; });
  return generation_;
}

std::uint64_t ChangeNotifier::generation() {
  std::lock_guard lock(mutex_);
  return generation_;
}

void ChangeNotifier::close() {
  std::lock_guard lock(mutex_);
  closed_ = true;
  cv_.notify_all();
}

ListCache::Body ListCache::find(const std::string& query, std::uint64_t generation) {
  std::lock_guard lock(mutex_);
  const auto it = entries_.find(query);
  if (it == entries_.end() || it->second.first != generation) return nullptr;
  return it->second.second;
}

void ListCache::store(const std::string& query, std::uint64_t generation, Body body) {
  std::lock_guard lock(mutex_);
  if (entries_.size() >= kMaxEntries && !entries_.count(query)) entries_.clear();
  entries_[query] = {generation, std::move(body)};
}

void RequestCounter::count(const std::string& method, const std::string& route, int status) {
  std::lock_guard lock(mutex_);
  ++counts_[{method, route, status}];
}

std::string RequestCounter::prometheus_text() {
  std::lock_guard lock(mutex_);
  std::string out =
      "# HELP saltus_http_requests_total HTTP requests answered, by method, route and status.\n"
      "# TYPE saltus_http_requests_total counter\n";
  for (const auto& [key, n] : counts_) {
    const auto& [method, route, status] = key;
    out += "saltus_http_requests_total{method=\"" + method + "\",route=\"" + route + "\",code=\"" +
           std::to_string(status) + "\"} " + std::to_string(n) + "\n";
  }
  return out;
}

bool valid_job_id(const std::string& id) {
  if (id.size() != 18 || id.compare(0, 2, "j_") != 0) return false;
  for (size_t i = 2; i < id.size(); ++i) {
    const char c = id[i];
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

std::string route_template(const std::string& path) {
  static const std::regex job_path(R"(^/v1/jobs/[^/]+(/[A-Za-z0-9_.]+)?$)");
  std::smatch m;
  if (std::regex_match(path, m, job_path)) return "/v1/jobs/{id}" + m[1].str();
  static const std::regex sweep_path(R"(^/v1/sweeps/[^/]+(/[A-Za-z0-9_.]+)?$)");
  if (std::regex_match(path, m, sweep_path)) return "/v1/sweeps/{id}" + m[1].str();
  if (path == "/v1/sweeps") return path;
  static const std::set<std::string> fixed = {
      "/v1/jobs", "/v1/scenes", "/v1/limits", "/v1/openapi.json",
      "/healthz", "/readyz",    "/metrics",   "/v1/job_config.schema.json"};
  return fixed.count(path) ? path : "other";
}

namespace {

std::string new_job_id() {
  static std::mutex mutex;
  static std::random_device device;  // getrandom(2)
  std::lock_guard lock(mutex);
  std::uniform_int_distribution<unsigned> hex(0, 15);
  std::string id = "j_";
  for (int i = 0; i < 16; ++i) id += "0123456789abcdef"[hex(device)];
  return id;
}

json nullable_time(const std::string& t) {
  return t.empty() ? json(nullptr) : json(t);
}

std::string weak_etag(const JobRecord& job) {
  return "W/\"" + job.id + "." + std::to_string(job.version) + "\"";
}

// If-None-Match holds the job's current weak ETag (weak comparison, RFC 9110 §8.8.3.2).
bool etag_matches(const httplib::Request& req, const std::string& etag) {
  if (!req.has_header("If-None-Match")) return false;
  const std::string inm = req.get_header_value("If-None-Match");
  if (inm == "*") return true;
  const std::string opaque = etag.substr(2);  // without W/
  return inm.find(opaque) != std::string::npos;
}

void send_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void not_found(httplib::Response& res, const std::string& id) {
  send_problem(res, 404, "job-not-found", "Not Found", "no job with id " + id);
}

// Validates the id of a /v1/jobs/{id} route and loads the job, answering 400/404 itself.
std::optional<JobRecord> load_job(ApiContext& ctx, const httplib::Request& req,
                                  httplib::Response& res) {
  const std::string id = req.matches[1];
  if (!valid_job_id(id)) {
    send_problem(res, 400, "invalid-job-id", "Bad Request",
                 "a job id is j_ followed by 16 lowercase hex digits");
    return std::nullopt;
  }
  auto job = ctx.store.get(id);
  if (!job) not_found(res, id);
  return job;
}

std::optional<long> int_param(const httplib::Request& req, const std::string& name, long min,
                              long max, httplib::Response& res, bool& bad) {
  if (!req.has_param(name.c_str())) return std::nullopt;
  const std::string text = req.get_param_value(name.c_str());
  long value = 0;
  bool ok = !text.empty() && text.size() < 12;
  for (char c : text) ok = ok && c >= '0' && c <= '9';
  if (ok) value = std::stol(text);
  if (!ok || value < min || value > max) {
    bad = true;
    send_problem(
        res, 400, "invalid-parameter", "Bad Request",
        name + " must be an integer from " + std::to_string(min) + " to " + std::to_string(max),
        {{"errors",
          json::array({{{"path", "?" + name}, {"message", "out of range or not an integer"}}})}});
    return std::nullopt;
  }
  return value;
}

std::string fmt_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

// ---------------------------------------------------------------- job submission

}  // namespace

// An Idempotency-Key is an RFC 8941 sf-string ("..."); a bare token is accepted too.
std::optional<std::string> parse_idempotency_key(const std::string& header) {
  std::string key = header;
  if (key.size() >= 2 && key.front() == '"' && key.back() == '"')
    key = key.substr(1, key.size() - 2);
  if (key.empty() || key.size() > 255) return std::nullopt;
  for (char c : key)
    if (c < 0x20 || c > 0x7e || c == '"' || c == '\\') return std::nullopt;
  return key;
}

namespace {

struct Answer {
  int status = 0;
  std::string body;
  std::string content_type;
  std::string location;
};

void send_answer(httplib::Response& res, const Answer& a) {
  if (a.status == 429) res.set_header("Retry-After", "10");
  if (a.status == 202) res.set_header("Retry-After", "1");  // a polling hint (RFC 9110 §10.2.3)
  res.status = a.status;
  res.set_content(a.body, a.content_type);
  if (!a.location.empty()) res.set_header("Location", a.location);
}

Answer problem_answer(int status, const std::string& slug, const std::string& title,
                      const std::string& detail, const json& extensions = json::object()) {
  json body = problem_document(status, slug, title, detail);
  for (const auto& [k, v] : extensions.items()) body[k] = v;
  return {status,
          body.dump(-1, ' ', false, json::error_handler_t::replace),
          "application/problem+json",
          {}};
}

}  // namespace

// splash_function.calibration_jobs: ids of succeeded calibration jobs on this daemon whose
// tables the job uses, pooled when there are several (solver::merge_calibrations). They are
// resolved here, before validation, into splash_function.calibration, so the stored job
// holds its own table: deleting a calibration job, or a restart, changes nothing for it, and
// a table of megabytes need not pass max_body_bytes. Returns the problems, at
// /splash_function/calibration_jobs[/k].
std::optional<IdempotentRequest> begin_idempotent_request(ApiContext& ctx,
                                                          const httplib::Request& req,
                                                          httplib::Response& res,
                                                          const std::string& owner,
                                                          const std::string& route,
                                                          const std::string& body) {
  const size_t key_count = req.get_header_value_count("Idempotency-Key");
  const auto key = key_count == 1 ? parse_idempotency_key(req.get_header_value("Idempotency-Key"))
                                  : std::nullopt;
  if (!key) {
    send_problem(res, 400, "invalid-idempotency-key", "Bad Request",
                 "Idempotency-Key must be one quoted string of 1 to 255 printable characters");
    return std::nullopt;
  }
  IdempotentRequest request;
  request.scope = owner + "\n" + route + "\n" + *key;
  request.lookup = ctx.store.begin_idempotent(request.scope, solver::sha256_hex(body));
  using Kind = storage::IdempotencyLookup::Kind;
  if (request.lookup.kind == Kind::kMismatch) {
    send_problem(res, 422, "idempotency-key-reused", "Unprocessable Content",
                 "this Idempotency-Key was used with a different body");
    return std::nullopt;
  }
  if (request.lookup.kind == Kind::kInFlight) {
    res.set_header("Retry-After", "1");
    send_problem(res, 409, "idempotency-key-in-flight", "Conflict",
                 "a request with this Idempotency-Key is still being processed");
    return std::nullopt;
  }
  return request;
}

bool may_change_owned(ApiContext& ctx, const httplib::Request& req, httplib::Response& res,
                      const std::string& what, const std::string& owner,
                      const std::string& problem_type) {
  if (!ctx.tokens.enabled()) return true;
  if (req.get_header_value("X-Saltus-Role") == "admin") return true;
  if (!owner.empty() && owner == req.get_header_value("X-Saltus-Owner")) return true;
  send_problem(res, 403, problem_type, "Forbidden",
               what + " belongs to another token; its owner or an admin may change it",
               {{"owner", owner}});
  return false;
}

std::vector<solver::FieldError> resolve_calibration_jobs(ApiContext& ctx, json& doc) {
  std::vector<solver::FieldError> errors;
  if (!doc.is_object()) return errors;
  const auto sf = doc.find("splash_function");
  if (sf == doc.end() || !sf->is_object()) return errors;
  const auto ids = sf->find("calibration_jobs");
  if (ids == sf->end()) return errors;
  const std::string at = "/splash_function/calibration_jobs";
  if (!ids->is_array() || ids->empty() || ids->size() > 64) {
    errors.push_back({at, "must be an array of 1 to 64 job ids"});
    return errors;
  }
  if (const auto c = sf->find("calibration"); c != sf->end() && !c->is_null())
    errors.push_back({at,
                      "names tables, and splash_function.calibration gives one: give one "
                      "of the two"});
  std::vector<solver::SplashCalibration> tables;
  std::vector<std::string> names;
  for (std::size_t k = 0; k < ids->size(); ++k) {
    const std::string path = at + "/" + std::to_string(k);
    const json& item = (*ids)[k];
    if (!item.is_string() || !valid_job_id(item.get<std::string>())) {
      errors.push_back({path, "must be a job id: j_ followed by 16 lowercase hex digits"});
      continue;
    }
    const std::string id = item.get<std::string>();
    if (std::find(names.begin(), names.end(), id) != names.end()) {
      errors.push_back({path, "names " + id + " twice: its beds would count twice"});
      continue;
    }
    names.push_back(id);
    const auto job = ctx.store.get(id);
    if (!job) {
      errors.push_back({path, "no job with id " + id});
      continue;
    }
    if (job->state != JobState::kSucceeded) {
      errors.push_back({path, id + " is " + storage::job_state_name(job->state) +
                                  "; only a succeeded job has a table"});
      continue;
    }
    json summary;
    try {
      std::ifstream in(job_paths(ctx.jobs_dir, id).summary);
      summary = json::parse(in);
    } catch (const std::exception&) {
      errors.push_back({path, id + " has no readable summary"});
      continue;
    }
    const json* table = solver::find_calibration_table(summary);
    if (table == nullptr) {
      errors.push_back({path, id + " is a " + job->scene +
                                  " job without a calibration table (a splash_calibration "
                                  "job, or a saltation job with output.splash_table, has one)"});
      continue;
    }
    try {
      tables.push_back(solver::splash_calibration_from_json(*table, path));
    } catch (const solver::ConfigError& e) {
      for (const auto& fe : e.errors()) errors.push_back(fe);
    }
  }
  if (!errors.empty()) return errors;
  solver::SplashCalibration table;
  if (tables.size() == 1) {
    table = std::move(tables.front());
  } else {
    try {
      table = solver::merge_calibrations(tables, at);
    } catch (const solver::ConfigError& e) {
      return e.errors();
    }
  }
  std::string joined;
  for (const std::string& id : names) joined += (joined.empty() ? "" : ", ") + id;
  table.source = "calibration_jobs " + joined + ": " + table.source;
  (*sf)["calibration"] = solver::splash_calibration_to_json(table);
  sf->erase("calibration_jobs");
  return errors;
}

namespace {

json job_json_without_config(const JobRecord& job);  // the job object less its config

// Validates and queues one job. `replayable` is set for answers worth storing under an
// Idempotency-Key (not the 429, whose retry should be tried afresh).
Answer submit_job(ApiContext& ctx, const std::string& body, const std::string& owner,
                  const std::string& idempotency_scope, bool& replayable) {
  replayable = true;
  json doc;
  if (JsonDocumentError bad; !parse_json_document(body, doc, bad)) {
    const json errors = json::array({{{"path", bad.pointer}, {"message", bad.message}}});
    if (bad.kind == JsonDocumentError::Kind::kOutOfRange)
      return problem_answer(422, "invalid-config", "Invalid job config",
                            "1 field(s) of the config are invalid", {{"errors", errors}});
    return problem_answer(
        400, "invalid-json", "Bad Request",
        "the body is not JSON: " + bad.message + " (byte " + std::to_string(bad.byte) + ")",
        {{"errors", errors}});
  }
  auto errors = resolve_calibration_jobs(ctx, doc);
  solver::JobConfigParse parsed;
  if (errors.empty()) {
    parsed = solver::parse_job_config(doc);
    errors = parsed.problems;
  }
  if (!errors.empty()) {
    return problem_answer(422, "invalid-config", "Invalid job config",
                          std::to_string(errors.size()) + " field(s) of the config are invalid",
                          {{"errors", field_errors_json(errors)}});
  }
  const solver::JobConfig& config = *parsed.config;
  const solver::JobEstimate estimate = solver::estimate_job(config);
  const auto& limits = ctx.options.limits;
  const bool has_bed = solver::scene_row(config.scene).has_bed;
  if (estimate.particles > limits.max_particles) {
    const std::string message =
        "needs about " + std::to_string(estimate.particles) +
        " particles, over the limit max_particles = " + std::to_string(limits.max_particles) +
        " by " + std::to_string(estimate.particles - limits.max_particles);
    return problem_answer(
        422, "limit-exceeded", "Job over a limit", message,
        {{"limit",
          {{"name", "max_particles"},
           {"value", limits.max_particles},
           {"requested", estimate.particles}}},
         {"errors", json::array({{{"path", has_bed ? "/bed" : "/scene"}, {"message", message}}})}});
  }
  if (estimate.particle_steps > limits.max_particle_steps) {
    const std::string message = "needs about " + fmt_number(estimate.particle_steps) +
                                " particle-steps, over the limit max_particle_steps = " +
                                fmt_number(limits.max_particle_steps) + " by " +
                                fmt_number(estimate.particle_steps - limits.max_particle_steps);
    return problem_answer(
        422, "limit-exceeded", "Job over a limit", message,
        {{"limit",
          {{"name", "max_particle_steps"},
           {"value", limits.max_particle_steps},
           {"requested", estimate.particle_steps}}},
         {"errors", json::array({{{"path", "/numerics/duration"}, {"message", message}}})}});
  }
  const auto counts = ctx.store.count_by_state();
  if (counts.at(JobState::kQueued) >= limits.max_queued_jobs) {
    replayable = false;
    Answer a = problem_answer(
        429, "queue-full", "Too Many Requests",
        "the queue holds " + std::to_string(counts.at(JobState::kQueued)) +
            " jobs, the limit max_queued_jobs = " + std::to_string(limits.max_queued_jobs),
        {{"limit", {{"name", "max_queued_jobs"}, {"value", limits.max_queued_jobs}}}});
    return a;
  }

  JobRecord job;
  job.id = new_job_id();
  job.name = config.name;
  job.scene = solver::scene_name(config.scene);
  job.created_at = storage::JobStore::now();
  job.config_json = solver::to_json(config).dump();
  job.particles = estimate.particles;
  job.particle_steps = estimate.particle_steps;
  job.owner = owner;
  // The folder and its config exist before the row that lets a worker take the job.
  const JobPaths paths = job_paths(ctx.jobs_dir, job.id);
  fs::create_directories(paths.dir);
  storage::write_file_atomically(paths.config, solver::to_json(config).dump(2) + "\n");
  const std::string response = job_to_json(job).dump();
  ctx.store.create(job, idempotency_scope, 202, response);
  spdlog::info("job {}: queued ({} scene, ~{} particles)", job.id, job.scene, job.particles);
  ctx.pool.wake();
  ctx.changes.notify();
  return {202, response, "application/json", "/v1/jobs/" + job.id};
}

// 507 Insufficient Storage (RFC 4918 §11.5) while the data folder is short of space: the
// job could not be stored, nor its run write its result.
void send_insufficient_storage(ApiContext& ctx, httplib::Response& res) {
  const auto available = storage::available_bytes(ctx.jobs_dir).value_or(0);
  res.set_header("Retry-After", "60");
  send_problem(res, 507, "insufficient-storage", "Insufficient Storage",
               "the data folder has " + std::to_string(available >> 10) +
                   " KiB free, less than min_free_bytes = " +
                   std::to_string(ctx.options.min_free_bytes >> 10) +
                   " KiB; new jobs are refused until space is freed",
               {{"available_bytes", available}, {"min_free_bytes", ctx.options.min_free_bytes}});
}

// The body arrives through `reader`, decoded (Content-Encoding) and counted as it comes: a
// body over max_body_bytes stops being read at the limit, so neither a chunked body nor a
// small gzip one that inflates can take more memory than the limit (docs/operations.md).
void handle_submit(ApiContext& ctx, const httplib::Request& req, httplib::Response& res,
                   const httplib::ContentReader& reader) {
  if (!storage::has_room(ctx.jobs_dir, ctx.options.min_free_bytes))
    return send_insufficient_storage(ctx, res);
  const std::size_t limit = ctx.options.limits.max_body_bytes;
  std::string body;
  bool too_large = false;
  const bool read = reader([&](const char* data, size_t length) {
    if (body.size() + length > limit) {
      too_large = true;
      return false;
    }
    body.append(data, length);
    return true;
  });
  if (too_large) {
    send_problem(
        res, 413, "body-too-large", "Content Too Large",
        "the body has more than " + std::to_string(limit) + " bytes, the limit max_body_bytes",
        {{"limit", {{"name", "max_body_bytes"}, {"value", limit}}}});
    return;
  }
  if (!read) {
    send_problem(res, 400, "body-unreadable", "Bad Request",
                 "the body could not be read (truncated, timed out or badly encoded)");
    return;
  }
  const std::string owner = req.get_header_value("X-Saltus-Owner");  // set by the auth pre-routing
  const size_t key_count = req.get_header_value_count("Idempotency-Key");
  if (key_count == 0) {
    bool replayable = true;
    send_answer(res, submit_job(ctx, body, owner, {}, replayable));
    return;
  }
  const auto idempotent = begin_idempotent_request(ctx, req, res, owner, "POST /v1/jobs", body);
  if (!idempotent) return;
  const std::string& scope = idempotent->scope;
  const storage::IdempotencyLookup& lookup = idempotent->lookup;
  using Kind = storage::IdempotencyLookup::Kind;
  if (lookup.kind == Kind::kReplay) {
    const bool is_problem = lookup.status >= 400;
    send_answer(res, {lookup.status, lookup.response,
                      is_problem ? "application/problem+json" : "application/json",
                      lookup.job_id.empty() ? "" : "/v1/jobs/" + lookup.job_id});
    res.set_header("Idempotent-Replayed", "true");
    return;
  }
  bool replayable = true;
  Answer answer;
  try {
    answer = submit_job(ctx, body, owner, scope, replayable);
  } catch (...) {
    ctx.store.abandon_idempotent(scope);
    throw;
  }
  if (answer.status != 202) {  // 202 was stored with the job, in its transaction
    if (replayable)
      ctx.store.complete_idempotent(scope, answer.status, answer.body);
    else
      ctx.store.abandon_idempotent(scope);
  }
  send_answer(res, answer);
}

// ---------------------------------------------------------------- job status

void handle_get_job(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  auto job = load_job(ctx, req, res);
  if (!job) return;
  bool bad = false;
  const auto wait = int_param(req, "wait", 0, 30, res, bad);
  if (bad) return;
  // A long poll keeps its connection's thread: past max_long_polls it answers at once.
  const LongPollSlots::Slot slot = wait && *wait > 0 && !storage::is_terminal(job->state)
                                       ? ctx.long_polls.try_take()
                                       : LongPollSlots::Slot();
  if (slot) {
    // Long poll: until the job differs from the version the client has (If-None-Match) or,
    // without one, from the version at the time of the request.
    const std::int64_t known = job->version;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(*wait);
    std::uint64_t generation = ctx.changes.generation();
    while (!ctx.stopping.load() && std::chrono::steady_clock::now() < deadline) {
      const bool client_current =
          !req.has_header("If-None-Match") || etag_matches(req, weak_etag(*job));
      if (!client_current || job->version != known) break;
      generation = ctx.changes.wait(generation, deadline);
      auto again = ctx.store.get(job->id);
      if (!again) return not_found(res, job->id);
      job = std::move(again);
      if (job->version != known) break;
    }
  }
  const std::string etag = weak_etag(*job);
  res.set_header("ETag", etag);
  res.set_header("Cache-Control", "no-cache");
  if (etag_matches(req, etag)) {
    res.status = 304;
    return;
  }
  // A job that ended without finalizing keeps what its run wrote (contract: partial
  // results are kept); GET .../result.h5 serves it marked partial.
  if (storage::is_terminal(job->state)) {
    json body = json::parse(job_json_text(*job));
    body["result_partial"] = has_partial_result(job_paths(ctx.jobs_dir, job->id));
    return send_json(res, 200, body);
  }
  res.status = 200;
  res.set_content(job_json_text(*job), "application/json");
}

// Sends a cached body as it is: the provider writes from the shared buffer, which the
// response keeps alive until it is sent.
void send_shared_json(httplib::Response& res, ListCache::Body body) {
  res.status = 200;
  const std::size_t size = body->size();
  res.set_content_provider(
      size, "application/json",
      [body = std::move(body)](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
        return sink.write(body->data() + offset, length);
      });
}

void handle_list(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  storage::JobFilter filter;
  if (req.has_param("state")) {
    filter.state = storage::parse_job_state(req.get_param_value("state"));
    if (!filter.state) {
      send_problem(
          res, 400, "invalid-parameter", "Bad Request",
          "state must be one of queued, running, cancelling, succeeded, failed, cancelled");
      return;
    }
  }
  // view=basic leaves out each job's config (which may embed a calibration table of
  // megabytes); GET /v1/jobs/{id} has it. The default, full, is the contract's job object.
  bool basic = false;
  if (req.has_param("view")) {
    const std::string view = req.get_param_value("view");
    if (view != "basic" && view != "full") {
      send_problem(res, 400, "invalid-parameter", "Bad Request",
                   "view must be basic or full, not '" + view + "'");
      return;
    }
    basic = view == "basic";
  }
  if (req.has_param("scene")) filter.scene = req.get_param_value("scene");
  bool bad = false;
  const auto limit = int_param(req, "limit", 1, 500, res, bad);
  if (bad) return;
  filter.limit = static_cast<int>(limit.value_or(50)) + 1;  // one more tells if a next page exists
  if (req.has_param("cursor")) {
    const auto cursor = int_param(req, "cursor", 1, 999999999999L / 10, res, bad);
    if (bad) return;
    filter.before_seq = *cursor;
  }
  std::string query;  // the parameters in order: the cache key
  for (const auto& [name, value] : req.params) {
    query += name;
    query += '=';
    query += value;
    query += '&';
  }
  const std::uint64_t generation = ctx.changes.generation();  // before reading the store
  if (auto cached = ctx.list_cache.find(query, generation)) {
    return send_shared_json(res, std::move(cached));
  }
  auto jobs = ctx.store.list(filter);
  const size_t page = static_cast<size_t>(filter.limit - 1);
  json next_cursor = nullptr;
  if (jobs.size() > page) {
    jobs.resize(page);
    next_cursor = std::to_string(jobs.back().seq);
  }
  auto body = std::make_shared<std::string>("{\"jobs\":[");
  for (size_t i = 0; i < jobs.size(); ++i) {
    if (i > 0) *body += ',';
    *body += basic ? job_json_without_config(jobs[i]).dump() : job_json_text(jobs[i]);
  }
  *body += "],\"next_cursor\":" + next_cursor.dump() + "}";
  ListCache::Body shared = std::move(body);
  ctx.list_cache.store(query, generation, shared);
  send_shared_json(res, std::move(shared));
}

bool may_change(ApiContext& ctx, const httplib::Request& req, httplib::Response& res,
                const JobRecord& job) {
  return may_change_owned(ctx, req, res, "job " + job.id, job.owner, "not-job-owner");
}

void handle_cancel(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  auto job = load_job(ctx, req, res);
  if (!job) return;
  if (!may_change(ctx, req, res, *job)) return;
  const JobState before = job->state;
  auto after = ctx.store.request_cancel(job->id);
  if (!after) return not_found(res, job->id);
  if (after->state == JobState::kCancelling) ctx.pool.cancel(job->id);
  if (!storage::is_terminal(before) && storage::is_terminal(after->state))
    ctx.job_metrics.job_finished(*after);  // a queued job, cancelled at once
  if (after->version != job->version) {
    spdlog::info("job {}: cancel requested ({} -> {})", job->id, storage::job_state_name(before),
                 storage::job_state_name(after->state));
    ctx.changes.notify();
  }
  // 202 while the cancel is in effect or done by this request; 200 for a job that had
  // already ended (the call is idempotent).
  send_json(res, storage::is_terminal(before) ? 200 : 202, job_to_json(*after));
}

void handle_delete(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  auto job = load_job(ctx, req, res);
  if (!job) return;
  if (!may_change(ctx, req, res, *job)) return;
  switch (ctx.store.remove(job->id)) {
    case storage::RemoveResult::kNotFound:
      return not_found(res, job->id);
    case storage::RemoveResult::kNotTerminal:
      send_problem(res, 409, "job-not-finished", "Conflict",
                   "a " + std::string(storage::job_state_name(job->state)) +
                       " job cannot be deleted; cancel it first",
                   {{"state", storage::job_state_name(job->state)}});
      return;
    case storage::RemoveResult::kRemoved:
      break;
  }
  std::error_code ec;
  fs::remove_all(job_paths(ctx.jobs_dir, job->id).dir, ec);
  if (ec) spdlog::warn("job {}: deleted, but its folder stays: {}", job->id, ec.message());
  ctx.changes.notify();
  res.status = 204;
}

void handle_summary(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  auto job = load_job(ctx, req, res);
  if (!job) return;
  const JobPaths paths = job_paths(ctx.jobs_dir, job->id);
  if (job->state != JobState::kSucceeded || !fs::exists(paths.summary)) {
    send_problem(res, 409, "summary-not-available", "Conflict",
                 storage::is_terminal(job->state) ? "the job ended without a summary"
                                                  : "the job has not finished",
                 {{"state", storage::job_state_name(job->state)}});
    return;
  }
  std::ifstream in(paths.summary);
  json summary;
  try {
    summary = json::parse(in);
  } catch (const json::parse_error&) {
    send_problem(res, 500, "summary-unreadable", "Internal Server Error",
                 "the summary file is not JSON");
    return;
  }
  if (!summary.is_object()) summary = {{"value", summary}};
  summary["job_id"] = job->id;
  send_json(res, 200, summary);
}

void handle_artifact(ApiContext& ctx, const httplib::Request& req, httplib::Response& res,
                     bool hdf5) {
  auto job = load_job(ctx, req, res);
  if (!job) return;
  const JobPaths paths = job_paths(ctx.jobs_dir, job->id);
  const fs::path& file = hdf5 ? paths.result : paths.xmf;
  if (!storage::is_terminal(job->state)) {
    send_problem(res, 409, "artifact-not-final", "Conflict",
                 "the job has not finished; its result is still being written",
                 {{"state", storage::job_state_name(job->state)}});
    return;
  }
  if (!fs::exists(file)) {
    if (hdf5 && has_partial_result(paths)) {
      // The partial result of a cancelled or failed job, marked as such (header and the
      // job's result_partial field); its frames and rows reach the run's last flush.
      res.set_header("Saltus-Result-Partial", "true");
      send_file(req, res, paths.result_partial, "application/x-hdf5", job->id + ".partial.h5");
    } else {
      send_problem(res, 404, "artifact-not-found", "Not Found",
                   "the job has no " + file.filename().string());
    }
    return;
  }
  send_file(req, res, file, hdf5 ? "application/x-hdf5" : "application/xml",
            job->id + (hdf5 ? ".h5" : ".xmf"));
}

void handle_log(ApiContext& ctx, const httplib::Request& req, httplib::Response& res) {
  auto job = load_job(ctx, req, res);
  if (!job) return;
  const JobPaths paths = job_paths(ctx.jobs_dir, job->id);
  if (!fs::exists(paths.log)) {
    res.status = 200;
    res.set_content("", "text/plain; charset=utf-8");
    return;
  }
  send_file(req, res, paths.log, "text/plain; charset=utf-8", "");
}

// ---------------------------------------------------------------- service routes

std::string metrics_text(ApiContext& ctx) {
  const auto counts = ctx.store.count_by_state();
  std::string out = "# HELP saltus_jobs Jobs in the store, by state.\n# TYPE saltus_jobs gauge\n";
  for (const auto& [state, n] : counts)
    out += "saltus_jobs{state=\"" + std::string(storage::job_state_name(state)) + "\"} " +
           std::to_string(n) + "\n";
  out += "# HELP saltus_queue_depth Jobs waiting for a worker.\n# TYPE saltus_queue_depth gauge\n";
  out += "saltus_queue_depth " + std::to_string(counts.at(JobState::kQueued)) + "\n";
  out += "# HELP saltus_workers Worker slots.\n# TYPE saltus_workers gauge\n";
  out += "saltus_workers " + std::to_string(ctx.options.workers) + "\n";
  out += "# HELP saltus_workers_busy Workers running a job.\n# TYPE saltus_workers_busy gauge\n";
  out += "saltus_workers_busy " + std::to_string(ctx.pool.busy()) + "\n";
  out +=
      "# HELP saltus_particle_steps_per_second Estimated particle-steps per wall second of the "
      "running jobs.\n"
      "# TYPE saltus_particle_steps_per_second gauge\n";
  out += "saltus_particle_steps_per_second " +
         fmt_number(ctx.store.running_particle_steps_per_second()) + "\n";
  out += "# HELP saltus_build_info The daemon's version.\n# TYPE saltus_build_info gauge\n";
  out += "saltus_build_info{version=\"" + std::string(solver::saltus_version()) + "\"} 1\n";
  out += ctx.requests.prometheus_text();
  out += ctx.job_metrics.prometheus_text();
  const ConnectionStats& c = ctx.http.stats();
  out +=
      "# HELP saltus_http_connections Open HTTP connections.\n"
      "# TYPE saltus_http_connections gauge\n"
      "saltus_http_connections " +
      std::to_string(c.active.load()) + "\n";
  out +=
      "# HELP saltus_http_connections_total HTTP connections served.\n"
      "# TYPE saltus_http_connections_total counter\n"
      "saltus_http_connections_total " +
      std::to_string(c.accepted.load()) + "\n";
  out +=
      "# HELP saltus_http_connections_refused_total Connections answered 503 over "
      "max_connections.\n# TYPE saltus_http_connections_refused_total counter\n"
      "saltus_http_connections_refused_total " +
      std::to_string(c.refused.load()) + "\n";
  out +=
      "# HELP saltus_http_request_head_timeouts_total Request heads not complete within "
      "header_timeout (408).\n# TYPE saltus_http_request_head_timeouts_total counter\n"
      "saltus_http_request_head_timeouts_total " +
      std::to_string(c.head_timeouts.load()) + "\n";
  out +=
      "# HELP saltus_http_request_heads_too_large_total Request heads over the header "
      "limits (431).\n# TYPE saltus_http_request_heads_too_large_total counter\n"
      "saltus_http_request_heads_too_large_total " +
      std::to_string(c.head_too_large.load()) + "\n";
  out +=
      "# HELP saltus_http_long_polls Long polls waiting now.\n"
      "# TYPE saltus_http_long_polls gauge\n"
      "saltus_http_long_polls " +
      std::to_string(ctx.long_polls.in_use()) + "\n";
  out += process_metrics_text();
  return out;
}

json scenes_json() {
  json scenes = json::array();
  for (const solver::SceneRow& row : solver::scene_registry()) {
    scenes.push_back({{"name", row.name},
                      {"summary", row.summary},
                      {"has_bed", row.has_bed},
                      {"defaults", solver::to_json(solver::default_job_config(row.scene))}});
  }
  return {{"scenes", scenes}};
}

json limits_json(const Limits& l) {
  return {{"max_particles", l.max_particles},
          {"max_particle_steps", l.max_particle_steps},
          {"max_body_bytes", l.max_body_bytes},
          {"max_queued_jobs", l.max_queued_jobs},
          {"max_sweep_points", l.max_sweep_points},
          {"max_sweep_particle_steps", l.max_sweep_particle_steps},
          {"max_wait_seconds", 30}};
}

}  // namespace

namespace {

json job_json_without_config(const JobRecord& job) {
  const std::string self = "/v1/jobs/" + job.id;
  return {{"id", job.id},
          {"name", job.name},
          {"scene", job.scene},
          {"state", storage::job_state_name(job.state)},
          {"progress", job.progress},
          {"simulated_time", job.simulated_time},
          {"step", job.step},
          {"created_at", job.created_at},
          {"started_at", nullable_time(job.started_at)},
          {"finished_at", nullable_time(job.finished_at)},
          {"eta_seconds", job.eta_seconds ? json(*job.eta_seconds) : json(nullptr)},
          {"attempt", job.attempt},
          {"error", job.error_code.empty()
                        ? json(nullptr)
                        : json{{"code", job.error_code}, {"message", job.error_message}}},
          {"links",
           {{"self", self},
            {"summary", self + "/summary"},
            {"result", self + "/result.h5"},
            {"log", self + "/log"}}}};
}

}  // namespace

json job_to_json(const JobRecord& job) {
  json j = job_json_without_config(job);
  j["config"] = json::object();
  try {
    j["config"] = json::parse(job.config_json);
  } catch (const json::parse_error&) {
  }
  return j;
}

std::string job_json_text(const JobRecord& job) {
  // The stored config is the daemon's own compact dump (submit_job): it is spliced in as it
  // is, where parsing it back would cost most of a status or list answer.
  std::string text = job_json_without_config(job).dump();
  text.pop_back();  // the closing brace
  text += ",\"config\":";
  text += job.config_json.empty() ? "{}" : job.config_json;
  text += "}";
  return text;
}

void install_routes(httplib::Server& http, ApiContext& ctx) {
  using Req = const httplib::Request&;
  using Res = httplib::Response&;
  http.set_payload_max_length(ctx.options.limits.max_body_bytes);

  // Before routing: cpp-httplib 0.11.4 would apply Range to every body (slicing JSON);
  // downloads do their own Range handling (file_download.hpp). Then authentication.
  http.set_pre_routing_handler([&ctx](Req req, Res res) {
    const_cast<httplib::Request&>(req).ranges.clear();
    const_cast<httplib::Request&>(req).headers.erase("X-Saltus-Owner");  // only we set them
    const_cast<httplib::Request&>(req).headers.erase("X-Saltus-Role");
    if (!ctx.tokens.enabled() || req.path == "/healthz" || req.path == "/readyz")
      return httplib::Server::HandlerResponse::Unhandled;
    const auto who = ctx.tokens.authenticate(req.get_header_value("Authorization"));
    if (!who) {
      res.set_header("WWW-Authenticate", "Bearer realm=\"saltus\"");
      send_problem(res, 401, "unauthorized", "Unauthorized",
                   "this path needs Authorization: Bearer <token>");
      return httplib::Server::HandlerResponse::Handled;
    }
    const_cast<httplib::Request&>(req).headers.emplace("X-Saltus-Owner", who->name);
    if (who->admin) const_cast<httplib::Request&>(req).headers.emplace("X-Saltus-Role", "admin");
    return httplib::Server::HandlerResponse::Unhandled;
  });
  // Never let e.what() reach a header (0.11.4 puts it in EXCEPTION_WHAT).
  http.set_exception_handler([](Req req, Res res, std::exception_ptr ep) {
    std::string what = "unknown";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const storage::StoreError& e) {
      spdlog::error("{} {}: job store: {}", req.method, req.path, e.what());
      res.headers.clear();
      res.set_header("Retry-After", "5");
      send_problem(res, 503, "store-unavailable", "Service Unavailable",
                   "the job store is not available");
      return;
    } catch (const std::exception& e) {
      what = e.what();
      if (storage::is_no_space_error(e)) {  // the disk filled between the check and the write
        spdlog::error("{} {}: {}", req.method, req.path, what);
        res.headers.clear();
        res.set_header("Retry-After", "60");
        send_problem(res, 507, "insufficient-storage", "Insufficient Storage",
                     "the data folder is full; new jobs are refused until space is freed");
        return;
      }
    } catch (...) {
    }
    spdlog::error("{} {}: {}", req.method, req.path, what);
    res.headers.clear();
    send_problem(res, 500, "internal-error", "Internal Server Error",
                 "the daemon failed to answer; see its log");
  });
  // Bodies of errors that cpp-httplib makes itself (404 of no route, 413, 400 of a bad request).
  http.set_error_handler(httplib::Server::HandlerWithResponse([](Req, Res res) {
    if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
    const std::string detail = res.status == 404 ? "no such resource" : status_title(res.status);
    send_problem(res, res.status,
                 res.status == 404 ? "not-found" : "http-" + std::to_string(res.status),
                 status_title(res.status), detail);
    return httplib::Server::HandlerResponse::Handled;
  }));
  http.set_logger([&ctx](Req req, const httplib::Response& res) {
    const std::string route = route_template(req.path);
    ctx.requests.count(req.method, route, res.status);
    spdlog::debug("{} {} -> {}", req.method, req.path, res.status);
  });

  http.Get("/healthz", [](Req, Res res) { send_json(res, 200, {{"status", "ok"}}); });
  http.Get("/readyz", [&ctx](Req, Res res) {
    const bool store_ok = ctx.store.writable();
    const bool disk_ok = storage::has_room(ctx.jobs_dir, ctx.options.min_free_bytes);
    const bool ready = store_ok && disk_ok && !ctx.stopping.load();
    send_json(res, ready ? 200 : 503,
              {{"status", ready ? "ready" : "not_ready"},
               {"checks",
                {{"store", store_ok}, {"disk", disk_ok}, {"accepting", !ctx.stopping.load()}}}});
  });
  http.Get("/metrics", [&ctx](Req, Res res) {
    res.set_content(metrics_text(ctx), "text/plain; version=0.0.4");
  });
  http.Get("/v1/openapi.json",
           [](Req, Res res) { res.set_content(std::string(openapi_text()), "application/json"); });
  http.Get("/v1/job_config.schema.json", [](Req, Res res) {
    res.set_content(std::string(solver::job_config_schema_text()), "application/schema+json");
  });
  http.Get("/v1/scenes", [](Req, Res res) { send_json(res, 200, scenes_json()); });
  http.Get("/v1/limits",
           [&ctx](Req, Res res) { send_json(res, 200, limits_json(ctx.options.limits)); });

  http.Post("/v1/jobs", [&ctx](Req req, Res res, const httplib::ContentReader& reader) {
    handle_submit(ctx, req, res, reader);
  });
  http.Get("/v1/jobs", [&ctx](Req req, Res res) { handle_list(ctx, req, res); });
  http.Get(R"(/v1/jobs/([^/]+))", [&ctx](Req req, Res res) { handle_get_job(ctx, req, res); });
  http.Delete(R"(/v1/jobs/([^/]+))", [&ctx](Req req, Res res) { handle_delete(ctx, req, res); });
  http.Post(R"(/v1/jobs/([^/]+)/cancel)",
            [&ctx](Req req, Res res) { handle_cancel(ctx, req, res); });
  http.Get(R"(/v1/jobs/([^/]+)/summary)",
           [&ctx](Req req, Res res) { handle_summary(ctx, req, res); });
  http.Get(R"(/v1/jobs/([^/]+)/result\.h5)",
           [&ctx](Req req, Res res) { handle_artifact(ctx, req, res, true); });
  http.Get(R"(/v1/jobs/([^/]+)/result\.xmf)",
           [&ctx](Req req, Res res) { handle_artifact(ctx, req, res, false); });
  http.Get(R"(/v1/jobs/([^/]+)/log)", [&ctx](Req req, Res res) { handle_log(ctx, req, res); });
}

}  // namespace saltus::server
