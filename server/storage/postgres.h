#pragma once

// The store's SQL layer over libpq (private to himm_store). Statements keep the `?` and `?N`
// parameters the store writes: they become `$1`, `$2`, ... in order of first use (so a
// statement may leave numbers out), are prepared on the server once per connection and per
// kind of value bound (an integer binds as bigint, a real as double precision, text untyped
// for the server to infer, a blob as bytea, NULL untyped), and send their values in text form
// (blobs as bytes). Rows come back in binary form and are read by their column's type.

#include <libpq-fe.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "sql.h"

namespace himm::server {

class PgStatement;

// One PostgreSQL connection. Thread-compatible: callers make sure one thread uses it at a time.
class PgConnection final : public Connection {
 public:
  // Connects with the libpq connection string `conninfo` (its application_name defaults to
  // "himmd"), client encoding UTF8. UNAVAILABLE when no server answers, FAILED_PRECONDITION
  // when one refuses (authentication, an unknown database).
  static Result<std::unique_ptr<PgConnection>> Open(const std::string& conninfo);
  ~PgConnection() override;
  PgConnection(const PgConnection&) = delete;
  PgConnection& operator=(const PgConnection&) = delete;

  Status Exec(std::string_view sql) override;
  Result<Statement*> Prepare(const std::string& sql) override;
  int64_t Changes() const override { return changes_; }
  bool InTransaction() const override;
  bool Healthy() const override { return PQstatus(conn_) == CONNECTION_OK; }
  Dialect dialect() const override { return Dialect::kPostgres; }

  // The status of a result that is not `expected` (nullptr: the connection failed), with
  // `what` and the server's message.
  Status ErrorOf(const PGresult* result, std::string_view what) const;
  // The name of the server-side statement for `sql` with these parameter types, prepared on
  // first use.
  Result<std::string> Prepared(const std::string& sql, const std::vector<Oid>& types);
  void set_changes(int64_t n) { changes_ = n; }
  PGconn* raw() { return conn_; }

 private:
  explicit PgConnection(PGconn* conn) : conn_(conn) {}
  PGconn* conn_;
  int64_t changes_ = 0;
  std::map<std::string, std::unique_ptr<PgStatement>, std::less<>> cache_;
  std::map<std::string, std::string, std::less<>> prepared_;  // sql + types -> name
};

class PgStatement final : public Statement {
 public:
  // `sql` with `?` parameters; translated here.
  PgStatement(PgConnection* conn, const std::string& sql);
  ~PgStatement() override;
  PgStatement(const PgStatement&) = delete;
  PgStatement& operator=(const PgStatement&) = delete;

  using Statement::Bind;
  Statement& Bind(int i, int64_t v) override;
  Statement& Bind(int i, double v) override;
  Statement& Bind(int i, std::string_view v) override;
  Statement& BindBlob(int i, const void* data, size_t n) override;
  Statement& BindNull(int i) override;
  Result<bool> Step() override;

  int64_t Int(int col) const override;
  double Real(int col) const override;
  std::string Text(int col) const override;
  std::vector<uint8_t> Blob(int col) const override;
  bool IsNull(int col) const override;
  void Reset() override;

 private:
  struct Param {
    Oid type = 0;
    bool null = true;
    bool binary = false;
    std::string value;
  };
  Statement& Set(int i, Oid type, bool binary, std::string value, bool null = false);
  Status Execute();
  std::string_view Raw(int col) const;

  PgConnection* conn_;
  std::string original_;      // as the store wrote it, for messages
  std::vector<int> slot_of_;  // ?N -> index into params_, or -1 when N is not used
  std::string sql_;           // with $n parameters (set after slot_of_, from it)
  std::vector<Param> params_;
  std::string bind_error_;  // the first failed bind since the last Reset
  PGresult* result_ = nullptr;
  int row_ = -1;
};

}  // namespace himm::server
