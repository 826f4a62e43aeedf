#pragma once

// ROS 2 topics as raw samples: a Fast DDS type support that carries a sample's serialized
// bytes (encapsulation first, as a bag stores them) without decoding them, under the ROS 2
// type's DDS name, so that live topics reach the same checked decoders as bag records
// (himm/bridge/ros_messages.h) and a test can publish any bytes at all. Samples are
// std::vector<uint8_t>.

#include <cstdint>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace himm::wire {

// "sensor_msgs/msg/Image" -> "sensor_msgs::msg::dds_::Image_" (rmw_fastrtps and
// rmw_cyclonedds name types so). The name unchanged when it is not of that form.
std::string RosDdsTypeName(std::string_view ros_type);
// A ROS 2 topic's DDS name: "/camera/color/image_raw" -> "rt/camera/color/image_raw".
std::string RosTopicName(std::string_view topic);

class RawSampleType final : public eprosima::fastdds::dds::TopicDataType {
 public:
  // A type named `dds_name`; received samples longer than `max_bytes` are refused (not
  // delivered), so a hostile or broken writer cannot make the reader hold more.
  RawSampleType(const std::string& dds_name, uint32_t max_bytes);

  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override;
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override;
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override;
  void* createData() override;
  void deleteData(void* data) override;
  bool getKey(void* data, eprosima::fastrtps::rtps::InstanceHandle_t* handle,
              bool force_md5) override;

 private:
  uint32_t max_bytes_;
};

}  // namespace himm::wire
