#include "storage/sqlite_db.hpp"

#include <utility>

#include <sqlite3.h>

namespace saltus::storage::sqlite {

Connection::Connection(const std::filesystem::path& database, std::string name)
    : name_(std::move(name)) {
  if (sqlite3_open_v2(database.c_str(), &db_,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    std::string message = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw StoreError(name_ + ": cannot open " + database.string() + ": " + message);
  }
  sqlite3_busy_timeout(db_, 5000);
  try {
    // WAL: readers never block the writer; FULL: a commit is fsynced before it returns.
    exec("PRAGMA journal_mode = WAL");
    exec("PRAGMA synchronous = FULL");
    exec("PRAGMA foreign_keys = ON");
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

Connection::~Connection() {
  sqlite3_close(db_);
}

void Connection::exec(const char* sql) const {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string message = err ? err : "unknown";
    sqlite3_free(err);
    throw StoreError(name_ + ": " + message);
  }
}

int Connection::changes() const {
  return sqlite3_changes(db_);
}

Statement::Statement(const Connection& db, const char* sql) : db_(db) {
  if (sqlite3_prepare_v2(db.handle(), sql, -1, &stmt_, nullptr) != SQLITE_OK)
    throw StoreError(db.name() + ": prepare: " + sqlite3_errmsg(db.handle()));
}

Statement::~Statement() {
  sqlite3_finalize(stmt_);
}

Statement& Statement::bind(int i, const std::string& v) {
  sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  return *this;
}

Statement& Statement::bind(int i, std::int64_t v) {
  sqlite3_bind_int64(stmt_, i, v);
  return *this;
}

Statement& Statement::bind(int i, double v) {
  sqlite3_bind_double(stmt_, i, v);
  return *this;
}

Statement& Statement::bind(int i, std::optional<double> v) {
  if (v)
    sqlite3_bind_double(stmt_, i, *v);
  else
    sqlite3_bind_null(stmt_, i);
  return *this;
}

bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  throw StoreError(db_.name() + ": " + sqlite3_errmsg(db_.handle()));
}

std::string Statement::text(int c) const {
  const auto* p = sqlite3_column_text(stmt_, c);
  return p ? std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(stmt_, c))
           : std::string();
}

std::int64_t Statement::integer(int c) const {
  return sqlite3_column_int64(stmt_, c);
}

double Statement::real(int c) const {
  return sqlite3_column_double(stmt_, c);
}

bool Statement::is_null(int c) const {
  return sqlite3_column_type(stmt_, c) == SQLITE_NULL;
}

Transaction::Transaction(const Connection& db) : db_(db) {
  run("BEGIN IMMEDIATE");
}

Transaction::~Transaction() {
  if (!done_) sqlite3_exec(db_.handle(), "ROLLBACK", nullptr, nullptr, nullptr);
}

void Transaction::commit() {
  run("COMMIT");
  done_ = true;
}

void Transaction::run(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_.handle(), sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string message = err ? err : "unknown";
    sqlite3_free(err);
    throw StoreError(db_.name() + ": " + sql + ": " + message);
  }
}

}  // namespace saltus::storage::sqlite
