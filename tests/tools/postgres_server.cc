#include "postgres_server.h"

#include <libpq-fe.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

namespace himm::testing {
namespace fs = std::filesystem;
namespace {

// The user PostgreSQL runs as when the test is root.
constexpr uid_t kNobody = 65534;
constexpr gid_t kNogroup = 65534;

Result<std::string> FindBindir() {
  if (const char* env = std::getenv("HIMM_PG_BINDIR"); env != nullptr && *env != '\0') {
    if (fs::exists(fs::path(env) / "initdb")) return std::string(env);
    return Status::NotFound(std::string("HIMM_PG_BINDIR=") + env + " holds no initdb");
  }
  std::string best;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator("/usr/lib/postgresql", ec)) {
    const fs::path bin = entry.path() / "bin";
    if (fs::exists(bin / "initdb") && bin.string() > best) best = bin.string();
  }
  if (best.empty()) {
    return Status::NotFound(
        "no PostgreSQL server under /usr/lib/postgresql (deploy/install-deps.sh installs "
        "postgresql-15)");
  }
  return best;
}

int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof addr;
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    port = ntohs(addr.sin_port);
  }
  ::close(fd);
  return port;
}

bool Root() { return ::geteuid() == 0; }

// `program args`, as the unprivileged user when we are root.
std::pair<std::string, std::vector<std::string>> AsServerUser(const std::string& program,
                                                              std::vector<std::string> args) {
  if (!Root()) return {program, std::move(args)};
  return Wrapped({"/usr/bin/setpriv", "--reuid=" + std::to_string(kNobody),
                  "--regid=" + std::to_string(kNogroup), "--clear-groups", "--"},
                 program, std::move(args));
}

}  // namespace

Result<std::unique_ptr<PostgresServer>> PostgresServer::Start(const Options& options) {
  std::unique_ptr<PostgresServer> s(new PostgresServer());
  s->options_ = options;
  HIMM_ASSIGN_OR_RETURN(s->bindir_, FindBindir());
  char tmpl[] = "/tmp/himm-pg-XXXXXX";
  if (::mkdtemp(tmpl) == nullptr) return Status::Internal("mkdtemp failed");
  s->dir_ = tmpl;
  s->data_ = s->dir_ + "/data";
  s->log_ = s->dir_ + "/server.log";
  if (Root() && ::chown(s->dir_.c_str(), kNobody, kNogroup) != 0) {
    return Status::Internal("cannot hand " + s->dir_ + " to the server's user");
  }
  s->port_ = FreePort();
  auto [program, args] = AsServerUser(
      s->bindir_ + "/initdb",
      {"-D", s->data_, "-U", "himm", "--auth=trust", "-E", "UTF8", "--locale=C", "--no-sync"});
  const ProcessResult init = Run(program, args, 60'000);
  if (init.exit_code != 0) {
    return Status::Internal("initdb failed (" + std::to_string(init.exit_code) +
                            "): " + TailLines(init.err, 10));
  }
  HIMM_RETURN_IF_ERROR(s->Launch());
  for (const std::string& extension : options.extensions) {
    HIMM_RETURN_IF_ERROR(s->Query("CREATE EXTENSION " + extension).status());
  }
  return s;
}

Status PostgresServer::Launch() {
  std::vector<std::string> args = {
      "-D", data_,
      "-p", std::to_string(port_),
      "-k", dir_,
      "-c", std::string("listen_addresses=") + (options_.tcp ? "127.0.0.1" : ""),
      "-c", "max_connections=40",
      "-c", "shared_buffers=16MB"};
  for (const std::string& s : options_.settings) {
    args.push_back("-c");
    args.push_back(s);
  }
  auto [program, full] = AsServerUser(bindir_ + "/postgres", args);
  if (!postmaster_.Start(program, full, log_, log_, true)) {
    return Status::Internal("cannot start " + program);
  }
  const std::string info = conninfo();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < deadline) {
    if (PQping(info.c_str()) == PQPING_OK) return Status::Ok();
    if (postmaster_.WaitFor(0).has_value()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return Status::Unavailable("PostgreSQL did not come up: " + TailLines(ReadTextFile(log_), 10));
}

PostgresServer::~PostgresServer() {
  if (postmaster_.running()) postmaster_.Stop(SIGQUIT);  // immediate shutdown
  std::error_code ec;
  if (!dir_.empty()) fs::remove_all(dir_, ec);
}

std::string PostgresServer::conninfo(const std::string& dbname) const {
  return "host=" + dir_ + " port=" + std::to_string(port_) + " user=himm dbname=" + dbname;
}

Result<std::string> PostgresServer::Query(const std::string& sql, const std::string& dbname) const {
  PGconn* conn = PQconnectdb(conninfo(dbname).c_str());
  if (PQstatus(conn) != CONNECTION_OK) {
    std::string msg = PQerrorMessage(conn);
    PQfinish(conn);
    return Status::Unavailable("cannot connect: " + msg);
  }
  PGresult* r = PQexec(conn, sql.c_str());
  const ExecStatusType st = PQresultStatus(r);
  Result<std::string> out = std::string();
  if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) {
    out = Status::Internal(std::string(PQresultErrorMessage(r)));
  } else if (PQntuples(r) > 0 && PQnfields(r) > 0) {
    out = std::string(PQgetvalue(r, 0, 0));
  }
  PQclear(r);
  PQfinish(conn);
  return out;
}

void PostgresServer::Kill() {
  if (postmaster_.running()) postmaster_.Stop(SIGKILL);
  // Its backends notice the postmaster is gone and exit; a new one refuses to start while
  // they hold the shared memory, which Restart waits out.
}

Status PostgresServer::Restart() {
  if (postmaster_.running()) return Status::FailedPrecondition("the server is running");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  Status st = Launch();
  while (!st.ok() && std::chrono::steady_clock::now() < deadline) {
    if (postmaster_.running()) postmaster_.Stop(SIGQUIT);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    st = Launch();
  }
  return st;
}

}  // namespace himm::testing
