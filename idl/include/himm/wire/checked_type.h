#pragma once

// A Fast DDS type support that checks every received sample before the generated code
// decodes it, so that no sample, however malformed, can throw out of a DDS listener or make
// the decoder allocate out of proportion to the sample's size.
//
// A sample that fails the check but whose header (the first field of every himm request and
// reply) is intact is still delivered, with only the header filled in, and
// TakeDecodeError() on the taking thread says what was wrong, so the server can answer it
// with a clear error and the client can fail the call at once instead of waiting for its
// deadline. A sample whose header is broken too is dropped; `on_dropped` hears of it.

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>

#include <fastdds/dds/topic/TopicDataType.hpp>
#include <functional>
#include <span>
#include <string>
#include <utility>

#include "himm/wire/cdr_check.h"

namespace himm::wire {

// Why the sample this thread took last could not be decoded, and clears it; OK when it
// could. Fast DDS calls a type's deserialize on the thread that takes the sample, so call
// this right after take_next_sample returned a sample.
Status TakeDecodeError();

namespace internal {
void SetDecodeError(Status status);
}  // namespace internal

// `Msg` is a generated message, `Base` its generated PubSubType. When its first field is
// `header` (every request and reply) or an action goal's `goal_id`, a sample with that field
// intact is salvaged as above;
// other messages (change events) are delivered whole or dropped. Thread-safe as Fast DDS requires
// of type supports: no mutable state besides the thread-local decode error.
template <typename Msg, typename Base>
class CheckedType final : public Base {
 public:
  using Dropped = std::function<void(const Status&)>;

  explicit CheckedType(CdrLimits limits, Dropped on_dropped = nullptr)
      : limits_(limits), on_dropped_(std::move(on_dropped)) {
    schema_ = FindCdrStruct(Base::getName());
    if (schema_ != nullptr && schema_->field_count > 0) {
      const CdrField& first = CdrFields()[schema_->first_field];
      if (first.kind == CdrKind::kStruct && !first.sequence) {
        header_ = &CdrStructs()[static_cast<size_t>(first.type)];
      }
    }
  }

  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    internal::SetDecodeError(Status::Ok());
    const std::span<const uint8_t> bytes(payload->data, payload->length);
    Status status = schema_ == nullptr
                        ? Status::Internal(std::string("no CDR layout for ") + Base::getName())
                        : CheckCdr(*schema_, bytes, limits_);
    if (status.ok()) {
      try {
        if (Base::deserialize(payload, data)) return true;
        status = Status::InvalidArgument("Fast CDR could not decode the sample");
      } catch (const std::exception& e) {
        status = Status::InvalidArgument(std::string("Fast CDR could not decode the sample: ") +
                                         e.what());
      }
    }
    auto* msg = static_cast<Msg*>(data);
    *msg = Msg();
    if constexpr (requires { msg->header(); }) {
      if (Salvage(payload, bytes, msg, msg->header(), status)) return true;
    } else if constexpr (requires { msg->goal_id(); }) {  // an action's goal
      if (Salvage(payload, bytes, msg, msg->goal_id(), status)) return true;
    }
    if (on_dropped_) on_dropped_(status);
    return false;
  }

 private:
  // The header is read even from an oversized sample: it is received already, and its
  // sender deserves to hear why nothing happens.
  template <typename Field>
  bool Salvage(eprosima::fastrtps::rtps::SerializedPayload_t* payload,
               std::span<const uint8_t> bytes, Msg* msg, Field& first, Status& status) {
    if (header_ != nullptr && CheckCdr(*header_, bytes, CdrLimits{SIZE_MAX, 1u << 20}).ok()) {
      try {
        eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(payload->data),
                                             payload->length);
        eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN,
                                   eprosima::fastcdr::Cdr::DDS_CDR);
        cdr.read_encapsulation();
        first.deserialize(cdr);
        internal::SetDecodeError(std::move(status));
        return true;
      } catch (const std::exception&) {
        *msg = Msg();
      }
    }
    return false;
  }

  CdrLimits limits_;
  Dropped on_dropped_;
  const CdrStruct* schema_ = nullptr;
  const CdrStruct* header_ = nullptr;
};

}  // namespace himm::wire
