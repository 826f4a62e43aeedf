#pragma once

// The recorded-episode workload of the DDS benchmarks: a synthetic episode written by
// himm-make-episode with sensor noise, so that a 640x480 JPEG is about 65 KB as a real
// camera's is and the 16-bit depth PNGs 5-150 KB.

#include <string>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::bench {

// Writes the episode to `dir` with `make_episode` (the himm-make-episode program).
Status MakeWorkload(const std::string& make_episode, const std::string& dir, int observations,
                    int width, int height);
// Reads the observations of an episode written by MakeWorkload.
Result<std::vector<Observation>> LoadWorkload(const std::string& dir);

}  // namespace himm::bench
