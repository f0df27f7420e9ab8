#include "storage/sweep_store.hpp"

namespace saltus::storage {

namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS sweeps (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  id TEXT NOT NULL UNIQUE,
  name TEXT NOT NULL,
  scene TEXT NOT NULL,
  created_at TEXT NOT NULL,
  request_json TEXT NOT NULL,
  points_json TEXT NOT NULL,
  owner TEXT NOT NULL DEFAULT '',
  idempotency_scope TEXT NOT NULL DEFAULT '',
  children_queued INTEGER NOT NULL DEFAULT 0,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  version INTEGER NOT NULL DEFAULT 1
);
CREATE INDEX IF NOT EXISTS sweeps_by_scope ON sweeps(idempotency_scope);
CREATE TABLE IF NOT EXISTS sweep_children (
  sweep_id TEXT NOT NULL REFERENCES sweeps(id) ON DELETE CASCADE,
  point INTEGER NOT NULL,
  replicate INTEGER NOT NULL,
  job_id TEXT NOT NULL UNIQUE,
  config_json TEXT NOT NULL,
  PRIMARY KEY (sweep_id, point, replicate)
);
PRAGMA user_version = 1;
)sql";

using sqlite::Statement;
using sqlite::Transaction;

constexpr const char* kSweepColumns =
    "id, seq, name, scene, created_at, request_json, points_json, owner, idempotency_scope, "
    "children_queued, cancel_requested, version";

SweepRecord read_sweep(const Statement& s) {
  SweepRecord r;
  r.id = s.text(0);
  r.seq = s.integer(1);
  r.name = s.text(2);
  r.scene = s.text(3);
  r.created_at = s.text(4);
  r.request_json = s.text(5);
  r.points_json = s.text(6);
  r.owner = s.text(7);
  r.idempotency_scope = s.text(8);
  r.children_queued = s.integer(9) != 0;
  r.cancel_requested = s.integer(10) != 0;
  r.version = s.integer(11);
  return r;
}

void read_children(const sqlite::Connection& db, SweepRecord& sweep) {
  Statement s(db,
              "SELECT point, replicate, job_id, config_json FROM sweep_children WHERE sweep_id = ? "
              "ORDER BY point, replicate");
  s.bind(1, sweep.id);
  while (s.step())
    sweep.children.push_back({static_cast<int>(s.integer(0)), static_cast<int>(s.integer(1)),
                              s.text(2), s.text(3)});
}

}  // namespace

SweepStore::SweepStore(const std::filesystem::path& database) : db_(database, "sweep store") {
  db_.exec(kSchema);
}

SweepStore::~SweepStore() = default;

void SweepStore::create(const SweepRecord& sweep) {
  std::lock_guard lock(mutex_);
  Transaction tx(db_);
  {
    Statement s(db_,
                "INSERT INTO sweeps (id, name, scene, created_at, request_json, points_json, owner, "
                "idempotency_scope, children_queued, cancel_requested) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 0, 0)");
    s.bind(1, sweep.id)
        .bind(2, sweep.name)
        .bind(3, sweep.scene)
        .bind(4, sweep.created_at)
        .bind(5, sweep.request_json)
        .bind(6, sweep.points_json)
        .bind(7, sweep.owner)
        .bind(8, sweep.idempotency_scope);
    s.step();
  }
  for (const SweepChild& c : sweep.children) {
    Statement s(db_,
                "INSERT INTO sweep_children (sweep_id, point, replicate, job_id, config_json) "
                "VALUES (?, ?, ?, ?, ?)");
    s.bind(1, sweep.id).bind(2, std::int64_t{c.point}).bind(3, std::int64_t{c.replicate});
    s.bind(4, c.job_id).bind(5, c.config_json);
    s.step();
  }
  tx.commit();
}

std::optional<SweepRecord> SweepStore::get_locked(const std::string& id) const {
  Statement s(db_, (std::string("SELECT ") + kSweepColumns + " FROM sweeps WHERE id = ?").c_str());
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  SweepRecord r = read_sweep(s);
  read_children(db_, r);
  return r;
}

std::optional<SweepRecord> SweepStore::get(const std::string& id) const {
  std::lock_guard lock(mutex_);
  return get_locked(id);
}

std::optional<SweepRecord> SweepStore::find_by_idempotency(const std::string& scope) const {
  if (scope.empty()) return std::nullopt;
  std::lock_guard lock(mutex_);
  std::string id;
  {
    Statement s(db_, "SELECT id FROM sweeps WHERE idempotency_scope = ? LIMIT 1");
    s.bind(1, scope);
    if (!s.step()) return std::nullopt;
    id = s.text(0);
  }
  return get_locked(id);
}

std::vector<SweepRecord> SweepStore::list(int limit, std::optional<std::int64_t> before_seq) const {
  std::lock_guard lock(mutex_);
  Statement s(db_, (std::string("SELECT ") + kSweepColumns +
                    " FROM sweeps WHERE seq < ? ORDER BY seq DESC LIMIT ?")
                       .c_str());
  s.bind(1, before_seq.value_or(INT64_MAX)).bind(2, std::int64_t{limit});
  std::vector<SweepRecord> out;
  while (s.step()) out.push_back(read_sweep(s));
  for (SweepRecord& r : out) read_children(db_, r);
  return out;
}

std::vector<SweepRecord> SweepStore::unqueued() const {
  std::lock_guard lock(mutex_);
  std::vector<std::string> ids;
  {
    Statement s(db_, "SELECT id FROM sweeps WHERE children_queued = 0 ORDER BY seq");
    while (s.step()) ids.push_back(s.text(0));
  }
  std::vector<SweepRecord> out;
  for (const auto& id : ids)
    if (auto r = get_locked(id)) out.push_back(std::move(*r));
  return out;
}

void SweepStore::mark_children_queued(const std::string& id) {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "UPDATE sweeps SET children_queued = 1, version = version + 1 WHERE id = ?");
  s.bind(1, id);
  s.step();
}

bool SweepStore::request_cancel(const std::string& id) {
  std::lock_guard lock(mutex_);
  Statement s(db_,
              "UPDATE sweeps SET cancel_requested = 1, version = version + 1 WHERE id = ?");
  s.bind(1, id);
  s.step();
  return s.changes() > 0;
}

bool SweepStore::remove(const std::string& id) {
  std::lock_guard lock(mutex_);
  Statement s(db_, "DELETE FROM sweeps WHERE id = ?");
  s.bind(1, id);
  s.step();
  return s.changes() > 0;
}

}  // namespace saltus::storage
