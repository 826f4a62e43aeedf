#pragma once

// A rosbag2 recording turned into the observations of one episode: its /tf and /tf_static
// read first (the whole recording's transforms, so that every frame is posed by the
// transforms around its stamp), then its camera topics through the keyframe pipeline.
// himmctl import-bag stores what comes out; --dry-run only counts it.

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "himm/bridge/keyframes.h"
#include "himm/bridge/ros_messages.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::bridge {

// The topics of a RealSense-style driver with depth aligned to colour, by default.
struct BagTopics {
  std::string colour = "/camera/color/image_raw";  // sensor_msgs Image or CompressedImage
  std::string depth = "/camera/aligned_depth_to_color/image_raw";
  std::string camera_info = "/camera/color/camera_info";
  // The depth camera's calibration, read when depth is in a frame of its own (not aligned),
  // to register it to colour; a bag may lack it.
  std::string depth_camera_info = "/camera/depth/camera_info";
  // A detector's vision_msgs/Detection2DArray on the colour images; none when empty.
  std::string detections;
  std::string tf = "/tf";
  std::string tf_static = "/tf_static";
  std::string map_frame = "map";
};

struct BagImportOptions {
  BagTopics topics;
  KeyframeOptions keyframes;
  ImageOptions images;
};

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
Result<BagImportReport> ImportBag(const std::string& path, const BagImportOptions& options,
                                  const std::function<Status(Observation)>& store,
                                  const std::function<void(uint64_t, uint64_t)>& progress = {});

}  // namespace himm::bridge
