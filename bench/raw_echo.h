#pragma once

// The raw Fast DDS round trip that himm's calls are measured against (himm-bench-link,
// himm-bench-service): a requester and an echo server with the same participant set-up
// (wire::CreateParticipant, so the same transport and link tuning) and the same service QoS
// (reliable, volatile, keep-last 64) as himm's endpoints, and nothing of himm in between: no
// content filter, worker pool, codec or store. Replies are written from the echo server's
// listener thread.

#include <cstddef>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "bench_util.h"
#include "himm/common/child_process.h"
#include "himm/common/status.h"
#include "himm/wire/dds_options.h"

namespace himm::bench {

class EchoServer {
 public:
  static Result<std::unique_ptr<EchoServer>> Start(const wire::DdsOptions& dds);
  ~EchoServer();
  EchoServer(const EchoServer&) = delete;
  EchoServer& operator=(const EchoServer&) = delete;

  struct Impl;

 private:
  explicit EchoServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

class EchoClient {
 public:
  // Joins `dds` and waits up to `timeout_ms` until an echo server answers.
  static Result<std::unique_ptr<EchoClient>> Connect(const wire::DdsOptions& dds, int timeout_ms);
  ~EchoClient();
  EchoClient(const EchoClient&) = delete;
  EchoClient& operator=(const EchoClient&) = delete;

  // `calls` round trips one at a time: requests of `request_bytes` of payload answered with
  // `reply_bytes`. DEADLINE_EXCEEDED when a reply takes over `timeout_ms`.
  Result<Latency> RoundTrips(int calls, size_t request_bytes, size_t reply_bytes,
                             int timeout_ms = 60000);
  // The same, each round trip's time (microseconds) appended to `us`.
  Status RoundTripsInto(int calls, size_t request_bytes, size_t reply_bytes,
                        std::vector<double>& us, int timeout_ms = 60000);
  // `samples` requests of `request_bytes`, up to `window` unanswered at a time, each answered
  // with an empty payload: the rate, samples/s.
  Result<double> Stream(int samples, size_t request_bytes, size_t window, int timeout_ms = 60000);

  struct Impl;

 private:
  explicit EchoClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The echo server as a process of its own: a bench program starts itself again with hidden
// options (AddEchoServerOptions) and that process serves until SIGTERM (RunEchoServer).
struct EchoServerArgs {
  bool serve = false;
  int domain = 0;
  std::string partition;
};
void AddEchoServerOptions(CLI::App& app, EchoServerArgs& args);
// Serves the echo on `dds` until SIGTERM or SIGINT; the process's exit code.
int ServeEchoUntilSignalled(const wire::DdsOptions& dds);
// The same on `args`' domain and partition, loopback only.
int RunEchoServer(const EchoServerArgs& args);

// An echo server started as `self` (a program that handles AddEchoServerOptions) on `dds`,
// its output to `log`, and a client connected to it; the server is stopped on destruction,
// after the client has left.
class EchoInChild {
 public:
  static Result<std::unique_ptr<EchoInChild>> Start(const std::string& self, const std::string& log,
                                                    const wire::DdsOptions& dds);
  ~EchoInChild();
  EchoClient& client() { return *client_; }

 private:
  EchoInChild() = default;
  ChildProcess process_;
  std::unique_ptr<EchoClient> client_;
};

// `calls` round trips of `sizes` (request, reply payload bytes) against an EchoInChild, after
// as many for warm-up.
Result<Latency> RawEchoInChild(const std::string& self, const std::string& log,
                               const wire::DdsOptions& dds, int calls,
                               std::pair<size_t, size_t> sizes);

}  // namespace himm::bench
