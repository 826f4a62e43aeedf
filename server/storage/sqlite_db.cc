#include "sqlite_db.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>

#include "migrations.h"

namespace himm::server {
namespace {

std::string SyncPragma(std::string_view level) { return level == "normal" ? "NORMAL" : "FULL"; }

// How long after giving up the reserve the store first tries to take it again.
constexpr int64_t kReserveRetryNs = 30'000'000'000;

}  // namespace

// Exclusive advisory lock on `<db>.lock`, held for the life of the store, so a second
// himmd on the same database refuses to start instead of corrupting it.
class LockFile {
 public:
  static Result<std::unique_ptr<LockFile>> Acquire(const std::string& db_path) {
    const std::string path = db_path + ".lock";
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return Status::Unavailable("cannot open lock file " + path);
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      char buf[32] = {};
      const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
      ::close(fd);
      std::string holder = n > 0 ? std::string(buf, static_cast<size_t>(n)) : "unknown";
      while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
      return Status::FailedPrecondition("database " + db_path +
                                        " is in use by another himmd (pid " + holder + ")");
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) < 0) {
      // The lock is what matters; the pid is only a hint for the error message.
    }
    return std::unique_ptr<LockFile>(new LockFile(fd));
  }
  ~LockFile() { ::close(fd_); }

 private:
  explicit LockFile(int fd) : fd_(fd) {}
  int fd_;
};

// A queued write: runs inside the writer's transaction (within its own savepoint) and
// reports its Status through the promise once the transaction is durable.
struct SqliteDb::WriteOp {
  std::function<Status(Connection&)> apply;
  std::promise<Status> done;
};

Result<std::unique_ptr<SqliteDb>> SqliteDb::Open(const StoreOptions& options, const Clock& clock) {
  if (options.synchronous != "full" && options.synchronous != "normal") {
    return Status::InvalidArgument("store.synchronous must be 'full' or 'normal', not '" +
                                   options.synchronous + "'");
  }
  std::error_code ec;
  const std::filesystem::path parent = std::filesystem::path(options.path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  HIMM_ASSIGN_OR_RETURN(auto lock, LockFile::Acquire(options.path));
  HIMM_ASSIGN_OR_RETURN(auto writer,
                        Connection::Open(options.path, true, options.busy_timeout_ms,
                                         SyncPragma(options.synchronous), options.vfs));
  HIMM_RETURN_IF_ERROR(writer->Exec("PRAGMA journal_mode = WAL"));
  HIMM_RETURN_IF_ERROR(Migrate(*writer));
  std::unique_ptr<SqliteDb> db(new SqliteDb(options, clock, std::move(lock), std::move(writer)));
  HIMM_RETURN_IF_ERROR(db->Start());
  return db;
}

SqliteDb::SqliteDb(StoreOptions options, const Clock& clock, std::unique_ptr<LockFile> lock,
                   std::unique_ptr<Connection> writer)
    : options_(std::move(options)),
      clock_(clock),
      lock_(std::move(lock)),
      writer_conn_(std::move(writer)),
      reserve_(options_.path + ".reserve", options_.reserve_bytes, options_.vfs) {}

SqliteDb::~SqliteDb() { (void)Close(); }

Status SqliteDb::Start() {
  for (size_t i = 0; i < std::max<size_t>(1, options_.read_connections); ++i) {
    HIMM_ASSIGN_OR_RETURN(auto conn,
                          Connection::Open(options_.path, false, options_.busy_timeout_ms,
                                           SyncPragma(options_.synchronous), options_.vfs));
    HIMM_RETURN_IF_ERROR(conn->Exec("PRAGMA query_only = ON"));
    MutexLock lock(readers_mu_);  // no reader runs yet; the analysis asks for it all the same
    idle_readers_.push_back(std::move(conn));
  }
  if (options_.reserve_bytes > 0 && !reserve_.Take()) {
    spdlog::warn(
        "event=reserve_unavailable path={}.reserve bytes={} (disk full?); deletes "
        "may fail while the disk is full",
        options_.path, options_.reserve_bytes);
  }
  writer_ = std::thread([this] { WriterLoop(); });
  return Status::Ok();
}

std::unique_ptr<Connection> SqliteDb::TakeReader() const {
  MutexLock lock(readers_mu_);
  readers_cv_.Wait(
      lock, [&]() HIMM_REQUIRES(readers_mu_) { return !idle_readers_.empty() || readers_closed_; });
  if (idle_readers_.empty()) return nullptr;
  std::unique_ptr<Connection> conn = std::move(idle_readers_.back());
  idle_readers_.pop_back();
  return conn;
}

void SqliteDb::ReturnReader(std::unique_ptr<Connection> conn) const {
  {
    MutexLock lock(readers_mu_);
    idle_readers_.push_back(std::move(conn));
  }
  readers_cv_.NotifyOne();
}

Status SqliteDb::Write(std::function<Status(Connection&)> apply) {
  auto op = std::make_unique<WriteOp>();
  op->apply = std::move(apply);
  auto done = op->done.get_future();
  {
    MutexLock lock(queue_mu_);
    if (closed_) return Status::Unavailable("store is shutting down");
    if (queue_.size() >= options_.write_queue_capacity) {
      return Status::Unavailable("write queue is full (" +
                                 std::to_string(options_.write_queue_capacity) +
                                 " pending writes); retry later");
    }
    queue_.push_back(std::move(op));
  }
  queue_cv_.NotifyOne();
  Status st = done.get();
  if (st.ok()) RetakeReserve();
  return st;
}

Status SqliteDb::WriteUsingReserve(const std::function<Status(Connection&)>& apply) {
  Status st = Write(apply);
  // The disk is full: give up the reserve so that this write, which wins space back, can
  // write its transaction.
  if (st.code() == Code::kResourceExhausted && reserve_.Release()) {
    spdlog::warn("event=reserve_released bytes={} reason=\"{}\"", reserve_.bytes(), st.message());
    reserve_retry_ns_ = clock_.MonotonicNs() + kReserveRetryNs;
    st = Write(apply);
  }
  return st;
}

// After a successful write, takes the reserve again if it was given up, at most every 30 s
// (a disk that is still full fails the attempt quickly and harmlessly).
void SqliteDb::RetakeReserve() {
  if (options_.reserve_bytes == 0 || reserve_.held()) return;
  const int64_t now = clock_.MonotonicNs();
  int64_t due = reserve_retry_ns_.load();
  if (now < due || !reserve_retry_ns_.compare_exchange_strong(due, now + kReserveRetryNs)) return;
  if (reserve_.Take()) spdlog::info("event=reserve_taken bytes={}", reserve_.bytes());
}

void SqliteDb::WriterLoop() {
  std::vector<std::unique_ptr<WriteOp>> batch;
  while (true) {
    {
      MutexLock lock(queue_mu_);
      queue_cv_.Wait(lock, [&]() HIMM_REQUIRES(queue_mu_) { return !queue_.empty() || closed_; });
      if (queue_.empty()) return;  // closed and drained
      while (!queue_.empty() && batch.size() < options_.max_batch) {
        batch.push_back(std::move(queue_.front()));
        queue_.pop_front();
      }
    }
    CommitBatch(batch);
    batch.clear();
  }
}

// One transaction for the whole batch; each op in its own savepoint so that a failing op
// rolls back alone. Results are released only after COMMIT returned.
void SqliteDb::CommitBatch(std::vector<std::unique_ptr<WriteOp>>& batch) {
  Connection& c = *writer_conn_;
  std::vector<Status> results(batch.size());
  Status txn = c.Exec("BEGIN IMMEDIATE");
  if (txn.ok()) {
    for (size_t i = 0; i < batch.size(); ++i) {
      Status sp = c.Exec("SAVEPOINT op");
      if (!sp.ok()) {
        results[i] = sp;
        continue;
      }
      results[i] = batch[i]->apply(c);
      if (!results[i].ok() && sqlite3_get_autocommit(c.raw()) != 0) {
        // SQLite rolled the whole transaction back (a full disk, an I/O error): nothing of
        // this batch is stored, and the op's error is why.
        txn = results[i];
        break;
      }
      if (!results[i].ok()) (void)c.Exec("ROLLBACK TO op");
      (void)c.Exec("RELEASE op");
    }
    if (txn.ok()) txn = c.Exec("COMMIT");
    if (!txn.ok() && sqlite3_get_autocommit(c.raw()) == 0) (void)c.Exec("ROLLBACK");
  }
  if (txn.ok()) {
    MutexLock lock(observer_mu_);
    if (observer_) observer_(c);
  }
  for (size_t i = 0; i < batch.size(); ++i) {
    batch[i]->done.set_value(txn.ok() ? results[i] : txn.WithContext("commit failed"));
  }
}

void SqliteDb::ObserveCommits(std::function<void(Connection&)> observer) {
  MutexLock lock(observer_mu_);
  observer_ = std::move(observer);
}

size_t SqliteDb::queue_depth() const {
  MutexLock lock(queue_mu_);
  return queue_.size();
}

Status SqliteDb::Close() {
  {
    MutexLock lock(queue_mu_);
    if (closed_) return Status::Ok();
    closed_ = true;
  }
  queue_cv_.NotifyAll();
  if (writer_.joinable()) writer_.join();
  Status st = writer_conn_->Exec("PRAGMA wal_checkpoint(TRUNCATE)");
  {
    MutexLock lock(readers_mu_);
    readers_closed_ = true;
    idle_readers_.clear();
  }
  readers_cv_.NotifyAll();
  writer_conn_.reset();
  lock_.reset();
  return st;
}

}  // namespace himm::server
