#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace himm {

// Source of wall-clock time, injectable so tests can control it. Implementations are
// thread-safe.
class Clock {
 public:
  virtual ~Clock() = default;
  // Nanoseconds since the UNIX epoch.
  virtual int64_t NowNs() const = 0;
  // Nanoseconds on a monotonic clock, for durations and deadlines.
  virtual int64_t MonotonicNs() const = 0;
};

// The process-wide real clock.
const Clock& SystemClock();

// A random identifier: `prefix` followed by 16 random hex digits ("ep-3f9c...").
std::string RandomId(std::string_view prefix);

}  // namespace himm
