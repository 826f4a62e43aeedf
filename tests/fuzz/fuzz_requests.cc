// libFuzzer target: every request and reply decoder himmd and libhimm_client use. The
// first byte picks one of the types (each service's request and reply, each action's
// requests, replies and feedback, the cancel service's and the status array) and, for requests,
// whether himmd reads the sample as an rmw_cyclonedds client's (its header taken off first);
// the rest is the serialized sample as it would arrive from DDS. The check plus the generated
// decoding must never crash, throw or allocate out of proportion to the input.

#include <cstdint>
#include <cstring>
#include <tuple>

#include "himm/wire/actions.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/rmw_samples.h"
#include "himm/wire/services.h"

namespace {

template <typename Msg, typename Base>
void Decode(const uint8_t* data, size_t size) {
  static himm::wire::CheckedType<Msg, Base> type(himm::wire::CdrLimits{});
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(size));
  if (size > 0) std::memcpy(payload.data, data, size);
  payload.length = static_cast<uint32_t>(size);
  Msg msg;
  (void)type.deserialize(&payload, &msg);
  (void)himm::wire::TakeDecodeError();
}

// As himmd's request readers take a request.
template <typename Msg, typename Base>
void DecodeRequest(const uint8_t* data, size_t size, bool strip) {
  static himm::wire::RequestType<Msg, Base> type(himm::wire::CdrLimits{});
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(size));
  if (size > 0) std::memcpy(payload.data, data, size);
  payload.length = static_cast<uint32_t>(size);
  himm::wire::RequestSample<Msg> sample;
  sample.strip = strip;
  (void)type.deserialize(&payload, &sample);
  (void)himm::wire::TakeDecodeError();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace wire = himm::wire;
  if (size < 1) return 0;
  constexpr size_t kServices = std::tuple_size_v<wire::AllServices>;
  constexpr size_t kActions = std::tuple_size_v<wire::AllActions>;
  constexpr size_t kTypes = 2 * kServices + 5 * kActions + 3;
  const size_t pick = data[0] % kTypes;
  const bool strip = (data[0] / kTypes) % 2 == 1;
  const uint8_t* body = data + 1;
  const size_t n = size - 1;
  size_t i = 0;
  std::apply(
      [&](auto... svc) {
        auto one = [&](auto s) {
          using Svc = decltype(s);
          if (pick == i)
            DecodeRequest<typename Svc::Request, typename Svc::RequestType>(body, n, strip);
          if (pick == i + 1) Decode<typename Svc::Response, typename Svc::ResponseType>(body, n);
          i += 2;
        };
        (one(svc), ...);
      },
      wire::AllServices{});
  std::apply(
      [&](auto... act) {
        auto one = [&](auto a) {
          using Act = decltype(a);
          if (pick == i) {
            DecodeRequest<typename Act::SendGoalRequest, typename Act::SendGoalRequestType>(body, n,
                                                                                            strip);
          }
          if (pick == i + 1) {
            Decode<typename Act::SendGoalResponse, typename Act::SendGoalResponseType>(body, n);
          }
          if (pick == i + 2) {
            DecodeRequest<typename Act::GetResultRequest, typename Act::GetResultRequestType>(
                body, n, strip);
          }
          if (pick == i + 3) {
            Decode<typename Act::GetResultResponse, typename Act::GetResultResponseType>(body, n);
          }
          if (pick == i + 4) {
            Decode<typename Act::FeedbackMessage, typename Act::FeedbackMessageType>(body, n);
          }
          i += 5;
        };
        (one(act), ...);
      },
      wire::AllActions{});
  if (pick == i) DecodeRequest<wire::CancelRequest, wire::CancelRequestType>(body, n, strip);
  if (pick == i + 1) Decode<wire::CancelResponse, wire::CancelResponseType>(body, n);
  if (pick == i + 2) Decode<wire::StatusArray, wire::StatusArrayType>(body, n);
  return 0;
}
