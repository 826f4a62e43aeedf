#pragma once

// The small simulated fleet the integration tests run with himm-sim: 1 training and 1 test
// house, 2 episodes each, 2 robots, seed 5 (about 15 s on loopback). Every run of a test
// process starts the simulated clock at the same epoch, so that its runs write the same
// records.

#include <string>
#include <vector>

#include "himm/common/child_process.h"
#include "himm/common/clock.h"
#include "himm/wire/dds_options.h"

namespace himm::testing {

// Two hours before the first run of this process.
inline int64_t SmallFleetEpoch() {
  static const int64_t epoch = SystemClock().NowNs() - 2 * 3600LL * 1000000000;
  return epoch;
}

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
                                   dds.partition,
                                   "--clock-epoch",
                                   std::to_string(SmallFleetEpoch())};
  args.insert(args.end(), extra.begin(), extra.end());
  return Run(HIMM_SIM_BIN, args);
}

}  // namespace himm::testing
