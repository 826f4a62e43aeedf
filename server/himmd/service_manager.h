#pragma once

// himmd under a service manager (systemd, Type=notify; deploy/himmd.service): it says when it
// is ready — the database open, the DDS endpoints created — pings the watchdog while it
// still answers, and says when it stops. Every call is a no-op outside systemd (no
// $NOTIFY_SOCKET), so himmd runs the same in a shell.

#include <chrono>
#include <optional>
#include <string>

namespace himm::server {

class ServiceManager {
 public:
  // Reads $NOTIFY_SOCKET and the watchdog's $WATCHDOG_USEC / $WATCHDOG_PID.
  ServiceManager();

  // READY=1 with a STATUS line for `systemctl status`.
  void Ready(const std::string& status) const;
  // WATCHDOG=1: the service answered just now.
  void Ping() const;
  // STOPPING=1 with a STATUS line.
  void Stopping(const std::string& status) const;

  // How often to ping: half the watchdog's timeout; nullopt when no watchdog is set.
  std::optional<std::chrono::milliseconds> ping_interval() const { return ping_interval_; }

 private:
  static void Notify(const std::string& state);

  std::optional<std::chrono::milliseconds> ping_interval_;
};

}  // namespace himm::server
