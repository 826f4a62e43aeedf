#pragma once

// The store on one of its backends, for the suites that run on both: SQLite in a file of
// the test's own, or PostgreSQL on a server the test starts (tools/postgres_server.h).

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "himm/server/store.h"
#include "postgres.h"
#include "postgres_server.h"
#include "sqlite.h"
#include "test_util.h"

namespace himm::testing {

class StoreBackend {
 public:
  // "sqlite" or "postgresql"; a PostgreSQL server is started by Start.
  explicit StoreBackend(std::string name) : name_(std::move(name)) {}

  // Starts what the backend needs (a server for PostgreSQL, with amcheck for the integrity
  // check). Call with ASSERT_NO_FATAL_FAILURE.
  void Start() {
    if (name_ != "postgresql") return;
    auto server = PostgresServer::Start();
    ASSERT_TRUE(server.ok()) << server.status().ToString();
    postgres_ = std::move(server).value();
  }

  // Options for a store on this backend (SQLite: the file himm.db of the test's directory).
  server::StoreOptions Options() const {
    server::StoreOptions o;
    o.backend = name_;
    o.path = tmp_.file("himm.db");
    if (postgres_) o.postgresql = postgres_->conninfo();
    return o;
  }

  // A connection of the test's own to the store's database, beside the store's.
  std::unique_ptr<server::Connection> Connect() const {
    if (postgres_) {
      auto c = server::PgConnection::Open(postgres_->conninfo());
      EXPECT_TRUE(c.ok()) << c.status().ToString();
      return c.ok() ? std::move(c).value() : nullptr;
    }
    auto c = server::SqliteConnection::Open(tmp_.file("himm.db"), false, 1000, "FULL");
    EXPECT_TRUE(c.ok()) << c.status().ToString();
    return c.ok() ? std::move(c).value() : nullptr;
  }

  // The first column of the first row of `sql` on a connection of the test's own.
  int64_t Count(const std::string& sql) const {
    auto c = Connect();
    if (!c) return -1;
    auto st = c->Prepare(sql);
    EXPECT_TRUE(st.ok()) << st.status().ToString();
    if (!st.ok()) return -1;
    auto row = (*st)->Step();
    EXPECT_TRUE(row.ok() && *row) << sql;
    const int64_t n = row.ok() && *row ? (*st)->Int(0) : -1;
    (*st)->Reset();
    return n;
  }

  // Runs `sql` on a connection of the test's own.
  void Exec(const std::string& sql) const {
    auto c = Connect();
    ASSERT_TRUE(c);
    const Status st = c->Exec(sql);
    ASSERT_TRUE(st.ok()) << st.ToString();
  }

  const std::string& name() const { return name_; }
  PostgresServer& postgres() const { return *postgres_; }
  const TempDir& dir() const { return tmp_; }

 private:
  std::string name_;
  TempDir tmp_;
  std::unique_ptr<PostgresServer> postgres_;
};

// The backends a parameterised suite runs on, and its test names' suffixes.
inline auto StoreBackends() { return ::testing::Values("sqlite", "postgresql"); }
inline std::string StoreBackendName(const ::testing::TestParamInfo<std::string>& info) {
  return info.param;
}

}  // namespace himm::testing
