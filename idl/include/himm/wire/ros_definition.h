#pragma once

// The ROS 2 message definition of a type of the IDL, as rosbag2 stores it beside a topic and
// an MCAP file carries it as a `ros2msg` schema: the type's fields in the interface
// language ("uint32 height", "float64[9] k", "geometry_msgs/Point[] points"), then, for each
// type it uses, once, in the order first used, a line of 80 '=', "MSG: <pkg>/<Type>" and its
// fields. Written from the CDR tables (cdr_check.h), so it is the IDL's description and no
// second one.

#include <string>
#include <string_view>

#include "himm/common/status.h"

namespace himm::wire {

// `ros_type` as ROS 2 names it ("sensor_msgs/msg/Image"); NOT_FOUND for a type the IDL does
// not hold.
Result<std::string> RosMessageDefinition(std::string_view ros_type);

}  // namespace himm::wire
