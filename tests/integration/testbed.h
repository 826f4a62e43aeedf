#pragma once

// The network test bed of deploy/himm-testbed, for tests: namespaces as hosts ("server",
// "ds", "robot1", ...) on real links, brought up for one test and removed after it.

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "himm/common/child_process.h"

namespace himm::testing {

class Testbed {
 public:
  // Why test beds cannot be made on this machine (not root, no iproute2), or nullopt.
  static std::optional<std::string> Unavailable();

  // `himm-testbed up` with `options` (e.g. {"--robots", "2", "--loss", "1"}), under a name
  // unique to this process. Check ok() before use.
  explicit Testbed(const std::vector<std::string>& options = {});
  ~Testbed();
  Testbed(const Testbed&) = delete;
  Testbed& operator=(const Testbed&) = delete;

  bool ok() const { return up_.exit_code == 0; }
  const ProcessResult& up() const { return up_; }
  const std::string& name() const { return name_; }

  // The wrapper that runs a program on `host` (for Himmd::set_wrapper and Himmctl).
  std::vector<std::string> On(const std::string& host) const;
  std::string Address(const std::string& host) const;
  // Bytes received and sent by `host`'s link.
  std::pair<uint64_t, uint64_t> Bytes(const std::string& host) const;
  // Takes `host`'s link down or up.
  bool SetLink(const std::string& host, bool up) const;

 private:
  static ProcessResult Script(const std::vector<std::string>& args);

  std::string name_;
  ProcessResult up_;
};

}  // namespace himm::testing
