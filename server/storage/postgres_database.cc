// The PostgreSQL backend: a database several himmd may share, reached through a libpq
// connection string (several hosts and target_session_attrs=read-write find the primary
// after a fail-over; a lost connection is opened anew before its next use).

#include <spdlog/spdlog.h>

#include <random>

#include "database.h"
#include "migrations.h"
#include "postgres.h"

namespace himm::server {
namespace {

// How often the database's size is measured after a commit.
constexpr int64_t kSizeEveryNs = 5'000'000'000;
// Rows of episode_totals the writers spread over (migrations.cc).
constexpr int kTotalsSlots = 64;

class PostgresDatabase final : public Database {
 public:
  PostgresDatabase(const StoreOptions& options, const Clock& clock)
      : Database(options, clock, Dialect::kPostgres) {}
  ~PostgresDatabase() override { (void)Close(); }

  Status Begin(std::unique_ptr<Connection> writer) { return Start(std::move(writer)); }

  uint64_t SizeBytes() const override { return size_bytes_.load(); }

  static Result<std::unique_ptr<Connection>> ConnectTo(const StoreOptions& o, bool writer) {
    HIMM_ASSIGN_OR_RETURN(auto conn, PgConnection::Open(o.postgresql));
    if (writer) {
      // Each writer connection counts its episodes in a row of its own (migrations.cc).
      thread_local std::mt19937 rng{std::random_device{}()};
      const int slot = std::uniform_int_distribution<int>(1, kTotalsSlots)(rng);
      HIMM_RETURN_IF_ERROR(conn->Exec("SET himm.totals_slot = " + std::to_string(slot)));
    } else {
      HIMM_RETURN_IF_ERROR(conn->Exec("SET default_transaction_read_only = on"));
    }
    return std::unique_ptr<Connection>(std::move(conn));
  }

 protected:
  Result<std::unique_ptr<Connection>> Connect(bool writer) const override {
    Result<std::unique_ptr<Connection>> conn = ConnectTo(options(), writer);
    if (conn.ok())
      spdlog::debug("event=postgresql_connected role={}", writer ? "writer" : "reader");
    return conn;
  }

  void Committed(Connection& c) override {
    const int64_t now = clock().MonotonicNs();
    if (now < next_size_ns_) return;
    next_size_ns_ = now + kSizeEveryNs;
    Result<Statement*> st = c.Prepare("SELECT pg_database_size(current_database())");
    if (!st.ok()) return;
    Result<bool> row = (*st)->Step();
    if (row.ok() && *row) size_bytes_ = static_cast<uint64_t>((*st)->Int(0));
    (*st)->Reset();
  }

 private:
  std::atomic<uint64_t> size_bytes_{0};
  int64_t next_size_ns_ = 0;  // the writer thread's
};

// The database's encoding: the store keeps text as UTF-8 and relies on the server refusing
// anything else.
Status CheckEncoding(Connection& c) {
  HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare("SELECT current_setting('server_encoding')"));
  HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
  const std::string encoding = row ? st->Text(0) : "";
  st->Reset();
  if (encoding != "UTF8") {
    return Status::FailedPrecondition("the PostgreSQL database has encoding '" + encoding +
                                      "'; himm needs UTF8 (CREATE DATABASE ... ENCODING 'UTF8')");
  }
  return Status::Ok();
}

// The connection string parses and holds no password: himmd's configuration is printed and
// read by operators, a password belongs in a passfile only himmd's user can read (or a
// client certificate replaces it).
Status CheckConninfo(const std::string& conninfo) {
  char* error = nullptr;
  PQconninfoOption* options = PQconninfoParse(conninfo.c_str(), &error);
  if (options == nullptr) {
    std::string why = error != nullptr ? error : "out of memory";
    PQfreemem(error);
    while (!why.empty() && why.back() == '\n') why.pop_back();
    return Status::InvalidArgument("store.postgresql is no libpq connection string: " + why);
  }
  bool password = false;
  for (const PQconninfoOption* o = options; o->keyword != nullptr; ++o) {
    if (std::string_view(o->keyword) == "password" && o->val != nullptr && *o->val != '\0') {
      password = true;
    }
  }
  PQconninfoFree(options);
  if (password) {
    return Status::InvalidArgument(
        "store.postgresql holds a password; put it in a passfile readable by himmd's user "
        "alone (passfile=/etc/himm/pgpass) or use a client certificate (docs/scale-out.md)");
  }
  return Status::Ok();
}

}  // namespace

Result<std::unique_ptr<Database>> OpenPostgresDatabase(const StoreOptions& options,
                                                       const Clock& clock) {
  HIMM_RETURN_IF_ERROR(CheckConninfo(options.postgresql));
  HIMM_ASSIGN_OR_RETURN(auto writer, PostgresDatabase::ConnectTo(options, true));
  HIMM_RETURN_IF_ERROR(CheckEncoding(*writer));
  HIMM_RETURN_IF_ERROR(Migrate(*writer));
  auto db = std::make_unique<PostgresDatabase>(options, clock);
  HIMM_RETURN_IF_ERROR(db->Begin(std::move(writer)));
  return std::unique_ptr<Database>(std::move(db));
}

}  // namespace himm::server
