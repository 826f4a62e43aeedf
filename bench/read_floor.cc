#include "read_floor.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "himm/common/clock.h"

namespace himm::bench {
namespace {

// Stops the compiler from dropping a loop whose result nobody reads.
volatile double g_sink = 0;

double NowS() { return static_cast<double>(SystemClock().MonotonicNs()) * 1e-9; }

// The loops: `lanes` independent partial sums over the buffer, each lane its own chain. The
// AVX2 clones read 32 bytes per load like the scan's dot products do.
__attribute__((target_clones("avx2", "default"))) double SumU64x8(const uint64_t* p, size_t n) {
  uint64_t acc[8] = {};
  for (size_t i = 0; i + 8 <= n; i += 8) {
    for (size_t j = 0; j < 8; ++j) acc[j] += p[i + j];
  }
  uint64_t s = 0;
  for (uint64_t a : acc) s += a;
  return static_cast<double>(s);
}

template <size_t kLanes>
double SumF32(const float* p, size_t n) {
  float acc[kLanes] = {};
  for (size_t i = 0; i + kLanes <= n; i += kLanes) {
    for (size_t j = 0; j < kLanes; ++j) acc[j] += p[i + j];
  }
  double s = 0;
  for (float a : acc) s += a;
  return s;
}

__attribute__((target_clones("avx2", "default"))) double SumF32x8(const float* p, size_t n) {
  return SumF32<8>(p, n);
}
__attribute__((target_clones("avx2", "default"))) double SumF32x16(const float* p, size_t n) {
  return SumF32<16>(p, n);
}
__attribute__((target_clones("avx2", "default"))) double SumF32x32(const float* p, size_t n) {
  return SumF32<32>(p, n);
}

}  // namespace

ReadFloor MeasureReadFloor(size_t bytes, int passes) {
  bytes = std::max<size_t>(bytes / 256 * 256, 256);
  // 64-byte aligned, every page written first so that no pass measures page faults.
  void* raw = std::aligned_alloc(64, bytes);
  if (raw == nullptr) {
    std::fprintf(stderr, "read floor: cannot allocate %zu bytes\n", bytes);
    std::exit(1);
  }
  std::memset(raw, 0, bytes);
  struct Loop {
    const char* name;
    double (*run)(const void*, size_t);
  };
  const Loop loops[] = {
      {"u64 x8",
       [](const void* p, size_t b) { return SumU64x8(static_cast<const uint64_t*>(p), b / 8); }},
      {"f32 x8",
       [](const void* p, size_t b) { return SumF32x8(static_cast<const float*>(p), b / 4); }},
      {"f32 x16",
       [](const void* p, size_t b) { return SumF32x16(static_cast<const float*>(p), b / 4); }},
      {"f32 x32",
       [](const void* p, size_t b) { return SumF32x32(static_cast<const float*>(p), b / 4); }},
  };
  ReadFloor floor;
  for (const Loop& loop : loops) {
    g_sink = g_sink + loop.run(raw, bytes);  // warm-up: the data where the scan has it
    double best = 0, spent = 0;
    for (int pass = 0; pass < passes || spent < 0.2; ++pass) {
      const double t0 = NowS();
      g_sink = g_sink + loop.run(raw, bytes);
      const double s = NowS() - t0;
      spent += s;
      best = std::max(best, static_cast<double>(bytes) / s);
    }
    floor.kernels.push_back({loop.name, best});
    if (best > floor.bytes_per_s) {
      floor.bytes_per_s = best;
      floor.kernel = loop.name;
    }
  }
  std::free(raw);
  return floor;
}

void RequireAtOrAboveFloor(const char* program, const std::string& what, double ratio,
                           const ReadFloor& floor) {
  if (ratio >= 1.0) return;
  std::fprintf(stderr,
               "%s: %s ran at %.2f x its floor, faster than streaming its bytes at %.2f GB/s "
               "(%s): the floor is measured wrong, not reported\n",
               program, what.c_str(), ratio, floor.bytes_per_s * 1e-9, floor.kernel.c_str());
  std::exit(1);
}

}  // namespace himm::bench
