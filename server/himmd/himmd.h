#pragma once

// The himmd process as a lifecycle, the way Nav2's servers are lifecycle nodes:
//   Configure  the configuration from the defaults, the ROS_* environment, the file and the
//              flags (or --help, --version, --print-config, which end the process);
//   Activate   the log, the store and its background work, the DDS endpoints, READY=1;
//   Run        serves until SIGINT or SIGTERM, pinging the systemd watchdog while the
//              service answers;
//   Shutdown   stops taking requests, drains the queued ones, closes DDS and the store.
// main() calls the four in turn. Not thread-safe: main's object.

#include <signal.h>

#include <memory>
#include <optional>

#include "himm/common/status.h"
#include "himm/server/config.h"
#include "himm/server/core.h"
#include "himm/server/dds_server.h"
#include "himm/server/worker_pool.h"
#include "service_manager.h"

namespace himm::server {

class Himmd {
 public:
  Himmd();
  ~Himmd();

  // Parses the command line and builds the configuration. Returns the process's exit code
  // when it ends here (0 after --help, --version or --print-config; 2 for a bad command line
  // or configuration), nullopt to go on.
  std::optional<int> Configure(int argc, char** argv);
  // Starts everything; an error has been logged (`event=start_failed`) when it fails.
  Status Activate();
  // Serves until SIGINT or SIGTERM; returns the signal.
  int Run();
  // Drains and closes; the process's exit code (1 when the store did not close cleanly).
  int Shutdown(int signal);

 private:
  ServerConfig config_;
  ConfigSources sources_;
  sigset_t signals_{};
  std::unique_ptr<Core> core_;
  std::unique_ptr<WorkerPool> pool_;
  std::unique_ptr<DdsServer> dds_;
  ServiceManager manager_;
};

}  // namespace himm::server
