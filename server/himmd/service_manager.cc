#include "service_manager.h"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <cstdint>

namespace himm::server {

ServiceManager::ServiceManager() {
  uint64_t usec = 0;
  // > 0 only when the watchdog is on and meant for this process (WATCHDOG_PID).
  if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0) {
    ping_interval_ = std::chrono::milliseconds(std::max<uint64_t>(1, usec / 2000));
  }
}

void ServiceManager::Notify(const std::string& state) {
  const int r = sd_notify(0, state.c_str());
  if (r < 0) spdlog::warn("event=notify_failed state=\"{}\" errno={}", state, -r);
}

void ServiceManager::Ready(const std::string& status) const { Notify("READY=1\nSTATUS=" + status); }

void ServiceManager::Ping() const { Notify("WATCHDOG=1"); }

void ServiceManager::Stopping(const std::string& status) const {
  Notify("STOPPING=1\nSTATUS=" + status);
}

}  // namespace himm::server
