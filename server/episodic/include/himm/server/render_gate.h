#pragma once

// Every map picture himmd draws (GetMap, object histories, recall and prune renders) goes
// through one RenderGate: each is at most `max_pixels` pixels (drawn at fewer pixels per
// cell past it), and at most `slots` are drawn at once, so that the memory renders take is
// bounded by slots x (3 bytes a pixel and the PNG) however many robots ask. Thread-safe.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "himm/common/mutex.h"
#include "himm/common/occupancy_map.h"
#include "himm/common/status.h"

namespace himm::server {

struct RenderedPng {
  std::vector<uint8_t> png;
  double pixels_per_cell = 0;  // what the map was drawn at (less than asked past the budget)
};

class RenderGate {
 public:
  // `max_pixels` 0 and `slots` 0 take the defaults (kDefaultMaxRenderPixels, 2).
  RenderGate(size_t max_pixels, size_t slots, int64_t wait_ms = 30000);

  // `map` drawn with `options` (its max_pixels set to the gate's) and encoded as PNG, once a
  // slot is free; UNAVAILABLE when none freed within the wait, so the client retries.
  Result<RenderedPng> Render(const OccupancyMap& map, RenderOptions options);

  size_t max_pixels() const { return max_pixels_; }
  size_t slots() const { return slots_; }

 private:
  const size_t max_pixels_;
  const size_t slots_;
  const int64_t wait_ms_;
  Mutex mu_;
  CondVar cv_;
  size_t busy_ HIMM_GUARDED_BY(mu_) = 0;
};

}  // namespace himm::server
