// libFuzzer target: every request and reply decoder himmd and libhimm_client use. The
// first byte picks one of the types (each service's request and reply) and, for requests,
// whether himmd reads the sample as an rmw_cyclonedds client's (its header taken off first);
// the rest is the serialized sample as it would arrive from DDS. The check plus the generated
// decoding must never crash, throw or allocate out of proportion to the input.

#include <cstdint>
#include <cstring>
#include <tuple>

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
  if (size < 1) return 0;
  constexpr size_t kServices = std::tuple_size_v<himm::wire::AllServices>;
  const size_t pick = data[0] % (2 * kServices);
  size_t i = 0;
  std::apply(
      [&](auto... svc) {
        auto one = [&](auto s) {
          using Svc = decltype(s);
          if (pick == 2 * i) {
            DecodeRequest<typename Svc::Request, typename Svc::RequestType>(
                data + 1, size - 1, (data[0] / (2 * kServices)) % 2 == 1);
          } else if (pick == 2 * i + 1) {
            Decode<typename Svc::Response, typename Svc::ResponseType>(data + 1, size - 1);
          }
          ++i;
        };
        (one(svc), ...);
      },
      himm::wire::AllServices{});
  return 0;
}
