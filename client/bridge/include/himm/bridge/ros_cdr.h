#pragma once

// Writing standard ROS 2 messages, the inverse of ros_messages.h: a generated type's CDR
// sample (encapsulation first, as a topic or a bag carries it), and the header and
// transforms the messages share. The generated types (ros2/*.h, from idl/ros2) are the
// caller's to include.

#include <cstdint>
#include <string>
#include <vector>

#include "himm/bridge/transform_buffer.h"

namespace eprosima::fastdds::dds {
class TopicDataType;
}  // namespace eprosima::fastdds::dds
namespace std_msgs::msg {
class Header;
}  // namespace std_msgs::msg

namespace himm::bridge {

// `msg`, an object of the generated type `type` supports, as a CDR sample; empty when the
// type refuses it.
std::vector<uint8_t> SerializeRos(eprosima::fastdds::dds::TopicDataType& type, void* msg);
template <class PubSubType, class Msg>
std::vector<uint8_t> SerializeRos(Msg& msg) {
  PubSubType type;
  return SerializeRos(type, &msg);
}

// A std_msgs/Header at `stamp_ns` (nanoseconds since the epoch, not negative) in `frame`
// (wire::RosHeaderAt).
std_msgs::msg::Header RosHeaderAt(int64_t stamp_ns, const std::string& frame);

// A tf2_msgs/TFMessage of `transforms`.
std::vector<uint8_t> EncodeTfMessage(const std::vector<StampedTransform>& transforms);

}  // namespace himm::bridge
