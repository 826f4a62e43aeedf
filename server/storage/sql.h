#pragma once

// The store's SQL layer (private to himm_store): one Connection and Statement interface over
// SQLite (sqlite.h) and PostgreSQL (postgres.h), so that every store interface is written
// once. Statements use `?` or `?N` parameters and the SQL both engines accept; where they
// differ the Dialect says which to write (Dialect helpers below).

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/status.h"

namespace himm::server {

enum class Dialect { kSqlite, kPostgres };

class Statement;

// One database connection. Thread-compatible: callers make sure one thread uses it at a time.
class Connection {
 public:
  virtual ~Connection() = default;

  // Runs one or more statements that return no rows we need.
  virtual Status Exec(std::string_view sql) = 0;
  // Returns the cached prepared statement for `sql`, reset and with bindings cleared.
  virtual Result<Statement*> Prepare(const std::string& sql) = 0;
  // Rows changed by the last INSERT, UPDATE or DELETE.
  virtual int64_t Changes() const = 0;
  // Whether a transaction is open (also one that failed and awaits its rollback). False after
  // the engine rolled a transaction back on its own (SQLite on a full disk) or lost the
  // connection.
  virtual bool InTransaction() const = 0;
  // False once the connection to the server is lost: it must be opened anew.
  virtual bool Healthy() const { return true; }
  virtual Dialect dialect() const = 0;
};

// A prepared statement owned by its Connection's cache.
class Statement {
 public:
  virtual ~Statement() = default;

  // Binds parameter i (from 1). A failed bind is kept and returned by the next Step or Run,
  // which then does not step.
  virtual Statement& Bind(int i, int64_t v) = 0;
  virtual Statement& Bind(int i, double v) = 0;
  virtual Statement& Bind(int i, std::string_view v) = 0;
  Statement& Bind(int i, const std::string& v) { return Bind(i, std::string_view(v)); }
  Statement& Bind(int i, const char* v) { return Bind(i, std::string_view(v)); }
  virtual Statement& BindBlob(int i, const void* data, size_t n) = 0;
  virtual Statement& BindNull(int i) = 0;

  // Steps once: true when a row is available, false when done; an error Status otherwise.
  virtual Result<bool> Step() = 0;
  // Steps to completion, expecting no rows.
  Status Run() {
    Result<bool> row = Step();
    Reset();
    return row.status();
  }

  // The current row's columns, from 0. Integers read as reals and the other way round; NULL
  // reads as 0, "" and no bytes.
  virtual int64_t Int(int col) const = 0;
  virtual double Real(int col) const = 0;
  virtual std::string Text(int col) const = 0;
  virtual std::vector<uint8_t> Blob(int col) const = 0;
  virtual bool IsNull(int col) const = 0;
  virtual void Reset() = 0;
};

// Runs an `INSERT ... RETURNING id`: the new row's id.
inline Result<int64_t> InsertReturningId(Statement& st) {
  HIMM_ASSIGN_OR_RETURN(bool row, st.Step());
  const int64_t id = row ? st.Int(0) : 0;
  st.Reset();
  if (!row) return Status::Internal("an insert returned no id");
  return id;
}

// `SELECT <ids>` for a JSON array of integers bound to parameter `param` ("[3,7]"): the
// rows of a set given as one parameter.
inline std::string IdsOfJsonArray(Dialect d, int param) {
  const std::string p = "?" + std::to_string(param);
  return d == Dialect::kSqlite
             ? "SELECT value FROM json_each(" + p + ")"
             : "SELECT CAST(value AS BIGINT) FROM json_array_elements_text(CAST(" + p +
                   " AS json))";
}

}  // namespace himm::server
