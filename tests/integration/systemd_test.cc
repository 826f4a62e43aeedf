// himmd under systemd (deploy/himmd.service, Type=notify): the notifications it sends on a
// real notify socket, and the unit file as systemd-analyze reads it.

#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <signal.h>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <optional>
#include <regex>
#include <string>

#include "../unit/test_util.h"
#include "harness.h"

namespace himm::testing {
namespace systemd_test {
namespace {

// The service manager's end of $NOTIFY_SOCKET: a datagram socket bound at `path`.
class NotifySocket {
 public:
  explicit NotifySocket(std::string path) : path_(std::move(path)) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path_.c_str(), sizeof addr.sun_path - 1);
    bound_ = fd_ >= 0 && path_.size() < sizeof addr.sun_path &&
             ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~NotifySocket() {
    if (fd_ >= 0) ::close(fd_);
    ::unlink(path_.c_str());
  }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  bool bound() const { return bound_; }
  const std::string& path() const { return path_; }

  // The next notification, or nullopt when none comes within `timeout_ms`.
  std::optional<std::string> Next(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return std::nullopt;
    char buf[4096];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    if (n < 0) return std::nullopt;
    return std::string(buf, static_cast<size_t>(n));
  }

  // The first notification starting with `prefix` within `timeout_ms`.
  std::optional<std::string> WaitFor(const std::string& prefix, int timeout_ms) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < until) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          until - std::chrono::steady_clock::now());
      auto m = Next(static_cast<int>(left.count()) + 1);
      if (m && m->rfind(prefix, 0) == 0) return m;
    }
    return std::nullopt;
  }

 private:
  std::string path_;
  int fd_ = -1;
  bool bound_ = false;
};

// READY=1 once the database is open and the DDS endpoints exist (a client is answered), a
// watchdog ping every half WATCHDOG_USEC while the service answers, STOPPING=1 on SIGTERM.
TEST(SystemdTest, HimmdSaysWhenItIsReadyPingsTheWatchdogAndSaysWhenItStops) {
  TempDir tmp;
  const wire::DdsOptions dds = IsolatedDds();
  NotifySocket manager(tmp.file("notify"));
  ASSERT_TRUE(manager.bound()) << manager.path();
  ::setenv("NOTIFY_SOCKET", manager.path().c_str(), 1);
  ::setenv("WATCHDOG_USEC", "400000", 1);
  ::unsetenv("WATCHDOG_PID");
  Himmd server(tmp.file("himm.db"), dds);
  server.Start();
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");

  const auto ready = manager.WaitFor("READY=1", 30000);
  ASSERT_TRUE(ready) << server.Log();
  EXPECT_NE(ready->find("STATUS=serving " + tmp.file("himm.db")), std::string::npos) << *ready;
  // Sent after the store opened and the endpoints were created: it has logged serving, and
  // a client is answered.
  EXPECT_NE(server.Log().find("event=serving"), std::string::npos) << server.Log();
  auto client = ConnectClient(dds);
  ASSERT_TRUE(client);
  EXPECT_TRUE(client->ServerStatus(false, {10000}).ok());

  int pings = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (pings < 5 && std::chrono::steady_clock::now() < until) {
    if (auto m = manager.Next(1000); m && *m == "WATCHDOG=1") ++pings;
  }
  EXPECT_EQ(pings, 5) << "watchdog pings every 200 ms expected\n" << server.Log();

  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  EXPECT_TRUE(manager.WaitFor("STOPPING=1", 1000)) << server.Log();
}

// The unit as installed (this build's paths; ExecStart pointed at the built himmd so that
// verify finds it) passes `systemd-analyze verify`, and its exposure under `systemd-analyze
// security` stays at "OK": at most 2.0 of 10 (--threshold counts tenths; 1.4 when written).
TEST(SystemdTest, TheUnitPassesSystemdAnalyzeVerifyAndSecurity) {
  TempDir tmp;
  const std::string unit =
      std::regex_replace(ReadTextFile(HIMM_UNIT_FILE), std::regex("ExecStart=\\S+/himmd"),
                         std::string("ExecStart=") + HIMMD_BIN);
  ASSERT_NE(unit.find("Type=notify"), std::string::npos);
  ASSERT_NE(unit.find(std::string("ExecStart=") + HIMMD_BIN), std::string::npos);
  const std::string path = tmp.file("himmd.service");
  std::ofstream(path) << unit;
  const ProcessResult verify = himm::Run("/usr/bin/systemd-analyze", {"verify", path});
  EXPECT_EQ(verify.exit_code, 0) << verify.out << verify.err;
  EXPECT_EQ(verify.err.find(path), std::string::npos) << "verify complained:\n" << verify.err;
  const ProcessResult security =
      himm::Run("/usr/bin/systemd-analyze", {"security", "--offline=true", "--threshold=20", path});
  EXPECT_EQ(security.exit_code, 0) << security.out << security.err;
  EXPECT_NE(security.out.find("Overall exposure level for himmd.service"), std::string::npos)
      << security.out;
}

}  // namespace
}  // namespace systemd_test
}  // namespace himm::testing
