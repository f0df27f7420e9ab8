// SweepStore: the durable record of sweeps (POST /v1/sweeps, docs/sweeps.md) in its own
// SQLite database beside the job store (data_dir/sweeps.sqlite), WAL mode with
// synchronous=FULL, so a sweep is on disk before the daemon answers.
//
// A sweep holds its request (base config, axes, seeds), its points and one child row per
// (point, replicate) with the child job's id and its validated config. The rows are written
// in one transaction *before* any child is queued, with `children_queued` false; the daemon
// then queues the children and sets it. A daemon that dies in between finds the sweep with
// `children_queued` false on restart and queues the children its backend does not know
// (reconcile), so a child is neither lost nor queued twice. The sweep's state is not stored:
// it is derived from its children's (server/sweep_service.hpp); only a cancel request is.
//
// Thread-safety: one connection behind a mutex; every method may be called from any thread.
// Failures of SQLite itself throw StoreError (storage/sqlite_db.hpp).
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "storage/sqlite_db.hpp"

namespace saltus::storage {

struct SweepChild {
  int point = 0;      // index into SweepRecord::points_json
  int replicate = 0;  // 0 .. seeds-1
  std::string job_id;
  std::string config_json;  // the validated child config, as queued
};

struct SweepRecord {
  std::string id;
  std::int64_t seq = 0;  // insertion order; newest first in lists
  std::string name;
  std::string scene;
  std::string created_at;     // RFC 3339 UTC
  std::string request_json;   // {"base", "axes", "zip", "seeds"} as given
  std::string points_json;    // [{"<axis>": value, ...}, ...], one object per point
  std::string owner;          // token fingerprint of the submitter, "" = anonymous
  std::string idempotency_scope;  // "" = none
  bool children_queued = false;
  bool cancel_requested = false;
  std::int64_t version = 1;  // bumped by every change of the sweep row
  std::vector<SweepChild> children;  // ordered by (point, replicate)
};

class SweepStore {
 public:
  // Opens (creating if needed) the database file. Throws StoreError.
  explicit SweepStore(const std::filesystem::path& database);
  ~SweepStore();
  SweepStore(const SweepStore&) = delete;
  SweepStore& operator=(const SweepStore&) = delete;

  // Inserts the sweep and its children rows in one transaction.
  void create(const SweepRecord& sweep);
  std::optional<SweepRecord> get(const std::string& id) const;
  // The sweep created under an Idempotency-Key scope, if any.
  std::optional<SweepRecord> find_by_idempotency(const std::string& scope) const;
  // Newest first; before_seq is the list cursor (sweeps with seq < before_seq).
  std::vector<SweepRecord> list(int limit, std::optional<std::int64_t> before_seq) const;
  // Sweeps whose children were not all queued yet (a daemon died in between).
  std::vector<SweepRecord> unqueued() const;
  void mark_children_queued(const std::string& id);
  // Records a cancel request; returns false when there is no such sweep.
  bool request_cancel(const std::string& id);
  bool remove(const std::string& id);

 private:
  std::optional<SweepRecord> get_locked(const std::string& id) const;

  sqlite::Connection db_;
  mutable std::mutex mutex_;
};

}  // namespace saltus::storage
