#pragma once

// What himm remembers as standard ROS 2 messages, for the MCAP export (himmctl export) and
// for himmd's live views (docs/ros2.md, "The fleet's memory in RViz"): an episode's map as a
// nav_msgs/OccupancyGrid, an environment's object instances as a
// visualization_msgs/MarkerArray, and the headers and poses they are made of.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/service_types.h"
#include "himm/common/types.h"
#include "ros2/nav_msgs.h"
#include "ros2/visualization_msgs.h"

namespace himm::wire {

// A std_msgs/Header at `stamp_ns` (nanoseconds since the epoch, not negative) in `frame`.
std_msgs::msg::Header RosHeaderAt(int64_t stamp_ns, const std::string& frame);
geometry_msgs::msg::Pose RosPose(const Pose& p);

// Cells: 0 unknown -> -1, 1 free -> 0, 2 occupied -> 100; the origin is cell (0, 0)'s corner.
nav_msgs::msg::OccupancyGrid ToOccupancyGrid(const MapView& map, const std::string& frame,
                                             int64_t stamp_ns);
// Per instance a CUBE marker (namespace himm_objects) over its box, green when present, red
// when absent, grey when uncertain, and a TEXT_VIEW_FACING one (himm_labels) above it with
// its attributes, label and state; ids are the instances'.
visualization_msgs::msg::MarkerArray ToMarkerArray(const std::vector<ObjectReport>& objects,
                                                   const std::string& frame, int64_t stamp_ns);

// An environment id as one token of a ROS 2 name: letters, digits and single underscores,
// everything else an underscore, no underscore at either end, "env_" before a leading
// digit ("flat-3" -> "flat_3", "3rd floor" -> "env_3rd_floor"); "_" for an id with no
// letter or digit.
std::string RosNameToken(std::string_view environment_id);

}  // namespace himm::wire
