#include "sqlite.h"

#include "text_repair.h"

namespace himm::server {

Result<std::unique_ptr<SqliteConnection>> SqliteConnection::Open(const std::string& path,
                                                                 bool create, int busy_timeout_ms,
                                                                 std::string_view synchronous,
                                                                 const std::string& vfs) {
  sqlite3* db = nullptr;
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX | (create ? SQLITE_OPEN_CREATE : 0);
  const int rc = sqlite3_open_v2(path.c_str(), &db, flags, vfs.empty() ? nullptr : vfs.c_str());
  if (rc != SQLITE_OK) {
    std::string msg = db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    sqlite3_close(db);
    // A file that cannot be opened stays so (a path under /proc, no permission): final.
    const std::string why = "cannot open database " + path + ": " + msg;
    return (rc & 0xff) == SQLITE_BUSY ? Status::Unavailable(why) : Status::FailedPrecondition(why);
  }
  std::unique_ptr<SqliteConnection> conn(new SqliteConnection(db));
  sqlite3_busy_timeout(db, busy_timeout_ms);
  sqlite3_extended_result_codes(db, 1);
  RegisterTextFunctions(db);
  HIMM_RETURN_IF_ERROR(conn->Exec("PRAGMA foreign_keys = ON"));
  HIMM_RETURN_IF_ERROR(conn->Exec("PRAGMA synchronous = " + std::string(synchronous)));
  return conn;
}

SqliteConnection::~SqliteConnection() {
  cache_.clear();
  sqlite3_close(db_);
}

Status SqliteConnection::Error(std::string_view what) const {
  const int rc = sqlite3_extended_errcode(db_);
  std::string msg = std::string(what) + ": " + sqlite3_errmsg(db_);
  if ((rc & 0xff) == SQLITE_CORRUPT || (rc & 0xff) == SQLITE_NOTADB) return Status::DataLoss(msg);
  if ((rc & 0xff) == SQLITE_FULL) return Status::ResourceExhausted(msg);
  if ((rc & 0xff) == SQLITE_BUSY || (rc & 0xff) == SQLITE_LOCKED) return Status::Unavailable(msg);
  if ((rc & 0xff) == SQLITE_READONLY) return Status::FailedPrecondition(msg);
  return Status::Internal(msg);
}

Status SqliteConnection::Exec(std::string_view sql) {
  char* err = nullptr;
  const std::string s(sql);
  if (sqlite3_exec(db_, s.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    Status st = Error("sqlite");
    return {st.code(), msg + " (in: " + s.substr(0, 80) + ")"};
  }
  return Status::Ok();
}

Result<Statement*> SqliteConnection::Prepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) {
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v3(db_, sql.c_str(), static_cast<int>(sql.size()),
                           SQLITE_PREPARE_PERSISTENT, &stmt, nullptr) != SQLITE_OK) {
      return Error("prepare '" + sql.substr(0, 60) + "'");
    }
    it = cache_.emplace(sql, std::make_unique<SqliteStatement>(this, stmt)).first;
  }
  it->second->Reset();
  return it->second.get();
}

Statement& SqliteStatement::Check(int rc, int i) {
  if (rc != SQLITE_OK && bind_rc_ == SQLITE_OK) {
    bind_rc_ = rc;
    bind_index_ = i;
  }
  return *this;
}

Statement& SqliteStatement::Bind(int i, int64_t v) {
  return Check(sqlite3_bind_int64(stmt_, i, v), i);
}
Statement& SqliteStatement::Bind(int i, double v) {
  return Check(sqlite3_bind_double(stmt_, i, v), i);
}
Statement& SqliteStatement::Bind(int i, std::string_view v) {
  return Check(sqlite3_bind_text64(stmt_, i, v.data(), v.size(), SQLITE_TRANSIENT, SQLITE_UTF8), i);
}
Statement& SqliteStatement::BindBlob(int i, const void* data, size_t n) {
  if (n == 0) return Check(sqlite3_bind_zeroblob(stmt_, i, 0), i);
  return Check(sqlite3_bind_blob64(stmt_, i, data, n, SQLITE_STATIC), i);
}
Statement& SqliteStatement::BindNull(int i) { return Check(sqlite3_bind_null(stmt_, i), i); }

Result<bool> SqliteStatement::Step() {
  if (bind_rc_ != SQLITE_OK) {
    const Code code = bind_rc_ == SQLITE_TOOBIG  ? Code::kResourceExhausted
                      : bind_rc_ == SQLITE_NOMEM ? Code::kUnavailable
                                                 : Code::kInternal;
    return Status(code, "cannot bind parameter " + std::to_string(bind_index_) + " of '" +
                            std::string(sqlite3_sql(stmt_)).substr(0, 60) +
                            "': " + sqlite3_errstr(bind_rc_));
  }
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  return conn_->Error("step '" + std::string(sqlite3_sql(stmt_)).substr(0, 60) + "'");
}

std::string SqliteStatement::Text(int col) const {
  const auto* p = sqlite3_column_text(stmt_, col);
  return p ? std::string(reinterpret_cast<const char*>(p),
                         static_cast<size_t>(sqlite3_column_bytes(stmt_, col)))
           : std::string();
}

std::vector<uint8_t> SqliteStatement::Blob(int col) const {
  const auto* p = static_cast<const uint8_t*>(sqlite3_column_blob(stmt_, col));
  const int n = sqlite3_column_bytes(stmt_, col);
  return p ? std::vector<uint8_t>(p, p + n) : std::vector<uint8_t>();
}

void SqliteStatement::Reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
  bind_rc_ = SQLITE_OK;
  bind_index_ = 0;
}

}  // namespace himm::server
