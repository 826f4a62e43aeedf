#pragma once

// The network test bed of deploy/himm-testbed for tests (himm/sim/testbed.h), from this
// source tree's script.

#include <string>
#include <vector>

#include "himm/sim/testbed.h"

namespace himm::testing {

class Testbed : public sim::Testbed {
 public:
  explicit Testbed(const std::vector<std::string>& options = {})
      : sim::Testbed(std::string(HIMM_SOURCE_DIR) + "/deploy/himm-testbed", options) {}
};

}  // namespace himm::testing
