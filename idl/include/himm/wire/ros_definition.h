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

// Whether `definition` (a ros2msg text, as a bag stores it beside a topic) lays out
// `ros_type` as himm's IDL does: the same fields, in the same order, of the same types, in
// the message and in every type it uses; comments, constants and default values aside, and
// "pkg/msg/Type", "pkg/Type" or a bare type of the same package alike. FAILED_PRECONDITION
// naming the first field that differs (or the type the definition lacks); INVALID_ARGUMENT
// for a text that is no definition; NOT_FOUND for a type the IDL does not hold.
Status CompareRosDefinition(std::string_view ros_type, std::string_view definition);

}  // namespace himm::wire
