#include <filesystem>

#include "migrations.h"
#include "sqlite_stores.h"

namespace himm::server {

Result<std::unique_ptr<Store>> Store::Open(const StoreOptions& options, const Clock& clock) {
  HIMM_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDb> db, SqliteDb::Open(options, clock));
  std::unique_ptr<Store> store(new Store(std::move(db)));
  HIMM_RETURN_IF_ERROR(static_cast<SqliteVectors&>(store->vectors()).LoadSpaces());
  return store;
}

Store::Store(std::unique_ptr<SqliteDb> db)
    : db_(std::move(db)),
      episodes_(std::make_unique<SqliteEpisodes>(*db_)),
      maps_(std::make_unique<SqliteMaps>(*db_)),
      vectors_(std::make_unique<SqliteVectors>(*db_)),
      rules_(std::make_unique<SqliteRules>(*db_)) {}

Store::~Store() { (void)Close(); }

Result<StoreStats> Store::Stats() const {
  StoreStats s;
  s.write_queue_depth = static_cast<uint32_t>(db_->queue_depth());
  s.write_queue_capacity = static_cast<uint32_t>(db_->options().write_queue_capacity);
  s.schema_version = static_cast<uint32_t>(LatestSchemaVersion());
  std::error_code ec;
  for (const char* suffix : {"", "-wal"}) {
    const auto n = std::filesystem::file_size(db_->options().path + suffix, ec);
    if (!ec) s.database_bytes += n;
  }
  HIMM_RETURN_IF_ERROR(db_->Read([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare("SELECT COUNT(*), COALESCE(SUM(end_ns = 0), 0), "
                                    "COALESCE(SUM(observation_count), 0) FROM episodes"));
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (row) {
      s.episodes = static_cast<uint64_t>(st->Int(0));
      s.open_episodes = static_cast<uint64_t>(st->Int(1));
      s.observations = static_cast<uint64_t>(st->Int(2));
    }
    st->Reset();
    return Status::Ok();
  }));
  return s;
}

Result<std::string> Store::IntegrityCheck() const {
  return db_->Read([&](Connection& c) -> Result<std::string> {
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
  });
}

Status Store::Close() { return db_->Close(); }

}  // namespace himm::server
