#pragma once

// The database behind the store (private to himm_store): one writer connection on a writer
// thread that groups queued writes into one transaction (group commit) and a pool of reader
// connections. Every store interface (episodes, maps, vectors, rules) reads and writes through
// one Database; SqliteDatabase (sqlite_database.cc) and PostgresDatabase (postgres.cc) give it
// its connections. A connection that lost its server is opened anew before its next use.
// Thread-safe.

#include <atomic>
#include <cstring>
#include <deque>
#include <functional>
#include <future>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "himm/common/clock.h"
#include "himm/common/mutex.h"
#include "himm/server/store.h"
#include "sql.h"

namespace himm::server {

class Database {
 public:
  // Opens the backend options.backend names: connects, applies the migrations, opens the
  // readers and starts the writer thread.
  static Result<std::unique_ptr<Database>> Open(const StoreOptions& options, const Clock& clock);
  virtual ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  // Runs `fn` on an idle reader connection, waiting for one if all are busy. UNAVAILABLE
  // once closed, or when a lost connection cannot be opened again.
  template <typename Fn>
  auto Read(Fn&& fn) const -> decltype(fn(std::declval<Connection&>()));

  // Queues `apply` for the writer thread and waits until its transaction is durable; `apply`
  // runs in its own savepoint, so a failing one rolls back alone. UNAVAILABLE when the queue
  // is full or the database is closing.
  Status Write(std::function<Status(Connection&)> apply);
  // Write, but a write that fails for want of disk space gives up the reserve (SQLite's,
  // StoreOptions::reserve_bytes) and is tried once more (for deletes, which win space back).
  Status WriteUsingReserve(const std::function<Status(Connection&)>& apply);

  // Stops accepting writes, commits everything queued, lets the backend finish (SQLite
  // checkpoints its WAL) and closes. Idempotent.
  Status Close();

  // Runs `observer` on the writer's connection after every commit, before the batch's writes
  // are acknowledged (it sees them all). One observer; set it before writes begin.
  void ObserveCommits(std::function<void(Connection&)> observer);

  // Bytes the database takes (SQLite: its file and WAL; PostgreSQL: pg_database_size as of
  // the last commit that measured it, at most every few seconds).
  virtual uint64_t SizeBytes() const = 0;

  Dialect dialect() const { return dialect_; }
  size_t queue_depth() const;
  const StoreOptions& options() const { return options_; }
  const Clock& clock() const { return clock_; }

 protected:
  Database(StoreOptions options, const Clock& clock, Dialect dialect);
  // Opens the readers and starts the writer thread on `writer`.
  Status Start(std::unique_ptr<Connection> writer);
  // A new connection: the writer's or a reader's.
  virtual Result<std::unique_ptr<Connection>> Connect(bool writer) const = 0;
  // What opens the writer's transaction.
  virtual std::string_view BeginSql() const { return "BEGIN"; }
  // After a write failed with `st` for want of space: whether space was freed for a retry.
  virtual bool FreeSpace(const Status& st);
  // After a write succeeded: takes back space FreeSpace gave up, if any.
  virtual void RetakeSpace() {}
  // On the writer's connection after every commit, before the observer.
  virtual void Committed(Connection&) {}
  // On the writer's connection once the last write is committed, before it closes.
  virtual Status Finish(Connection&) { return Status::Ok(); }

 private:
  struct WriteOp;
  Result<std::unique_ptr<Connection>> TakeReader() const;
  void ReturnReader(std::unique_ptr<Connection> conn) const;
  void WriterLoop();
  void CommitBatch(std::vector<std::unique_ptr<WriteOp>>& batch);

  const StoreOptions options_;
  const Clock& clock_;
  const Dialect dialect_;
  std::unique_ptr<Connection> writer_conn_;  // used by the writer thread only
  std::thread writer_;

  mutable Mutex queue_mu_;
  CondVar queue_cv_;
  std::deque<std::unique_ptr<WriteOp>> queue_ HIMM_GUARDED_BY(queue_mu_);
  bool closed_ HIMM_GUARDED_BY(queue_mu_) = false;

  Mutex observer_mu_;
  std::function<void(Connection&)> observer_ HIMM_GUARDED_BY(observer_mu_);

  mutable Mutex readers_mu_;
  mutable CondVar readers_cv_;
  mutable std::vector<std::unique_ptr<Connection>> idle_readers_ HIMM_GUARDED_BY(readers_mu_);
  bool readers_closed_ HIMM_GUARDED_BY(readers_mu_) = false;
};

// The two backends' Open (sqlite_database.cc, postgres.cc).
Result<std::unique_ptr<Database>> OpenSqliteDatabase(const StoreOptions& options,
                                                     const Clock& clock);
Result<std::unique_ptr<Database>> OpenPostgresDatabase(const StoreOptions& options,
                                                       const Clock& clock);

template <typename Fn>
auto Database::Read(Fn&& fn) const -> decltype(fn(std::declval<Connection&>())) {
  Result<std::unique_ptr<Connection>> conn = TakeReader();
  if (!conn.ok()) return conn.status();
  auto result = fn(**conn);
  ReturnReader(std::move(conn).value());
  return result;
}

// Blob encodings shared by the store's tables.
inline std::vector<uint8_t> FloatBlob(const std::vector<float>& v) {
  const auto* p = reinterpret_cast<const uint8_t*>(v.data());
  return {p, p + v.size() * sizeof(float)};
}

inline std::vector<float> BlobFloats(const std::vector<uint8_t>& b) {
  std::vector<float> v(b.size() / sizeof(float));
  std::memcpy(v.data(), b.data(), v.size() * sizeof(float));
  return v;
}

// Column layouts the tables share, read from column `first` on: a pose as px, py, pz, qx, qy,
// qz, qw; a 3D box as min_x, min_y, min_z, max_x, max_y, max_z.
inline Pose PoseColumns(const Statement& st, int first) {
  Pose p;
  p.position = {st.Real(first), st.Real(first + 1), st.Real(first + 2)};
  p.orientation = Eigen::Quaterniond(st.Real(first + 6), st.Real(first + 3), st.Real(first + 4),
                                     st.Real(first + 5));
  return p;
}

inline Box3D BoxColumns(const Statement& st, int first) {
  return Box3D{{st.Real(first), st.Real(first + 1), st.Real(first + 2)},
               {st.Real(first + 3), st.Real(first + 4), st.Real(first + 5)}};
}

// An embedding from its space and blob columns; none when either is NULL.
inline Embedding EmbeddingColumns(const Statement& st, int space, int blob) {
  if (st.IsNull(space) || st.IsNull(blob)) return {};
  return {st.Text(space), BlobFloats(st.Blob(blob))};
}

template <typename Msg>
std::vector<uint8_t> ProtoBlob(const Msg& m) {
  std::vector<uint8_t> out(m.ByteSizeLong());
  m.SerializeToArray(out.data(), static_cast<int>(out.size()));
  return out;
}

}  // namespace himm::server
