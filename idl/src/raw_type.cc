#include "himm/wire/raw_type.h"

#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstring>

namespace himm::wire {

std::string RosDdsTypeName(std::string_view ros_type) {
  const size_t first = ros_type.find('/');
  const size_t last = ros_type.rfind('/');
  if (first == std::string_view::npos || first == last || last + 1 == ros_type.size()) {
    return std::string(ros_type);
  }
  return std::string(ros_type.substr(0, first)) +
         "::" + std::string(ros_type.substr(first + 1, last - first - 1)) +
         "::dds_::" + std::string(ros_type.substr(last + 1)) + "_";
}

std::string RosTopicName(std::string_view topic) {
  if (!topic.empty() && topic.front() == '/') topic.remove_prefix(1);
  return "rt/" + std::string(topic);
}

RawSampleType::RawSampleType(const std::string& dds_name, uint32_t max_bytes)
    : max_bytes_(max_bytes) {
  setName(dds_name.c_str());
  // The history's first allocation per sample; samples grow to their real size
  // (PREALLOCATED_WITH_REALLOC, DYNAMIC_REUSABLE).
  m_typeSize = 64;
  m_isGetKeyDefined = false;
}

bool RawSampleType::serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) {
  const auto& bytes = *static_cast<std::vector<uint8_t>*>(data);
  if (payload->max_size < bytes.size()) return false;
  if (!bytes.empty()) std::memcpy(payload->data, bytes.data(), bytes.size());
  payload->length = static_cast<uint32_t>(bytes.size());
  return true;
}

bool RawSampleType::deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload,
                                void* data) {
  if (payload->length > max_bytes_) return false;
  auto& bytes = *static_cast<std::vector<uint8_t>*>(data);
  bytes.assign(payload->data, payload->data + payload->length);
  return true;
}

std::function<uint32_t()> RawSampleType::getSerializedSizeProvider(void* data) {
  return [data] { return static_cast<uint32_t>(static_cast<std::vector<uint8_t>*>(data)->size()); };
}

void* RawSampleType::createData() { return new std::vector<uint8_t>(); }

void RawSampleType::deleteData(void* data) { delete static_cast<std::vector<uint8_t>*>(data); }

bool RawSampleType::getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) {
  return false;
}

}  // namespace himm::wire
