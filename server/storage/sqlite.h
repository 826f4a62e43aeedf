#pragma once

// A thin RAII layer over the SQLite C API: one Connection per thread at a time, prepared
// statements cached per connection. Errors become Status values.

#include <sqlite3.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/status.h"

namespace himm::server {

class Statement;

// One SQLite connection. Thread-compatible: callers make sure one thread uses it at a time.
class Connection {
 public:
  // Opens (creating if asked) the database at `path` through the SQLite VFS named `vfs`
  // (empty: the default) and applies the per-connection pragmas (foreign keys, busy
  // timeout, synchronous level).
  static Result<std::unique_ptr<Connection>> Open(const std::string& path, bool create,
                                                  int busy_timeout_ms, std::string_view synchronous,
                                                  const std::string& vfs = "");
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // Runs one or more statements that return no rows we need.
  Status Exec(std::string_view sql);
  // Returns the cached prepared statement for `sql`, reset and with bindings cleared.
  Result<Statement*> Prepare(const std::string& sql);
  Status Error(std::string_view what) const;
  int64_t LastInsertRowid() const { return sqlite3_last_insert_rowid(db_); }
  int Changes() const { return sqlite3_changes(db_); }
  sqlite3* raw() { return db_; }

 private:
  explicit Connection(sqlite3* db) : db_(db) {}
  sqlite3* db_;
  std::map<std::string, std::unique_ptr<Statement>, std::less<>> cache_;
};

// A prepared statement owned by its Connection's cache.
class Statement {
 public:
  Statement(Connection* conn, sqlite3_stmt* stmt) : conn_(conn), stmt_(stmt) {}
  ~Statement() { sqlite3_finalize(stmt_); }

  // Binds parameter i (from 1). A failed bind (a wrong index, a value over SQLite's length
  // limit, no memory) is kept and returned by the next Step or Run, which then does not step.
  Statement& Bind(int i, int64_t v);
  Statement& Bind(int i, double v);
  Statement& Bind(int i, std::string_view v);
  Statement& BindBlob(int i, const void* data, size_t n);
  Statement& BindNull(int i);

  // Steps once: true when a row is available, false when done; an error Status otherwise.
  Result<bool> Step();
  // Steps to completion, expecting no rows.
  Status Run();

  int64_t Int(int col) const { return sqlite3_column_int64(stmt_, col); }
  double Real(int col) const { return sqlite3_column_double(stmt_, col); }
  std::string Text(int col) const;
  std::vector<uint8_t> Blob(int col) const;
  bool IsNull(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  void Reset();

 private:
  Statement& Check(int rc, int i);

  Connection* conn_;
  sqlite3_stmt* stmt_;
  int bind_rc_ = SQLITE_OK;  // the first failed bind since the last Reset
  int bind_index_ = 0;
};

}  // namespace himm::server
