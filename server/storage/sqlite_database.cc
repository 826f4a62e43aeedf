// The SQLite backend: a database file in WAL mode beside its lock file and disk reserve.

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>

#include "database.h"
#include "migrations.h"
#include "space_reserve.h"
#include "sqlite.h"

namespace himm::server {
namespace {

std::string SyncPragma(std::string_view level) { return level == "normal" ? "NORMAL" : "FULL"; }

// How long after giving up the reserve the store first tries to take it again.
constexpr int64_t kReserveRetryNs = 30'000'000'000;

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
  LockFile(const LockFile&) = delete;
  LockFile& operator=(const LockFile&) = delete;

 private:
  explicit LockFile(int fd) : fd_(fd) {}
  int fd_;
};

class SqliteDatabase final : public Database {
 public:
  SqliteDatabase(const StoreOptions& options, const Clock& clock, std::unique_ptr<LockFile> lock)
      : Database(options, clock, Dialect::kSqlite),
        lock_(std::move(lock)),
        reserve_(options.path + ".reserve", options.reserve_bytes, options.vfs) {}
  ~SqliteDatabase() override { (void)Close(); }

  Status Begin(std::unique_ptr<Connection> writer) {
    if (options().reserve_bytes > 0 && !reserve_.Take()) {
      spdlog::warn(
          "event=reserve_unavailable path={}.reserve bytes={} (disk full?); deletes "
          "may fail while the disk is full",
          options().path, options().reserve_bytes);
    }
    return Start(std::move(writer));
  }

  uint64_t SizeBytes() const override {
    uint64_t bytes = 0;
    std::error_code ec;
    for (const char* suffix : {"", "-wal"}) {
      const auto n = std::filesystem::file_size(options().path + suffix, ec);
      if (!ec) bytes += n;
    }
    return bytes;
  }

  static Result<std::unique_ptr<Connection>> ConnectTo(const StoreOptions& o) {
    HIMM_ASSIGN_OR_RETURN(auto conn, SqliteConnection::Open(o.path, false, o.busy_timeout_ms,
                                                            SyncPragma(o.synchronous), o.vfs));
    return std::unique_ptr<Connection>(std::move(conn));
  }

 protected:
  Result<std::unique_ptr<Connection>> Connect(bool writer) const override {
    HIMM_ASSIGN_OR_RETURN(auto conn, ConnectTo(options()));
    if (!writer) HIMM_RETURN_IF_ERROR(conn->Exec("PRAGMA query_only = ON"));
    return conn;
  }
  std::string_view BeginSql() const override { return "BEGIN IMMEDIATE"; }

  // The disk is full: give up the reserve so that this write, which wins space back, can
  // write its transaction.
  bool FreeSpace(const Status& st) override {
    if (!reserve_.Release()) return false;
    spdlog::warn("event=reserve_released bytes={} reason=\"{}\"", reserve_.bytes(), st.message());
    reserve_retry_ns_ = clock().MonotonicNs() + kReserveRetryNs;
    return true;
  }

  // After a successful write, takes the reserve again if it was given up, at most every 30 s
  // (a disk that is still full fails the attempt quickly and harmlessly).
  void RetakeSpace() override {
    if (options().reserve_bytes == 0 || reserve_.held()) return;
    const int64_t now = clock().MonotonicNs();
    int64_t due = reserve_retry_ns_.load();
    if (now < due || !reserve_retry_ns_.compare_exchange_strong(due, now + kReserveRetryNs)) {
      return;
    }
    if (reserve_.Take()) spdlog::info("event=reserve_taken bytes={}", reserve_.bytes());
  }

  Status Finish(Connection& writer) override {
    Status st = writer.Exec("PRAGMA wal_checkpoint(TRUNCATE)");
    return st;
  }

 private:
  std::unique_ptr<LockFile> lock_;
  SpaceReserve reserve_;
  std::atomic<int64_t> reserve_retry_ns_{0};  // when RetakeSpace may try next
};

}  // namespace

Result<std::unique_ptr<Database>> OpenSqliteDatabase(const StoreOptions& options,
                                                     const Clock& clock) {
  if (options.synchronous != "full" && options.synchronous != "normal") {
    return Status::InvalidArgument("store.synchronous must be 'full' or 'normal', not '" +
                                   options.synchronous + "'");
  }
  std::error_code ec;
  const std::filesystem::path parent = std::filesystem::path(options.path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  HIMM_ASSIGN_OR_RETURN(auto lock, LockFile::Acquire(options.path));
  HIMM_ASSIGN_OR_RETURN(auto writer,
                        SqliteConnection::Open(options.path, true, options.busy_timeout_ms,
                                               SyncPragma(options.synchronous), options.vfs));
  HIMM_RETURN_IF_ERROR(writer->Exec("PRAGMA journal_mode = WAL"));
  HIMM_RETURN_IF_ERROR(Migrate(*writer));
  auto db = std::make_unique<SqliteDatabase>(options, clock, std::move(lock));
  HIMM_RETURN_IF_ERROR(db->Begin(std::move(writer)));
  return std::unique_ptr<Database>(std::move(db));
}

}  // namespace himm::server
