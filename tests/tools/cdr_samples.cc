#include "cdr_samples.h"

#include <algorithm>
#include <tuple>

#include "himm/wire/actions.h"
#include "himm/wire/services.h"

namespace himm::testing {
namespace {

using wire::CdrField;
using wire::CdrKind;
using wire::CdrStruct;

class Writer {
 public:
  Writer(std::mt19937& rng, bool little, uint32_t max_elements)
      : rng_(rng), little_(little), max_elements_(max_elements) {}

  std::vector<uint8_t> Sample(const CdrStruct& type) {
    out_ = {0, static_cast<uint8_t>(little_ ? 1 : 0), 0, 0};
    Struct(type);
    return std::move(out_);
  }

 private:
  size_t Pos() const { return out_.size() - 4; }
  void Align(size_t n) {
    while (Pos() % n != 0) out_.push_back(0);
  }
  void Put(uint64_t v, size_t n) {
    Align(n);
    for (size_t i = 0; i < n; ++i) {
      const size_t shift = 8 * (little_ ? i : n - 1 - i);
      out_.push_back(static_cast<uint8_t>(v >> shift));
    }
  }
  uint64_t Bits() { return (uint64_t{rng_()} << 32) | rng_(); }
  uint32_t Count(uint32_t bound) {
    const uint32_t most = bound == 0 ? max_elements_ : std::min(bound, max_elements_);
    return static_cast<uint32_t>(rng_() % (most + 1));
  }

  void Value(const CdrField& f) {
    switch (f.kind) {
      case CdrKind::kBool:
        out_.push_back(static_cast<uint8_t>(rng_() & 1));
        break;
      case CdrKind::kInt8:
      case CdrKind::kUint8:
        out_.push_back(static_cast<uint8_t>(rng_()));
        break;
      case CdrKind::kInt32:
      case CdrKind::kUint32:
      case CdrKind::kFloat:
        Put(rng_(), 4);
        break;
      case CdrKind::kInt64:
      case CdrKind::kUint64:
      case CdrKind::kDouble:
        Put(Bits(), 8);
        break;
      case CdrKind::kString: {
        const uint32_t chars = Count(0) * 4;
        Put(chars + 1, 4);
        for (uint32_t i = 0; i < chars; ++i)
          out_.push_back(static_cast<uint8_t>('a' + rng_() % 26));
        out_.push_back(0);
        break;
      }
      case CdrKind::kStruct:
        Struct(wire::CdrStructs()[static_cast<size_t>(f.type)]);
        break;
    }
  }

  void Struct(const CdrStruct& s) {
    for (uint32_t i = 0; i < s.field_count; ++i) {
      const CdrField& f = wire::CdrFields()[s.first_field + i];
      if (!f.sequence) {
        for (uint32_t k = 0; k < std::max<uint32_t>(f.array, 1); ++k) Value(f);
        continue;
      }
      const uint32_t n = Count(f.bound);
      Put(n, 4);
      for (uint32_t k = 0; k < n; ++k) Value(f);
    }
  }

  std::mt19937& rng_;
  bool little_;
  uint32_t max_elements_;
  std::vector<uint8_t> out_;
};

}  // namespace

std::vector<uint8_t> RandomCdr(const CdrStruct& type, std::mt19937& rng, bool little,
                               uint32_t max_elements) {
  return Writer(rng, little, max_elements).Sample(type);
}

std::vector<std::unique_ptr<eprosima::fastdds::dds::TopicDataType>> AllServiceTypes() {
  std::vector<std::unique_ptr<eprosima::fastdds::dds::TopicDataType>> types;
  std::apply(
      [&types](auto... svc) {
        (types.push_back(std::make_unique<typename decltype(svc)::RequestType>()), ...);
        (types.push_back(std::make_unique<typename decltype(svc)::ResponseType>()), ...);
      },
      wire::AllServices{});
  std::apply(
      [&types](auto... act) {
        (types.push_back(std::make_unique<typename decltype(act)::SendGoalRequestType>()), ...);
        (types.push_back(std::make_unique<typename decltype(act)::SendGoalResponseType>()), ...);
        (types.push_back(std::make_unique<typename decltype(act)::GetResultRequestType>()), ...);
        (types.push_back(std::make_unique<typename decltype(act)::GetResultResponseType>()), ...);
        (types.push_back(std::make_unique<typename decltype(act)::FeedbackMessageType>()), ...);
      },
      wire::AllActions{});
  types.push_back(std::make_unique<wire::CancelRequestType>());
  types.push_back(std::make_unique<wire::CancelResponseType>());
  types.push_back(std::make_unique<wire::StatusArrayType>());
  return types;
}

bool DecodeAndEncode(eprosima::fastdds::dds::TopicDataType& type, const std::vector<uint8_t>& bytes,
                     std::vector<uint8_t>* out) {
  eprosima::fastrtps::rtps::SerializedPayload_t in(static_cast<uint32_t>(bytes.size()));
  std::copy(bytes.begin(), bytes.end(), in.data);
  in.length = static_cast<uint32_t>(bytes.size());
  void* data = type.createData();
  bool ok = false;
  try {
    ok = type.deserialize(&in, data);
  } catch (...) {
    ok = false;
  }
  if (ok) {
    eprosima::fastrtps::rtps::SerializedPayload_t again(type.getSerializedSizeProvider(data)());
    ok = type.serialize(data, &again);
    out->assign(again.data, again.data + again.length);
  }
  type.deleteData(data);
  return ok;
}

}  // namespace himm::testing
