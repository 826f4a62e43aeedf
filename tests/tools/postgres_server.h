#pragma once

// A PostgreSQL server of a test's own: `initdb` in a fresh directory under /tmp, `postgres`
// started on a Unix socket in that directory (and, when asked, on a free port of 127.0.0.1),
// run as an unprivileged user when the test runs as root (PostgreSQL refuses root), stopped
// and removed when the object goes. The binaries are PostgreSQL 15's from
// /usr/lib/postgresql/<version>/bin (deploy/install-deps.sh installs them), or those of
// $HIMM_PG_BINDIR.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "himm/common/child_process.h"
#include "himm/common/status.h"

namespace himm::testing {

class PostgresServer {
 public:
  struct Options {
    bool tcp = false;                   // also listen on 127.0.0.1:port()
    std::vector<std::string> settings;  // more "name=value" server settings
    // Extensions created in database "postgres" once it runs (amcheck, for the store's
    // integrity check).
    std::vector<std::string> extensions = {"amcheck"};
  };
  // initdb (UTF8, locale C, trust authentication, superuser "himm") and start; waits until
  // the server accepts connections.
  static Result<std::unique_ptr<PostgresServer>> Start(const Options& options);
  static Result<std::unique_ptr<PostgresServer>> Start() { return Start(Options{}); }
  ~PostgresServer();
  PostgresServer(const PostgresServer&) = delete;
  PostgresServer& operator=(const PostgresServer&) = delete;

  // A libpq connection string for database `dbname` over the Unix socket.
  std::string conninfo(const std::string& dbname = "postgres") const;
  // Runs SQL as the superuser on `dbname`; the first row's first column, if any.
  Result<std::string> Query(const std::string& sql, const std::string& dbname = "postgres") const;
  // Kills the server (SIGKILL to the postmaster: no shutdown, as a crash) and waits for it.
  void Kill();
  // Starts it again on the same directory and port.
  Status Restart();

  int port() const { return port_; }
  const std::string& dir() const { return dir_; }
  const std::string& log_path() const { return log_; }

 private:
  PostgresServer() = default;
  Status Launch();

  std::string bindir_, dir_, data_, log_;
  int port_ = 0;
  Options options_;
  ChildProcess postmaster_;
};

}  // namespace himm::testing
