#pragma once

// The memory floor of a scan: how fast this machine streams the same number of bytes, measured
// in the same run. A scan can never beat it; a ratio to it below 1.0 means the floor was
// measured wrong (a loop bound by the latency of one add chain, or a buffer of another size
// than the scan's, in another level of the caches), and RequireAtOrAboveFloor fails the
// bench for it instead of printing it.

#include <cstddef>
#include <string>
#include <vector>

namespace himm::bench {

struct ReadFloor {
  double bytes_per_s = 0;  // the best of every kernel and pass
  std::string kernel;      // which loop gave it
  struct Kernel {
    std::string name;
    double bytes_per_s = 0;  // its best pass
  };
  std::vector<Kernel> kernels;
};

// Streams a buffer of `bytes` (the scan's own size, so that it sits where the scan's data
// sits: in a cache or in DRAM) with several loops, each with independent accumulators so
// that it is bound by the reads: 64-bit integer sums in 8 lanes, float sums in 8, 16 and 32
// lanes (AVX2 where the CPU has it, as the scan). Each loop runs `passes` times, at least
// 0.2 s in all, after one warm-up pass; the best pass of the best loop is the floor.
ReadFloor MeasureReadFloor(size_t bytes, int passes = 5);

// Exits 1 with an error on stderr when `ratio` (measured / floor) is below 1.0.
void RequireAtOrAboveFloor(const char* program, const std::string& what, double ratio,
                           const ReadFloor& floor);

}  // namespace himm::bench
