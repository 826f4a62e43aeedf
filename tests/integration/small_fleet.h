#pragma once

// The small simulated fleet the integration tests run with himm-sim: 1 training and 1 test
// house, 2 episodes each, 2 robots, seed 5 (about 15 s on loopback).

#include <string>
#include <vector>

#include "himm/common/child_process.h"
#include "himm/wire/dds_options.h"

namespace himm::testing {

// himm-sim fleet writing to `out` on `dds`'s domain and partition, with `extra` arguments.
inline ProcessResult RunSmallFleet(const std::string& out, const wire::DdsOptions& dds,
                                   const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"fleet",
                                   "--out",
                                   out,
                                   "--train-houses",
                                   "1",
                                   "--test-houses",
                                   "1",
                                   "--episodes",
                                   "2",
                                   "--robots",
                                   "2",
                                   "--seed",
                                   "5",
                                   "--domain",
                                   std::to_string(dds.domain),
                                   "--partition",
                                   dds.partition};
  args.insert(args.end(), extra.begin(), extra.end());
  return Run(HIMM_SIM_BIN, args);
}

}  // namespace himm::testing
