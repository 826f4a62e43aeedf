#pragma once

// A stored episode as a ROS 2 bag (one MCAP file) of standard messages, the form RViz,
// Foxglove and `ros2 bag play` open: for each observation its colour as a
// sensor_msgs/CompressedImage (the stored JPEG or PNG, byte for byte), its depth as a
// sensor_msgs/Image (16UC1 millimetres, or 32FC1 metres as stored), its CameraInfo and the
// camera's pose on /tf (map frame -> camera optical frame, REP 103); at the end the
// episode's map as a nav_msgs/OccupancyGrid, its trajectory as a nav_msgs/Path and the
// environment's object instances as a visualization_msgs/MarkerArray (a box per instance,
// coloured by state, and its label). Each topic's schema is its ROS 2 definition, written
// from the IDL (himm/wire/ros_definition.h). The camera topics are the ones import-bag reads
// by default, so that importing the export gives back the episode's steps.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "himm/bridge/bag_import.h"
#include "himm/bridge/mcap.h"
#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::bridge {

struct EpisodeBagOptions {
  mcap::WriterOptions mcap{};
  FeedTopics topics{};  // colour, depth, camera_info, /tf and the map frame
  std::string camera_frame = "camera_color_optical_frame";
  std::string map_topic = "/map";
  std::string path_topic = "/trajectory";
  std::string objects_topic = "/objects";
};

class EpisodeBagWriter {
 public:
  // `path` ending in .mcap: that one file. Otherwise a rosbag2 bag directory (absent or empty;
  // ALREADY_EXISTS when not) holding <name>_0.mcap and, once finished, the metadata.yaml of
  // rosbag2's version 5, which `ros2 bag play` and `ros2 bag info` read from Humble on.
  static Result<std::unique_ptr<EpisodeBagWriter>> Create(const std::string& path,
                                                          const EpisodeBagOptions& options = {});
  virtual ~EpisodeBagWriter() = default;

  // One observation's colour, depth, camera_info and transform, stamped with its time.
  // INVALID_ARGUMENT for images that cannot be written as standard messages.
  virtual Status Add(const Observation& o) = 0;
  // The map (when there is one), the trajectory of what was added and the object instances,
  // stamped with the last observation's time; then the file is finished.
  virtual Status Finish(const std::optional<MapView>& map,
                        const std::vector<ObjectReport>& objects) = 0;
};

// The standard views of what himm remembers, as CDR samples of their ROS 2 types (for
// exports and for himmd's topics). Cells: 0 unknown -> -1, 1 free -> 0, 2 occupied -> 100.
std::vector<uint8_t> OccupancyGridCdr(const MapView& map, const std::string& frame,
                                      int64_t stamp_ns);
// Per instance a CUBE marker (namespace himm_objects) over its box, green when present, red
// when absent, grey when uncertain, and a TEXT_VIEW_FACING one (himm_labels) above it with
// its attributes, label and state; ids are the instances'.
std::vector<uint8_t> MarkerArrayCdr(const std::vector<ObjectReport>& objects,
                                    const std::string& frame, int64_t stamp_ns);

}  // namespace himm::bridge
