#pragma once

// Navigation metrics shared by the simulator's scoring and the real-benchmark scorers.

#include <algorithm>
#include <cmath>

namespace himm {

// The path-efficiency factor of SPL (Anderson et al., 2018): l / max(l, p), l the shortest
// path's length and p the path driven. A robot that starts at its goal and stays is fully
// efficient; an unknown or unreachable l (not finite) gives 0.
inline double PathEfficiency(double shortest, double path) {
  if (!std::isfinite(shortest) || shortest < 0 || !(path >= 0)) return 0.0;
  const double longest = std::max(shortest, path);
  return longest > 0 ? shortest / longest : 1.0;
}

}  // namespace himm
