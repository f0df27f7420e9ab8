#include "storage/job_store.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>

namespace saltus::storage {

const char* job_state_name(JobState state) {
  switch (state) {
    case JobState::kQueued:
      return "queued";
    case JobState::kRunning:
      return "running";
    case JobState::kCancelling:
      return "cancelling";
    case JobState::kSucceeded:
      return "succeeded";
    case JobState::kFailed:
      return "failed";
    case JobState::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

std::optional<JobState> parse_job_state(std::string_view name) {
  for (JobState s : kAllJobStates)
    if (name == job_state_name(s)) return s;
  return std::nullopt;
}

bool is_terminal(JobState state) {
  return state == JobState::kSucceeded || state == JobState::kFailed ||
         state == JobState::kCancelled;
}

namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS jobs (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  id TEXT NOT NULL UNIQUE,
  name TEXT NOT NULL,
  scene TEXT NOT NULL,
  state TEXT NOT NULL,
  progress REAL NOT NULL DEFAULT 0,
  simulated_time REAL NOT NULL DEFAULT 0,
  step INTEGER NOT NULL DEFAULT 0,
  eta_seconds REAL,
  wall_seconds REAL NOT NULL DEFAULT 0,
  created_at TEXT NOT NULL,
  started_at TEXT NOT NULL DEFAULT '',
  finished_at TEXT NOT NULL DEFAULT '',
  error_code TEXT NOT NULL DEFAULT '',
  error_message TEXT NOT NULL DEFAULT '',
  config_json TEXT NOT NULL,
  particles INTEGER NOT NULL DEFAULT 0,
  particle_steps REAL NOT NULL DEFAULT 0,
  version INTEGER NOT NULL DEFAULT 1,
  attempt INTEGER NOT NULL DEFAULT 0,
  resume INTEGER NOT NULL DEFAULT 0,
  pid INTEGER NOT NULL DEFAULT 0,
  owner TEXT NOT NULL DEFAULT ''
);
CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs(state, seq);
CREATE TABLE IF NOT EXISTS job_events (
  event INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id TEXT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  at TEXT NOT NULL,
  state TEXT NOT NULL,
  detail TEXT NOT NULL DEFAULT ''
);
CREATE INDEX IF NOT EXISTS job_events_by_job ON job_events(job_id, event);
CREATE TABLE IF NOT EXISTS idempotency (
  scope_key TEXT PRIMARY KEY,
  body_sha256 TEXT NOT NULL,
  job_id TEXT NOT NULL DEFAULT '',
  status INTEGER NOT NULL DEFAULT 0,
  response TEXT NOT NULL DEFAULT '',
  created_ms INTEGER NOT NULL
);
PRAGMA user_version = 1;
)sql";

constexpr std::int64_t kIdempotencyRetentionMs = 24LL * 3600 * 1000;  // keys kept 24 h

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

using sqlite::Statement;
using sqlite::Transaction;

constexpr const char* kJobColumns =
    "id, seq, name, scene, state, progress, simulated_time, step, eta_seconds, created_at, "
    "started_at, finished_at, error_code, error_message, config_json, particles, particle_steps, "
    "wall_seconds, version, attempt, resume, pid, owner, slurm_submitted";

JobRecord read_job(const Statement& s) {
  JobRecord j;
  j.id = s.text(0);
  j.seq = s.integer(1);
  j.name = s.text(2);
  j.scene = s.text(3);
  j.state = parse_job_state(s.text(4)).value_or(JobState::kFailed);
  j.progress = s.real(5);
  j.simulated_time = s.real(6);
  j.step = s.integer(7);
  if (!s.is_null(8)) j.eta_seconds = s.real(8);
  j.created_at = s.text(9);
  j.started_at = s.text(10);
  j.finished_at = s.text(11);
  j.error_code = s.text(12);
  j.error_message = s.text(13);
  j.config_json = s.text(14);
  j.particles = s.integer(15);
  j.particle_steps = s.real(16);
  j.wall_seconds = s.real(17);
  j.version = s.integer(18);
  j.attempt = static_cast<int>(s.integer(19));
  j.resume = s.integer(20) != 0;
  j.pid = s.integer(21);
  j.owner = s.text(22);
  j.submitted = s.integer(23) != 0;
  return j;
}

}  // namespace

std::string JobStore::now() {
  const auto t = std::chrono::system_clock::now();
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count();
  const std::time_t seconds = static_cast<std::time_t>(ms / 1000);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", utc.tm_year + 1900,
                utc.tm_mon + 1, utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec,
                static_cast<int>(ms % 1000));
  return buf;
}

JobStore::JobStore(const std::filesystem::path& database) : db_(database, "job store") {
  db_.exec(kSchema);
  migrate_slurm_columns();
}

JobStore::~JobStore() = default;

void JobStore::add_event(const std::string& id, JobState state, const std::string& detail) const {
  Statement s(db_, "INSERT INTO job_events(job_id, at, state, detail) VALUES (?, ?, ?, ?)");
  s.bind(1, id).bind(2, now()).bind(3, job_state_name(state)).bind(4, detail);
  s.step();
}

void JobStore::create(const JobRecord& job, const std::string& idempotency_scope,
                      int response_status, const std::string& response_body) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  Statement s(db_,
              "INSERT INTO jobs(id, name, scene, state, created_at, config_json, particles, "
              "particle_steps, owner) "
              "VALUES (?, ?, ?, 'queued', ?, ?, ?, ?, ?)");
  s.bind(1, job.id)
      .bind(2, job.name)
      .bind(3, job.scene)
      .bind(4, job.created_at)
      .bind(5, job.config_json);
  s.bind(6, job.particles).bind(7, job.particle_steps).bind(8, job.owner);
  s.step();
  add_event(job.id, JobState::kQueued, "submitted");
  if (!idempotency_scope.empty()) {
    Statement k(db_,
                "UPDATE idempotency SET job_id = ?, status = ?, response = ? WHERE scope_key = ?");
    k.bind(1, job.id).bind(2, response_status).bind(3, response_body).bind(4, idempotency_scope);
    k.step();
  }
  tx.commit();
}

std::optional<JobRecord> JobStore::get_locked(const std::string& id) const {
  Statement s(db_, (std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?").c_str());
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_job(s);
}

std::optional<JobRecord> JobStore::get(const std::string& id) const {
  std::lock_guard lock(mutex_);
  return get_locked(id);
}

std::vector<JobRecord> JobStore::list(const JobFilter& filter) const {
  std::lock_guard lock(mutex_);
  std::string sql =
      std::string("SELECT ") + kJobColumns +
      " FROM jobs WHERE (?1 = '' OR state = ?1) AND (?2 = '' OR scene = ?2) AND seq < ?3 "
      "ORDER BY seq DESC LIMIT ?4";
  Statement s(db_, sql.c_str());
  s.bind(1, filter.state ? job_state_name(*filter.state) : "");
  s.bind(2, filter.scene.value_or(""));
  s.bind(3, filter.before_seq.value_or(INT64_MAX));
  s.bind(4, filter.limit);
  std::vector<JobRecord> jobs;
  while (s.step()) jobs.push_back(read_job(s));
  return jobs;
}

std::vector<JobEvent> JobStore::events(const std::string& id) const {
  std::lock_guard lock(mutex_);
  Statement s(db_, "SELECT at, state, detail FROM job_events WHERE job_id = ? ORDER BY event");
  s.bind(1, id);
  std::vector<JobEvent> out;
  while (s.step())
    out.push_back({s.text(0), parse_job_state(s.text(1)).value_or(JobState::kFailed), s.text(2)});
  return out;
}

std::map<JobState, std::int64_t> JobStore::count_by_state() const {
  std::lock_guard lock(mutex_);
  std::map<JobState, std::int64_t> counts;
  for (JobState st : kAllJobStates) counts[st] = 0;
  Statement s(db_, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
  while (s.step()) {
    if (auto st = parse_job_state(s.text(0))) counts[*st] = s.integer(1);
  }
  return counts;
}

double JobStore::running_particle_steps_per_second() const {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "SELECT COALESCE(SUM(particle_steps * progress / wall_seconds), 0) FROM jobs "
              "WHERE state IN ('running', 'cancelling') AND wall_seconds > 0");
  s.step();
  return s.real(0);
}

std::optional<JobRecord> JobStore::claim_next() {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  std::string id;
  {
    Statement s(db_,
                "SELECT id FROM jobs WHERE state = 'queued' AND slurm_submitted = 0 ORDER BY seq "
                "LIMIT 1");
    if (!s.step()) return std::nullopt;
    id = s.text(0);
  }
  {
    Statement s(db_,
                "UPDATE jobs SET state = 'running', attempt = attempt + 1, version = version + 1, "
                "started_at = CASE WHEN started_at = '' THEN ? ELSE started_at END, pid = 0, "
                "slurm_job_id = '', slurm_submitted = 0 WHERE id = ?");
    s.bind(1, now()).bind(2, id);
    s.step();
  }
  add_event(id, JobState::kRunning, "worker started");
  auto job = get_locked(id);
  tx.commit();
  return job;
}

std::optional<JobRecord> JobStore::claim_for_submission() {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  std::string id;
  {
    Statement s(db_,
                "SELECT id FROM jobs WHERE state = 'queued' AND slurm_submitted = 0 ORDER BY seq "
                "LIMIT 1");
    if (!s.step()) return std::nullopt;
    id = s.text(0);
  }
  {
    Statement s(
        db_,
        "UPDATE jobs SET slurm_submitted = 1, attempt = attempt + 1, version = version + 1, "
        "pid = 0, slurm_job_id = '' WHERE id = ?");
    s.bind(1, id);
    s.step();
  }
  auto job = get_locked(id);
  add_event(id, JobState::kQueued, "attempt " + std::to_string(job->attempt) + ": to Slurm");
  tx.commit();
  return job;
}

bool JobStore::mark_started(const std::string& id, const std::string& detail) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  // A job cancelled while Slurm held it and started before scancel took effect gets its
  // started_at too, and stays cancelling.
  Statement s(db_,
              "UPDATE jobs SET state = CASE WHEN state = 'queued' THEN 'running' ELSE state END, "
              "version = version + 1, "
              "started_at = CASE WHEN started_at = '' THEN ? ELSE started_at END "
              "WHERE id = ? AND slurm_submitted = 1 AND (state = 'queued' OR "
              "(state = 'cancelling' AND started_at = ''))");
  s.bind(1, now()).bind(2, id);
  s.step();
  const bool moved = db_.changes() > 0;
  if (moved) {
    const auto job = get_locked(id);
    add_event(id, job ? job->state : JobState::kRunning, detail);
  }
  tx.commit();
  return moved;
}

void JobStore::set_pid(const std::string& id, std::int64_t pid) {
  std::lock_guard lock(mutex_);
  Statement s(db_, "UPDATE jobs SET pid = ? WHERE id = ?");
  s.bind(1, pid).bind(2, id);
  s.step();
}

bool JobStore::update_progress(const std::string& id, const JobProgress& p) {
  std::lock_guard lock(mutex_);
  // The fraction never goes backwards within an attempt (a resumed run reports its own).
  Statement s(db_,
              "UPDATE jobs SET progress = MAX(progress, ?1), simulated_time = ?2, step = ?3, "
              "eta_seconds = ?4, "
              "wall_seconds = ?5, version = version + 1 "
              "WHERE id = ?6 AND state IN ('running', 'cancelling') AND "
              "(progress < ?1 OR simulated_time <> ?2 OR step <> ?3 OR eta_seconds IS NOT ?4)");
  s.bind(1, p.fraction).bind(2, p.simulated_time).bind(3, p.step).bind(4, p.eta_seconds);
  s.bind(5, p.wall_seconds).bind(6, id);
  s.step();
  return db_.changes() > 0;
}

JobRecord JobStore::finish(const std::string& id, JobState state, const std::string& code,
                           const std::string& message) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  {
    Statement s(
        db_,
        "UPDATE jobs SET state = ?, error_code = ?, error_message = ?, finished_at = ?, pid = 0, "
        "eta_seconds = NULL, resume = 0, version = version + 1, "
        "progress = CASE WHEN ? = 'succeeded' THEN 1.0 ELSE progress END WHERE id = ?");
    s.bind(1, job_state_name(state)).bind(2, code).bind(3, message).bind(4, now());
    s.bind(5, job_state_name(state)).bind(6, id);
    s.step();
  }
  add_event(id, state, code.empty() ? message : code + ": " + message);
  auto job = get_locked(id);
  tx.commit();
  if (!job) throw StoreError("job store: finish of unknown job " + id);
  return *job;
}

std::optional<JobRecord> JobStore::request_cancel(const std::string& id) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  auto job = get_locked(id);
  if (!job) return std::nullopt;
  if (job->state == JobState::kQueued && job->submitted) {
    // Waiting in Slurm's queue: the runner takes it out of Slurm (scancel), then ends it.
    Statement s(db_, "UPDATE jobs SET state = 'cancelling', version = version + 1 WHERE id = ?");
    s.bind(1, id);
    s.step();
    add_event(id, JobState::kCancelling, "cancel requested while queued in Slurm");
  } else if (job->state == JobState::kQueued) {
    Statement s(
        db_,
        "UPDATE jobs SET state = 'cancelled', finished_at = ?, error_code = 'cancelled', "
        "error_message = 'cancelled before it started', eta_seconds = NULL, version = version + 1 "
        "WHERE id = ?");
    s.bind(1, now()).bind(2, id);
    s.step();
    add_event(id, JobState::kCancelled, "cancelled while queued");
  } else if (job->state == JobState::kRunning) {
    Statement s(db_, "UPDATE jobs SET state = 'cancelling', version = version + 1 WHERE id = ?");
    s.bind(1, id);
    s.step();
    add_event(id, JobState::kCancelling, "cancel requested");
  } else {
    return job;
  }
  job = get_locked(id);
  tx.commit();
  return job;
}

void JobStore::requeue(const std::string& id, bool resume, const std::string& reason) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  Statement s(db_,
              "UPDATE jobs SET state = 'queued', resume = ?, pid = 0, eta_seconds = NULL, version "
              "= version + 1, slurm_submitted = 0 "
              "WHERE id = ?");
  s.bind(1, resume ? 1 : 0).bind(2, id);
  s.step();
  add_event(id, JobState::kQueued, reason);
  tx.commit();
}

RemoveResult JobStore::remove(const std::string& id) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  auto job = get_locked(id);
  if (!job) return RemoveResult::kNotFound;
  if (!is_terminal(job->state)) return RemoveResult::kNotTerminal;
  Statement s(db_, "DELETE FROM jobs WHERE id = ?");
  s.bind(1, id);
  s.step();
  tx.commit();
  return RemoveResult::kRemoved;
}

void JobStore::migrate_slurm_columns() {
  // Additive columns: stores written before them get them empty (no Slurm job; no queued
  // job handed to Slurm, since the daemons that wrote them moved a job to running first).
  const auto add_column = [this](const char* name, const char* definition) {
    Statement s(db_, "SELECT COUNT(*) FROM pragma_table_info('jobs') WHERE name = ?");
    s.bind(1, name);
    if (s.step() && s.integer(0) == 0)
      db_.exec(("ALTER TABLE jobs ADD COLUMN " + std::string(name) + " " + definition).c_str());
  };
  add_column("slurm_job_id", "TEXT NOT NULL DEFAULT ''");
  add_column("slurm_submitted", "INTEGER NOT NULL DEFAULT 0");
}

void JobStore::set_slurm_job_id(const std::string& id, const std::string& slurm_job_id,
                                const std::string& detail) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  Statement s(db_,
              "UPDATE jobs SET slurm_job_id = ?, version = version + 1 WHERE id = ? AND (state IN "
              "('running', 'cancelling') OR (state = 'queued' AND slurm_submitted = 1))");
  s.bind(1, slurm_job_id).bind(2, id);
  s.step();
  if (db_.changes() > 0) {
    auto job = get_locked(id);
    if (job) add_event(id, job->state, detail);
  }
  tx.commit();
}

std::string JobStore::slurm_job_id(const std::string& id) const {
  std::lock_guard lock(mutex_);
  Statement s(db_, "SELECT slurm_job_id FROM jobs WHERE id = ?");
  s.bind(1, id);
  return s.step() ? s.text(0) : std::string();
}

void JobStore::note(const std::string& id, const std::string& detail) {
  std::lock_guard lock(mutex_);
  auto job = get_locked(id);
  if (job) add_event(id, job->state, detail);
}

std::vector<JobRecord> JobStore::interrupted() const {
  std::lock_guard lock(mutex_);
  Statement s(db_, (std::string("SELECT ") + kJobColumns +
                    " FROM jobs WHERE state IN ('running', 'cancelling') ORDER BY seq")
                       .c_str());
  std::vector<JobRecord> jobs;
  while (s.step()) jobs.push_back(read_job(s));
  return jobs;
}

std::vector<JobRecord> JobStore::supervised() const {
  std::lock_guard lock(mutex_);
  Statement s(db_, (std::string("SELECT ") + kJobColumns +
                    " FROM jobs WHERE state IN ('running', 'cancelling') OR (state = 'queued' "
                    "AND slurm_submitted = 1) ORDER BY seq")
                       .c_str());
  std::vector<JobRecord> jobs;
  while (s.step()) jobs.push_back(read_job(s));
  return jobs;
}

bool JobStore::writable() {
  std::lock_guard lock(mutex_);
  try {
    Transaction tx(db_);
    Statement s(db_, "SELECT COUNT(*) FROM jobs");
    s.step();
    tx.commit();
    return true;
  } catch (const StoreError&) {
    return false;
  }
}

IdempotencyLookup JobStore::begin_idempotent(const std::string& scope_key,
                                             const std::string& body_sha256, int stale_seconds) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  const std::int64_t t = now_ms();
  {
    Statement purge(db_, "DELETE FROM idempotency WHERE created_ms < ?");
    purge.bind(1, t - kIdempotencyRetentionMs);
    purge.step();
  }
  IdempotencyLookup out;
  bool known = false;
  {
    Statement s(db_,
                "SELECT body_sha256, job_id, status, response, created_ms FROM idempotency WHERE "
                "scope_key = ?");
    s.bind(1, scope_key);
    if (s.step()) {
      const bool pending = s.integer(2) == 0;
      const bool stale = pending && s.integer(4) < t - 1000LL * stale_seconds;
      if (!stale) {
        known = true;
        if (s.text(0) != body_sha256)
          out.kind = IdempotencyLookup::Kind::kMismatch;
        else if (pending)
          out.kind = IdempotencyLookup::Kind::kInFlight;
        else {
          out.kind = IdempotencyLookup::Kind::kReplay;
          out.job_id = s.text(1);
          out.status = static_cast<int>(s.integer(2));
          out.response = s.text(3);
        }
      }
    }
  }
  if (known) {
    tx.commit();
    return out;
  }
  Statement ins(db_,
                "INSERT OR REPLACE INTO idempotency(scope_key, body_sha256, job_id, status, "
                "response, created_ms) "
                "VALUES (?, ?, '', 0, '', ?)");
  ins.bind(1, scope_key).bind(2, body_sha256).bind(3, t);
  ins.step();
  tx.commit();
  return out;
}

void JobStore::complete_idempotent(const std::string& scope_key, int status,
                                   const std::string& body) {
  std::lock_guard lock(mutex_);
  Statement s(db_, "UPDATE idempotency SET status = ?, response = ? WHERE scope_key = ?");
  s.bind(1, status).bind(2, body).bind(3, scope_key);
  s.step();
}

void JobStore::abandon_idempotent(const std::string& scope_key) {
  std::lock_guard lock(mutex_);
  Statement s(db_, "DELETE FROM idempotency WHERE scope_key = ? AND status = 0");
  s.bind(1, scope_key);
  s.step();
}

}  // namespace saltus::storage
