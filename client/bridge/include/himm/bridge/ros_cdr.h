#pragma once

// Writing standard ROS 2 messages, the inverse of ros_messages.h: a generated type's CDR
// sample (encapsulation first, as a topic or a bag carries it), and the header and
// transforms the messages share.

#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstdint>
#include <string>
#include <vector>

#include "himm/bridge/transform_buffer.h"
#include "ros2/std_msgs.h"

namespace himm::bridge {

// `msg` as a CDR sample of its generated type; empty when the type refuses it.
template <class PubSubType, class Msg>
std::vector<uint8_t> SerializeRos(Msg& msg) {
  PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&msg)());
  if (!type.serialize(&msg, &payload)) return {};
  return {payload.data, payload.data + payload.length};
}

// A std_msgs/Header at `stamp_ns` (nanoseconds since the epoch, not negative) in `frame`.
std_msgs::msg::Header RosHeaderAt(int64_t stamp_ns, const std::string& frame);

// A tf2_msgs/TFMessage of `transforms`.
std::vector<uint8_t> EncodeTfMessage(const std::vector<StampedTransform>& transforms);

}  // namespace himm::bridge
