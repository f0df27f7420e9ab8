// JobStore: the daemon's durable record of jobs, their state transitions and the
// Idempotency-Key table, in one SQLite database in WAL mode with synchronous=FULL, so
// that every change is on disk when the method returns; the HTTP layer acknowledges a
// change only after that (docs/design.md, "The daemon").
//
// States (docs/api.md): queued -> running -> succeeded | failed | cancelled, with
// cancelling while a running job stops. The Slurm backend hands a job to Slurm while it is
// still queued (claim_for_submission) and moves it to running when Slurm runs it
// (mark_started), so that a job Slurm holds PENDING shows queued. Every transition is one
// transaction that also appends a row to job_events and bumps the job's version (the weak
// ETag of its status).
//
// Thread-safety: one connection behind a mutex; every method may be called from any
// thread. Failures of SQLite itself throw StoreError.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "storage/sqlite_db.hpp"

namespace saltus::storage {

enum class JobState { kQueued, kRunning, kCancelling, kSucceeded, kFailed, kCancelled };
const char* job_state_name(JobState state);
std::optional<JobState> parse_job_state(std::string_view name);
bool is_terminal(JobState state);
inline constexpr JobState kAllJobStates[] = {JobState::kQueued,     JobState::kRunning,
                                             JobState::kCancelling, JobState::kSucceeded,
                                             JobState::kFailed,     JobState::kCancelled};

struct JobRecord {
  std::string id;
  std::int64_t seq = 0;  // insertion order; newest first in lists, the list cursor
  std::string name;
  std::string scene;
  JobState state = JobState::kQueued;
  double progress = 0.0;        // 0..1, never decreases within an attempt
  double simulated_time = 0.0;  // s
  std::int64_t step = 0;
  std::optional<double> eta_seconds;
  std::string created_at;  // RFC 3339 UTC; empty = not yet
  std::string started_at;
  std::string finished_at;
  std::string error_code;  // empty = no error
  std::string error_message;
  std::string config_json;      // the config with every default filled in
  std::int64_t particles = 0;   // estimate at submission
  double particle_steps = 0.0;  // estimate at submission
  double wall_seconds = 0.0;    // of the current attempt, from the child's progress
  std::int64_t version = 1;     // bumped by every change
  int attempt = 0;              // child processes started so far
  bool resume = false;          // the next attempt continues from a checkpoint
  std::int64_t pid = 0;         // child process of the current attempt, 0 = none
  std::string owner;            // who submitted (a token fingerprint), "" = anonymous
  // The current attempt was handed to Slurm (claim_for_submission); a queued job so marked
  // waits in Slurm's queue and no runner claims it again.
  bool submitted = false;
};

struct JobEvent {
  std::string at;
  JobState state;
  std::string detail;
};

struct JobFilter {
  std::optional<JobState> state;
  std::optional<std::string> scene;
  int limit = 50;
  std::optional<std::int64_t> before_seq;  // the cursor: jobs with seq < before_seq
};

struct JobProgress {
  double fraction = 0.0;
  double simulated_time = 0.0;
  std::int64_t step = 0;
  double wall_seconds = 0.0;
  std::optional<double> eta_seconds;
};

// Outcome of the first look at an Idempotency-Key (IETF draft-ietf-httpapi-idempotency-key-header).
struct IdempotencyLookup {
  enum class Kind { kNew, kInFlight, kMismatch, kReplay } kind = Kind::kNew;
  int status = 0;        // kReplay: the stored response
  std::string response;  // kReplay: body
  std::string job_id;    // kReplay: the job created, if any
};

enum class RemoveResult { kRemoved, kNotFound, kNotTerminal };

class JobStore {
 public:
  // Opens (creating if needed) the database file. Throws StoreError.
  explicit JobStore(const std::filesystem::path& database);
  ~JobStore();
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  // RFC 3339 UTC with milliseconds, e.g. 2026-12-13T23:10:21.123Z.
  static std::string now();

  // Inserts a queued job (and completes a pending idempotency row in the same
  // transaction when idempotency_scope is not empty). job.created_at must be set.
  void create(const JobRecord& job, const std::string& idempotency_scope = {},
              int response_status = 0, const std::string& response_body = {});
  std::optional<JobRecord> get(const std::string& id) const;
  std::vector<JobRecord> list(const JobFilter& filter) const;
  std::vector<JobEvent> events(const std::string& id) const;
  std::map<JobState, std::int64_t> count_by_state() const;
  // The running jobs' summed estimated particle-steps per wall second (for /metrics).
  double running_particle_steps_per_second() const;

  // queued -> running for the oldest queued job not handed to Slurm; attempt+1, started_at
  // set once (the local pool).
  std::optional<JobRecord> claim_next();
  // The Slurm backend: the oldest queued job not yet handed to Slurm, marked submitted with
  // attempt+1 and no Slurm job id; it stays queued, started_at unset, and neither claim
  // returns it again until requeue().
  std::optional<JobRecord> claim_for_submission();
  // queued (submitted) -> running when Slurm runs the job; started_at set once (also for a
  // job cancelled while queued in Slurm, which stays cancelling). True when it changed.
  bool mark_started(const std::string& id, const std::string& detail);
  void set_pid(const std::string& id, std::int64_t pid);
  // Stores progress if it changed; returns true when the version was bumped.
  bool update_progress(const std::string& id, const JobProgress& progress);
  // running|cancelling -> a terminal state. code/message empty for success.
  JobRecord finish(const std::string& id, JobState state, const std::string& code,
                   const std::string& message);
  // queued -> cancelled at once; running, or queued and submitted to Slurm -> cancelling
  // (the runner ends it); otherwise unchanged.
  std::optional<JobRecord> request_cancel(const std::string& id);
  // running|cancelling, or queued and submitted -> queued, to run again (resume = continue
  // from a checkpoint); the next claim makes a new attempt.
  void requeue(const std::string& id, bool resume, const std::string& reason);
  RemoveResult remove(const std::string& id);
  // Jobs a previous daemon left running or cancelling (the Slurm backend: the jobs it
  // supervises).
  std::vector<JobRecord> interrupted() const;
  // The jobs the Slurm backend supervises: those handed to Slurm still queued, and the
  // running or cancelling ones, oldest first.
  std::vector<JobRecord> supervised() const;
  // The Slurm backend (server/slurm_runner.hpp): the Slurm job id of the current attempt
  // ("" = none), recorded with a job event saying `detail`, and read back after a restart;
  // recorded only for a job submitted (queued), running or cancelling.
  void set_slurm_job_id(const std::string& id, const std::string& slurm_job_id,
                        const std::string& detail);
  std::string slurm_job_id(const std::string& id) const;
  // A job event in the job's current state (e.g. Slurm's state changing), nothing else.
  void note(const std::string& id, const std::string& detail);
  // Round trip that needs a writable database (for /readyz).
  bool writable();

  // Idempotency. scope_key = (client, method, path, key). A pending row older than
  // stale_seconds is considered abandoned (the daemon died before answering).
  IdempotencyLookup begin_idempotent(const std::string& scope_key, const std::string& body_sha256,
                                     int stale_seconds = 60);
  // Stores the answer to a request that did not create a job (e.g. a 422).
  void complete_idempotent(const std::string& scope_key, int status, const std::string& body);
  // Forgets a pending key (the request failed before it had an answer worth replaying).
  void abandon_idempotent(const std::string& scope_key);

 private:
  void migrate_slurm_columns();
  void add_event(const std::string& id, JobState state, const std::string& detail) const;
  std::optional<JobRecord> get_locked(const std::string& id) const;

  sqlite::Connection db_;
  mutable std::mutex mutex_;
};

}  // namespace saltus::storage
