#include "himm/server/render_gate.h"

#include <malloc.h>

#include <chrono>
#include <string>

#include "himm/common/occupancy_grid.h"

namespace himm::server {
namespace {

// A picture this large leaves its buffers with glibc when freed (its mmap threshold has
// grown past them): they are handed back to the system after it.
constexpr size_t kTrimAfterPixels = size_t{1} << 20;

}  // namespace

RenderGate::RenderGate(size_t max_pixels, size_t slots, int64_t wait_ms)
    : max_pixels_(max_pixels == 0 ? kDefaultMaxRenderPixels : max_pixels),
      slots_(slots == 0 ? 2 : slots),
      wait_ms_(wait_ms) {}

Result<RenderedPng> RenderGate::Render(const OccupancyMap& map, RenderOptions options) {
  options.max_pixels = max_pixels_;
  {
    MutexLock lock(mu_);
    if (!cv_.WaitFor(lock, std::chrono::milliseconds(wait_ms_),
                     [&]() HIMM_REQUIRES(mu_) { return busy_ < slots_; })) {
      return Status::Unavailable("all " + std::to_string(slots_) +
                                 " map renders (limits.max_concurrent_renders) are busy");
    }
    ++busy_;
  }
  struct Release {
    RenderGate* gate;
    ~Release() {
      {
        MutexLock lock(gate->mu_);
        --gate->busy_;
      }
      gate->cv_.NotifyOne();
    }
  } release{this};
  RenderedPng out;
  const OccupancyGrid& grid = map.grid();
  const cv::Rect window = grid.RenderWindow(options);
  out.pixels_per_cell = grid.RenderScale(options, window);
  try {
    out.png = grid.RenderPng(options);
  } catch (const cv::Exception& e) {
    return Status::ResourceExhausted(std::string("the map render failed: ") + e.what());
  }
  const double pixels = window.area() * out.pixels_per_cell * out.pixels_per_cell;
  if (pixels >= static_cast<double>(kTrimAfterPixels)) malloc_trim(0);
  return out;
}

}  // namespace himm::server
