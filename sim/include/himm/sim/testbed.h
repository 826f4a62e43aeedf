#pragma once

// The network test bed of deploy/himm-testbed: network namespaces as hosts ("server", "ds",
// "ops", "robot1", ...) joined by real links, brought up for one run and removed after it.
// Used by the fleet demo, the link benchmark and the tests.

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "himm/common/child_process.h"

namespace himm::sim {

class Testbed {
 public:
  // Why test beds cannot be made on this machine (not root, no iproute2, namespaces
  // refused), or nullopt.
  static std::optional<std::string> Unavailable();

  // `tool up NAME options` (e.g. {"--robots", "2", "--loss", "1"}) under a name unique to
  // this process, starting with `prefix`. Check ok() before use; the destructor runs
  // `tool down NAME`.
  Testbed(std::string tool, const std::vector<std::string>& options, char prefix = 't');
  ~Testbed();
  Testbed(const Testbed&) = delete;
  Testbed& operator=(const Testbed&) = delete;

  bool ok() const { return up_.exit_code == 0; }
  const ProcessResult& up() const { return up_; }
  const std::string& name() const { return name_; }

  // The wrapper that runs a program on `host` (for ChildProcess, Wrapped, ServeDatabase).
  std::vector<std::string> On(const std::string& host) const;
  std::string Address(const std::string& host) const;
  // Bytes received and sent by `host`'s link.
  std::pair<uint64_t, uint64_t> Bytes(const std::string& host) const;
  // Takes `host`'s link down or up.
  bool SetLink(const std::string& host, bool up) const;

 private:
  ProcessResult Script(const std::vector<std::string>& args) const;

  std::string tool_;
  std::string name_;
  ProcessResult up_;
};

}  // namespace himm::sim
