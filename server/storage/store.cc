#include <spdlog/spdlog.h>

#include <sys/vfs.h>

#include <filesystem>
#include <optional>

#include "himm/common/durable_file.h"
#include "migrations.h"
#include "sql_stores.h"
#include "sqlite.h"
#include "text_repair.h"

namespace himm::server {

Result<std::unique_ptr<Store>> Store::Open(const StoreOptions& options, const Clock& clock) {
  HIMM_ASSIGN_OR_RETURN(std::unique_ptr<Database> db, Database::Open(options, clock));
  std::unique_ptr<Store> store(new Store(std::move(db)));
  HIMM_RETURN_IF_ERROR(static_cast<SqlVectors&>(store->vectors()).LoadSpaces());
  // Nothing writes before Open returns: the totals read here are current, and every commit
  // after refreshes them.
  Store* s = store.get();
  HIMM_RETURN_IF_ERROR(s->db_->Read([s](Connection& c) { return s->ReadTotals(c); }));
  s->db_->ObserveCommits([s](Connection& c) {
    if (Status st = s->ReadTotals(c); !st.ok()) {
      spdlog::warn("event=episode_totals_unread reason=\"{}\" (kept from the last commit)",
                   st.ToString());
    }
  });
  return store;
}

Status Store::ReadTotals(Connection& c) {
  // SQLite keeps one row; PostgreSQL one per writer slot (migrations.cc).
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("SELECT COALESCE(SUM(episodes), 0), COALESCE(SUM(open_episodes), "
                "0), COALESCE(SUM(observations), 0), COUNT(*) FROM episode_totals"));
  HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
  EpisodeTotals t;
  const bool has_rows = row && st->Int(3) > 0;
  if (row) {
    t = {static_cast<uint64_t>(st->Int(0)), static_cast<uint64_t>(st->Int(1)),
         static_cast<uint64_t>(st->Int(2))};
  }
  st->Reset();
  if (!has_rows && c.dialect() == Dialect::kSqlite) {
    return Status::DataLoss("episode_totals has no row");
  }
  MutexLock lock(totals_mu_);
  totals_ = t;
  return Status::Ok();
}

Store::Store(std::unique_ptr<Database> db)
    : db_(std::move(db)),
      episodes_(std::make_unique<SqlEpisodes>(*db_)),
      maps_(std::make_unique<SqlMaps>(*db_)),
      vectors_(std::make_unique<SqlVectors>(*db_)),
      rules_(std::make_unique<SqlRules>(*db_)) {}

Store::~Store() { (void)Close(); }

Result<StoreStats> Store::Stats() const {
  StoreStats s;
  s.write_queue_depth = static_cast<uint32_t>(db_->queue_depth());
  s.write_queue_capacity = static_cast<uint32_t>(db_->options().write_queue_capacity);
  s.schema_version = static_cast<uint32_t>(LatestSchemaVersion(db_->dialect()));
  s.database_bytes = db_->SizeBytes();
  MutexLock lock(totals_mu_);
  s.episodes = totals_.episodes;
  s.open_episodes = totals_.open_episodes;
  s.observations = totals_.observations;
  return s;
}

namespace {

// bt_index_check on every B-tree index of the current schema. Without amcheck (CREATE
// EXTENSION amcheck, from postgresql-contrib) the indexes go unchecked, and the answer says
// so instead of "ok".
Result<std::string> CheckPostgresIndexes(Connection& c) {
  HIMM_ASSIGN_OR_RETURN(Statement * has,
                        c.Prepare("SELECT COUNT(*) FROM pg_extension WHERE extname = 'amcheck'"));
  HIMM_ASSIGN_OR_RETURN(bool row, has->Step());
  const bool amcheck = row && has->Int(0) > 0;
  has->Reset();
  if (!amcheck) return std::string("indexes unchecked (CREATE EXTENSION amcheck to check them)");
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("SELECT i.indexrelid::regclass::text FROM pg_index i "
                "JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am a ON a.oid = c.relam "
                "WHERE a.amname = 'btree' AND c.relnamespace = current_schema()::regnamespace "
                "ORDER BY 1"));
  std::vector<std::string> indexes;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool more, st->Step());
    if (!more) break;
    indexes.push_back(st->Text(0));
  }
  st->Reset();
  std::string out;
  for (const std::string& index : indexes) {
    HIMM_ASSIGN_OR_RETURN(Statement * check, c.Prepare("SELECT bt_index_check(?::regclass, true)"));
    check->Bind(1, index);
    if (Status checked = check->Run(); !checked.ok()) {
      if (!out.empty()) out += "; ";
      out += index + ": " + checked.message();
    }
  }
  return out.empty() ? "ok" : out;
}

// SQLite's PRAGMA integrity_check on `c`, or PostgreSQL's amcheck over every index of the
// store's tables when the extension is installed: "ok" or the problems found (the first 20).
Result<std::string> RunIntegrityCheck(Connection& c) {
  if (c.dialect() == Dialect::kPostgres) return CheckPostgresIndexes(c);
  HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare("PRAGMA integrity_check(20)"));
  std::string out;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) break;
    if (!out.empty()) out += "; ";
    out += st->Text(0);
  }
  st->Reset();
  return out;
}

}  // namespace

Result<std::string> Store::IntegrityCheck() const {
  return db_->Read([](Connection& c) -> Result<std::string> {
    HIMM_ASSIGN_OR_RETURN(std::string pages, RunIntegrityCheck(c));
    HIMM_ASSIGN_OR_RETURN(std::string text, CheckStoredText(c));
    if (text == "ok") return pages;
    return pages == "ok" ? text : pages + "; " + text;
  });
}

namespace {

// The kind of kernel filesystem `dir` is on when it holds no real files (/proc, /sys, ...).
std::optional<std::string> PseudoFilesystem(const std::filesystem::path& dir) {
  struct statfs fs {};
  if (::statfs(dir.c_str(), &fs) != 0) return std::nullopt;
  static constexpr std::pair<long, const char*> kPseudo[] = {
      {0x9fa0, "procfs"},
      {0x62656572, "sysfs"},
      {0x1cd1, "devpts"},
      {0x64626720, "debugfs"},
      {0x74726163, "tracefs"},
      {0x73636673, "securityfs"},
      {0x27e0eb, "cgroupfs"},
      {0x63677270, "cgroup2fs"},
      {0x6165676c, "pstore"},
      {0x62656570, "configfs"},
      {static_cast<long>(0xcafe4a11), "bpffs"},
      {0x42494e4d, "binfmt_misc"},
      {0x50495045, "pipefs"},
      {0x534f434b, "sockfs"},
  };
  for (const auto& [magic, name] : kPseudo) {
    if (static_cast<long>(fs.f_type) == magic) return std::string(name) + " (" + dir.string() + ")";
  }
  return std::nullopt;
}

// The path checks of Store::Backup.
Status CheckBackupPath(const std::filesystem::path& target, const std::string& live) {
  namespace fs = std::filesystem;
  const std::string path = target.string();
  if (!target.is_absolute()) {
    return Status::InvalidArgument("backup path '" + path +
                                   "' is not absolute (it is a path on himmd's host)");
  }
  if (target.extension() != ".db") {
    return Status::InvalidArgument("backup path '" + path + "' does not end in .db");
  }
  std::error_code ec;
  if (fs::weakly_canonical(target, ec) == fs::weakly_canonical(live, ec)) {
    return Status::InvalidArgument("backup path '" + path + "' is the live database");
  }
  // symlink_status: a dangling link exists too, and a backup would replace it.
  if (fs::exists(fs::symlink_status(target, ec))) {
    return Status::AlreadyExists(
        "backup path " + path +
        (fs::is_symlink(fs::symlink_status(target, ec)) ? " is a symbolic link" : " exists") +
        "; a backup never replaces a file (pick a new name)");
  }
  if (!fs::is_directory(target.parent_path(), ec)) {
    return Status::NotFound("directory " + target.parent_path().string() +
                            " does not exist on himmd's host");
  }
  if (const auto pseudo = PseudoFilesystem(target.parent_path())) {
    return Status::FailedPrecondition("backup path " + path + " is on " + *pseudo +
                                      ", which holds no files; pick a directory on a disk");
  }
  return Status::Ok();
}

// The copy's integrity_check and counts, from a connection of its own; then the copy is made
// one self-contained file (journal_mode DELETE: no -wal beside it).
Status CheckBackup(const std::string& partial, int busy_timeout_ms, BackupResult& r) {
  HIMM_ASSIGN_OR_RETURN(auto copy, SqliteConnection::Open(partial, false, busy_timeout_ms, "full"));
  HIMM_ASSIGN_OR_RETURN(r.integrity, RunIntegrityCheck(*copy));
  if (r.integrity != "ok") return Status::DataLoss("the backup failed its check: " + r.integrity);
  HIMM_ASSIGN_OR_RETURN(Statement * count,
                        copy->Prepare("SELECT COUNT(*), COALESCE(SUM(observation_count), 0) "
                                      "FROM episodes"));
  HIMM_ASSIGN_OR_RETURN(bool row, count->Step());
  if (row) {
    r.episodes = static_cast<uint64_t>(count->Int(0));
    r.observations = static_cast<uint64_t>(count->Int(1));
  }
  count->Reset();
  return copy->Exec("PRAGMA journal_mode = DELETE");
}

}  // namespace

Result<BackupResult> Store::Backup(const std::string& path) const {
  namespace fs = std::filesystem;
  const StoreOptions& o = db_->options();
  if (db_->dialect() != Dialect::kSqlite) {
    return Status::FailedPrecondition(
        "an online backup copies an SQLite store; a PostgreSQL store is backed up with "
        "pg_dump or the server's own base backups (docs/scale-out.md)");
  }
  HIMM_RETURN_IF_ERROR(CheckBackupPath(fs::path(path), o.path));
  const std::string partial = path + ".partial";
  std::error_code ec;
  auto remove_partial = [&] {
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) fs::remove(partial + suffix, ec);
  };
  remove_partial();
  const int64_t t0 = db_->clock().MonotonicNs();
  // One backup step over every page from a reader: one read transaction, so the copy is the
  // database as of one commit, while the writer goes on (WAL).
  Status copied = db_->Read([&](Connection& source) -> Status {
    sqlite3* dest = nullptr;
    int rc = sqlite3_open_v2(partial.c_str(), &dest, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                             nullptr);
    if (rc == SQLITE_OK) {
      sqlite3_backup* backup =
          sqlite3_backup_init(dest, "main", static_cast<SqliteConnection&>(source).raw(), "main");
      if (backup == nullptr) {
        rc = sqlite3_errcode(dest);
      } else {
        rc = sqlite3_backup_step(backup, -1);
        sqlite3_backup_finish(backup);
      }
    }
    const std::string why = dest != nullptr ? sqlite3_errmsg(dest) : "out of memory";
    sqlite3_close(dest);
    // Nothing here is a retry's to mend: a path that cannot be opened or a full disk stays so.
    if (rc == SQLITE_DONE) return Status::Ok();
    const std::string msg = "backup to " + partial + " failed: " + why;
    if ((rc & 0xff) == SQLITE_FULL) return Status::ResourceExhausted(msg);
    if ((rc & 0xff) == SQLITE_BUSY || (rc & 0xff) == SQLITE_LOCKED) return Status::Unavailable(msg);
    return Status::FailedPrecondition(msg);
    return Status::Ok();
  });
  BackupResult r;
  r.path = path;
  if (copied.ok()) copied = CheckBackup(partial, o.busy_timeout_ms, r);
  if (copied.ok()) copied = FsyncPath(partial, false);
  if (copied.ok()) {
    fs::rename(partial, path, ec);
    if (ec) copied = Status::FailedPrecondition("cannot rename " + partial + ": " + ec.message());
  }
  if (copied.ok()) copied = FsyncPath(fs::path(path).parent_path().string(), true);
  if (!copied.ok()) {
    remove_partial();
    return copied;
  }
  r.bytes = fs::file_size(path, ec);
  r.seconds = static_cast<double>(db_->clock().MonotonicNs() - t0) * 1e-9;
  return r;
}

Status Store::Close() { return db_->Close(); }

}  // namespace himm::server
