#pragma once

// A rosbag2 recording turned into the observations of one episode: its /tf, /tf_static and
// detections read first (the whole recording's, so that every frame is posed by the
// transforms around its stamp), then its camera topics through the camera feed.
// himmctl import-bag stores what comes out; --dry-run only counts it.

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "himm/bridge/camera_feed.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::bridge {

struct BagImportReport {
  uint64_t frames = 0;        // colour and depth frames read
  uint64_t observations = 0;  // keyframes made into observations
  uint64_t transforms = 0;    // /tf and /tf_static transforms taken
  uint64_t detections = 0;    // detection sets read
  std::array<uint64_t, static_cast<size_t>(DropReason::kCount)> dropped{};
  std::vector<std::string> problems;  // the first frames that could not be read, then the
                                      // last drop's detail
  int64_t first_stamp_ns = 0, last_stamp_ns = 0;  // of the observations
  std::string cut_short;  // where a file never finished stopped being readable (bag.h)
};

// Reads the bag at `path` and hands each observation, in order, to `store` (its episode id
// and step are the caller's to set); an error from `store` stops the import with it.
// `progress(done, total)` hears of each camera message read. FAILED_PRECONDITION when a
// configured topic is missing or of another type (the message lists the bag's topics);
// the bag's own errors (bag.h) as they come.
Result<BagImportReport> ImportBag(const std::string& path, const FeedOptions& options,
                                  const std::function<Status(Observation)>& store,
                                  const std::function<void(uint64_t, uint64_t)>& progress = {});

}  // namespace himm::bridge
