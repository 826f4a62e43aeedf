#pragma once

// The store's SQL layer over the SQLite C API (private to himm_store): prepared statements
// cached per connection, errors as Status values.

#include <sqlite3.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "sql.h"

namespace himm::server {

class SqliteStatement;

// One SQLite connection. Thread-compatible: callers make sure one thread uses it at a time.
class SqliteConnection final : public Connection {
 public:
  // Opens (creating if asked) the database at `path` through the SQLite VFS named `vfs`
  // (empty: the default) and applies the per-connection pragmas (foreign keys, busy
  // timeout, synchronous level).
  static Result<std::unique_ptr<SqliteConnection>> Open(const std::string& path, bool create,
                                                        int busy_timeout_ms,
                                                        std::string_view synchronous,
                                                        const std::string& vfs = "");
  ~SqliteConnection() override;
  SqliteConnection(const SqliteConnection&) = delete;
  SqliteConnection& operator=(const SqliteConnection&) = delete;

  Status Exec(std::string_view sql) override;
  Result<Statement*> Prepare(const std::string& sql) override;
  int64_t Changes() const override { return sqlite3_changes64(db_); }
  bool InTransaction() const override { return sqlite3_get_autocommit(db_) == 0; }
  Dialect dialect() const override { return Dialect::kSqlite; }

  Status Error(std::string_view what) const;
  sqlite3* raw() { return db_; }

 private:
  explicit SqliteConnection(sqlite3* db) : db_(db) {}
  sqlite3* db_;
  std::map<std::string, std::unique_ptr<SqliteStatement>, std::less<>> cache_;
};

class SqliteStatement final : public Statement {
 public:
  SqliteStatement(SqliteConnection* conn, sqlite3_stmt* stmt) : conn_(conn), stmt_(stmt) {}
  ~SqliteStatement() override { sqlite3_finalize(stmt_); }

  // A failed bind (a wrong index, a value over SQLite's length limit, no memory) is kept and
  // returned by the next Step or Run.
  using Statement::Bind;
  Statement& Bind(int i, int64_t v) override;
  Statement& Bind(int i, double v) override;
  Statement& Bind(int i, std::string_view v) override;
  Statement& BindBlob(int i, const void* data, size_t n) override;
  Statement& BindNull(int i) override;
  Result<bool> Step() override;

  int64_t Int(int col) const override { return sqlite3_column_int64(stmt_, col); }
  double Real(int col) const override { return sqlite3_column_double(stmt_, col); }
  std::string Text(int col) const override;
  std::vector<uint8_t> Blob(int col) const override;
  bool IsNull(int col) const override { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  void Reset() override;

 private:
  Statement& Check(int rc, int i);

  SqliteConnection* conn_;
  sqlite3_stmt* stmt_;
  int bind_rc_ = SQLITE_OK;  // the first failed bind since the last Reset
  int bind_index_ = 0;
};

}  // namespace himm::server
