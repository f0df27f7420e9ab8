// The SQLite plumbing that the job store and the sweep store share: one connection opened
// in WAL mode with synchronous=FULL and foreign keys on (docs/design.md, "The daemon"),
// prepared statements that bind by position, and BEGIN IMMEDIATE transactions. Every failure
// throws StoreError with the store's name in front of SQLite's message ("job store: ...").
//
// Not thread-safe by itself: each store keeps its connection behind its own mutex.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

struct sqlite3;
struct sqlite3_stmt;

namespace saltus::storage {

class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace sqlite {

// One open database; closed by the destructor.
class Connection {
 public:
  // Opens (creating if needed) `database`; `name` starts every error message. Throws
  // StoreError.
  Connection(const std::filesystem::path& database, std::string name);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // Runs one or more statements that return no rows.
  void exec(const char* sql) const;
  // Rows changed by the last INSERT, UPDATE or DELETE.
  int changes() const;
  sqlite3* handle() const { return db_; }
  const std::string& name() const { return name_; }

 private:
  sqlite3* db_ = nullptr;
  std::string name_;
};

// One prepared statement; binds by position (1-based).
class Statement {
 public:
  Statement(const Connection& db, const char* sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int i, const std::string& v);
  Statement& bind(int i, const char* v) { return bind(i, std::string(v)); }
  Statement& bind(int i, std::int64_t v);
  Statement& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Statement& bind(int i, double v);
  Statement& bind(int i, std::optional<double> v);  // nullopt binds NULL
  // True while a row is available.
  bool step();
  std::string text(int c) const;
  std::int64_t integer(int c) const;
  double real(int c) const;
  bool is_null(int c) const;
  int changes() const { return db_.changes(); }

 private:
  const Connection& db_;
  sqlite3_stmt* stmt_ = nullptr;
};

// BEGIN IMMEDIATE ... COMMIT, rolled back unless commit() was reached.
class Transaction {
 public:
  explicit Transaction(const Connection& db);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  void run(const char* sql);
  const Connection& db_;
  bool done_ = false;
};

}  // namespace sqlite
}  // namespace saltus::storage
