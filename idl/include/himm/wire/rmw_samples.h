#pragma once

// The samples of himmd's service endpoints, in both layouts ROS 2's common middlewares use.
//
// rmw_fastrtps_cpp sends a service's message alone and correlates by the RTPS sample
// identity (docs/protocol.md, "Correlation"). rmw_cyclonedds_cpp puts its request header
// {uint64 guid; int64 seq} in the same CDR stream before the message, in requests and in
// replies, and its client takes only replies whose guid is its request writer's
// (rmw_cyclonedds_cpp/src/serdata.cpp and rmw_node.cpp); its endpoints announce
// "clientid=...;" in their user data. himmd tells the two apart by that announcement of the
// request's writer, takes the header off such a request before the checked decoding, and
// puts it back in front of the reply.

#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstdint>
#include <cstring>
#include <optional>
#include <span>

#include "himm/wire/checked_type.h"

namespace himm::wire {

// rmw_cyclonedds_cpp's cdds_request_header_t.
struct RmwCycloneHeader {
  uint64_t guid = 0;  // the client's request writer instance handle
  int64_t seq = 0;    // the client's request number

  static constexpr size_t kBytes = 16;
  bool operator==(const RmwCycloneHeader&) const = default;
};

// True when an endpoint's user data carries rmw_cyclonedds_cpp's "clientid=" announcement.
bool IsRmwCycloneClient(std::span<const uint8_t> user_data);

// What himmd's request readers take: the message and, when the request came from an
// rmw_cyclonedds client (`strip`, set before the take), the header it carried.
template <typename Msg>
struct RequestSample {
  Msg msg;
  bool strip = false;
  std::optional<RmwCycloneHeader> header;
};

// What himmd's reply writers write: the message, after `header` when the request had one.
template <typename Msg>
struct ReplySample {
  const Msg* msg = nullptr;
  std::optional<RmwCycloneHeader> header;
};

namespace internal {
// Reads / writes the header after the 4-byte encapsulation, in the sample's byte order.
RmwCycloneHeader ReadRmwHeader(const uint8_t* payload);
void WriteRmwHeader(const RmwCycloneHeader& h, uint8_t* payload);
}  // namespace internal

// The request type support of himmd: CheckedType's checks and salvage on the message, taken
// out from behind an rmw_cyclonedds header when the sample's `strip` says so.
template <typename Msg, typename Base>
class RequestType final : public Base {
 public:
  explicit RequestType(CdrLimits limits, typename CheckedType<Msg, Base>::Dropped on_dropped = {})
      : checked_(limits, std::move(on_dropped)) {}

  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    auto* sample = static_cast<RequestSample<Msg>*>(data);
    sample->header.reset();
    constexpr uint32_t kPrefix = 4 + RmwCycloneHeader::kBytes;
    // Too short for the header: the checks below say what is wrong with it.
    if (!sample->strip || payload->length < kPrefix) {
      return checked_.deserialize(payload, &sample->msg);
    }
    sample->header = internal::ReadRmwHeader(payload->data);
    eprosima::fastrtps::rtps::SerializedPayload_t message(payload->length -
                                                          RmwCycloneHeader::kBytes);
    std::memcpy(message.data, payload->data, 4);
    std::memcpy(message.data + 4, payload->data + kPrefix, payload->length - kPrefix);
    message.length = payload->length - RmwCycloneHeader::kBytes;
    message.encapsulation = payload->encapsulation;
    return checked_.deserialize(&message, &sample->msg);
  }

  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    return Base::serialize(&static_cast<RequestSample<Msg>*>(data)->msg, payload);
  }
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    return Base::getSerializedSizeProvider(&static_cast<RequestSample<Msg>*>(data)->msg);
  }
  void* createData() override { return new RequestSample<Msg>(); }
  void deleteData(void* data) override { delete static_cast<RequestSample<Msg>*>(data); }

 private:
  CheckedType<Msg, Base> checked_;
};

// The reply type support of himmd: the generated serialisation of a ReplySample's message,
// with its rmw_cyclonedds header in front when it has one.
template <typename Msg, typename Base>
class ReplyType final : public Base {
 public:
  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    const auto* sample = static_cast<const ReplySample<Msg>*>(data);
    if (!Base::serialize(const_cast<Msg*>(sample->msg), payload)) return false;
    if (!sample->header) return true;
    constexpr uint32_t kHeader = RmwCycloneHeader::kBytes;
    if (payload->length < 4 || payload->max_size < payload->length + kHeader) return false;
    std::memmove(payload->data + 4 + kHeader, payload->data + 4, payload->length - 4);
    internal::WriteRmwHeader(*sample->header, payload->data);
    payload->length += kHeader;
    return true;
  }
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    const auto* sample = static_cast<const ReplySample<Msg>*>(data);
    auto size = Base::getSerializedSizeProvider(const_cast<Msg*>(sample->msg));
    const uint32_t extra = sample->header ? RmwCycloneHeader::kBytes : 0;
    return [size, extra] { return size() + extra; };
  }
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t*, void*) override {
    return false;  // himmd never reads its replies
  }
  void* createData() override { return new ReplySample<Msg>(); }
  void deleteData(void* data) override { delete static_cast<ReplySample<Msg>*>(data); }
};

}  // namespace himm::wire
