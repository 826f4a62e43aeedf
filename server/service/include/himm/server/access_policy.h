#pragma once

// Who may write what in himm's memory (docs/security.md, "Ownership"). DDS access control
// decides which services an identity may call at all; this policy decides, per request,
// which episodes it may write: a robot only its own, an admin any. Reads are fleet-wide.

#include <string>
#include <string_view>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/server/store.h"

namespace himm::server {

class WorkerPool;

// The sender of a request, as the DDS edge proves it.
struct Caller {
  enum class Kind {
    kAnyone,  // DDS Security off: nobody is authenticated and every call is allowed
    kAdmin,   // authenticated, writing in the base partition (the keystore's admins, himmd)
    kRobot,   // authenticated and confined to its robot partition (wire::RobotPartition)
    kOther,   // authenticated, in partitions that prove no single identity: reads only
  };
  Kind kind = Kind::kAnyone;
  std::string robot_id;    // kRobot
  std::string partitions;  // the writer's partitions as it announced them, for messages

  // How messages and the audit log name it: "robot 'tb4-02'", "admin", ...
  std::string ToString() const;
};

// Who asked, for the handlers that log or authorise by it.
struct CallContext {
  const std::string& client_id;
  uint64_t request_id = 0;
  const Caller& caller;
  const WorkerPool* edge_pool = nullptr;  // the queue the request waited in, if any
};

// The authenticated sender whose writer announced `partitions` under the base partition
// `base` (dds.partition).
Caller AuthenticatedCaller(std::string_view base, const std::vector<std::string>& partitions);

// Thread-safe; reads episodes to learn their owner.
class AccessPolicy {
 public:
  explicit AccessPolicy(const EpisodeStore& episodes) : episodes_(episodes) {}

  // A robot may begin only episodes under its own robot_id.
  Status MayBegin(const Caller& caller, const Episode& episode) const;
  // A robot may end and ingest into only its own episodes. Unknown episodes pass (the
  // service answers NOT_FOUND).
  Status MayWrite(const Caller& caller, std::string_view service,
                  const std::string& episode_id) const;
  // Deleting episodes and rules, importing and extracting rules: admins only.
  static Status MayAdminister(const Caller& caller, std::string_view service);

 private:
  const EpisodeStore& episodes_;
};

}  // namespace himm::server
