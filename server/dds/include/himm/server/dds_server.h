#pragma once

// The DDS edge of himmd: one request reader and one reply writer per service, with ROS 2
// topic and type names. Requests are converted to domain types, run on the worker pool and
// answered with the request's ids, its RTPS sample identity, and a status.

#include <memory>

#include "himm/common/clock.h"
#include "himm/common/status.h"
#include "himm/common/validation.h"
#include "himm/server/memory_service.h"
#include "himm/server/worker_pool.h"
#include "himm/wire/dds_options.h"

namespace himm::server {

class DdsServer {
 public:
  // Creates the participant and every endpoint; requests are served from then on. Every
  // request is checked against its IDL layout and `limits` (max_request_bytes,
  // max_bulk_request_bytes) before it is decoded: a malformed one is answered
  // INVALID_ARGUMENT, an oversized one RESOURCE_EXHAUSTED, and one whose header cannot be
  // read either is dropped and logged. `clock` measures how long a request waited in the
  // queue against its deadline_ms (a request past it is answered DEADLINE_EXCEEDED unrun).
  // The participant announces this himmd (its host, pid and `database`); another himmd that
  // serves the same domain and partition and started earlier makes Start fail
  // FAILED_PRECONDITION naming it, unless options.allow_other_servers. `views`: the
  // environments' live views for ROS 2 tools (docs/ros2.md, "The fleet's memory in RViz").
  static Result<std::unique_ptr<DdsServer>> Start(const wire::DdsOptions& options,
                                                  const ValidationLimits& limits,
                                                  MemoryService& service, WorkerPool& pool,
                                                  const std::string& database = "",
                                                  const Clock& clock = SystemClock(),
                                                  const wire::ViewOptions& views = {});
  ~DdsServer();

  // From now on new requests are answered UNAVAILABLE ("shutting down"); in-flight ones
  // still get their replies. Call before draining the pool.
  void StopAccepting();
  // Deletes every DDS entity. Call after the pool drained.
  void Close();

  struct Impl;

 private:
  explicit DdsServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace himm::server
