#pragma once

// Timing helpers shared by the himm benchmark programs.

#include <unistd.h>
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "himm/common/clock.h"
#include "himm/common/status.h"
#include "himm/wire/dds.h"

namespace himm::bench {

inline double Seconds(int64_t ns) { return static_cast<double>(ns) * 1e-9; }

struct Latency {
  double p50_us = 0, p99_us = 0, mean_us = 0;
};

inline Latency Summarise(std::vector<double> us) {
  std::sort(us.begin(), us.end());
  Latency l;
  if (us.empty()) return l;
  l.p50_us = us[us.size() / 2];
  l.p99_us = us[std::min(us.size() - 1, us.size() * 99 / 100)];
  for (double v : us) l.mean_us += v / static_cast<double>(us.size());
  return l;
}

// Calls `fn(i)` `calls` times; the wall time of each call, microseconds, appended to `us`.
template <typename Fn>
void TimeInto(int calls, Fn&& fn, std::vector<double>& us) {
  us.reserve(us.size() + static_cast<size_t>(calls));
  for (int i = 0; i < calls; ++i) {
    const int64_t t0 = SystemClock().MonotonicNs();
    fn(i);
    us.push_back(static_cast<double>(SystemClock().MonotonicNs() - t0) * 1e-3);
  }
}

// Calls `fn(i)` `calls` times and summarises the wall time of each call.
template <typename Fn>
Latency Time(int calls, Fn&& fn) {
  std::vector<double> us;
  TimeInto(calls, fn, us);
  return Summarise(std::move(us));
}

[[noreturn]] inline void Die(const char* program, const std::string& what, const Status& st) {
  std::fprintf(stderr, "%s: %s: %s\n", program, what.c_str(), st.ToString().c_str());
  std::exit(1);
}

// DDS options private to this benchmark process: loopback only, its own domain and partition.
inline wire::DdsOptions LoopbackDds() {
  wire::DdsOptions dds;
  dds.domain = 200 + static_cast<int>(getpid() % 30);
  dds.partition = RandomId("himm-bench-");
  dds.interfaces = {"127.0.0.1"};
  dds.initial_peers = {"127.0.0.1"};
  dds.security = {};  // plain, whatever the environment says
  return dds;
}

// himmd's arguments to serve `db` on `dds`.
inline std::vector<std::string> HimmdArgs(const std::string& db, const wire::DdsOptions& dds) {
  return {"--db",        db,
          "--domain",    std::to_string(dds.domain),
          "--partition", dds.partition,
          "--set",       "dds.interfaces=[127.0.0.1]",
          "--set",       "dds.initial_peers=[127.0.0.1]"};
}

}  // namespace himm::bench
