#include "himm/wire/cdr_check.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "himm/common/text.h"

namespace himm::wire {
namespace {

constexpr size_t kEncapsulationBytes = 4;
// Heap bytes a std::string holds beyond its object: none up to the small-string capacity.
constexpr size_t kSmallString = 15;

size_t WireSize(CdrKind kind) {
  switch (kind) {
    case CdrKind::kBool:
    case CdrKind::kInt8:
    case CdrKind::kUint8:
      return 1;
    case CdrKind::kInt32:
    case CdrKind::kUint32:
    case CdrKind::kFloat:
      return 4;
    case CdrKind::kInt64:
    case CdrKind::kUint64:
    case CdrKind::kDouble:
      return 8;
    case CdrKind::kString:
    case CdrKind::kStruct:
      break;
  }
  return 0;
}

size_t CppSize(const CdrField& f) {
  switch (f.kind) {
    case CdrKind::kString:
      return sizeof(std::string);
    case CdrKind::kStruct:
      return CdrStructs()[static_cast<size_t>(f.type)].cpp_size;
    default:
      return WireSize(f.kind);
  }
}

// Fewest wire bytes one value of the field's element type takes, ignoring alignment: what a
// declared sequence length is held against.
size_t MinWireSize(const CdrField& f);

size_t MinStructSize(const CdrStruct& s) {
  size_t n = 0;
  for (uint32_t i = 0; i < s.field_count; ++i) {
    const CdrField& f = CdrFields()[s.first_field + i];
    n += f.sequence ? 4 : MinWireSize(f) * std::max<uint32_t>(f.array, 1);
  }
  return n;
}

size_t MinWireSize(const CdrField& f) {
  switch (f.kind) {
    case CdrKind::kString:
      return 4;  // a zero length; Fast CDR reads it as the empty string
    case CdrKind::kStruct:
      return MinStructSize(CdrStructs()[static_cast<size_t>(f.type)]);
    default:
      return WireSize(f.kind);
  }
}

// One pass over a sample. Positions are relative to the end of the encapsulation header,
// which is where CDR alignment starts.
class Walker {
 public:
  Walker(const uint8_t* body, size_t size, bool little, size_t max_decoded)
      : body_(body), size_(size), little_(little), max_decoded_(max_decoded) {}

  Status Struct(const CdrStruct& s) {
    for (uint32_t i = 0; i < s.field_count; ++i) {
      const CdrField& f = CdrFields()[s.first_field + i];
      path_.push_back(f.name);
      HIMM_RETURN_IF_ERROR(f.sequence ? Sequence(f) : f.array != 0 ? Array(f) : Value(f));
      path_.pop_back();
    }
    return Status::Ok();
  }

 private:
  std::string Path() const {
    std::string p;
    for (const std::string& part : path_) {
      if (!p.empty() && part.front() != '[') p += '.';
      p += part;
    }
    return p;
  }

  Status Error(const std::string& what) const {
    return Status::InvalidArgument("malformed CDR at byte " +
                                   std::to_string(pos_ + kEncapsulationBytes) + ", field " +
                                   Path() + ": " + what);
  }

  bool Align(size_t n) {
    const size_t aligned = (pos_ + n - 1) / n * n;
    if (aligned > size_) return false;
    pos_ = aligned;
    return true;
  }

  size_t Left() const { return size_ - pos_; }

  Status ReadU32(uint32_t* v) {
    if (!Align(4) || Left() < 4) return Error("ends inside a 4-byte length");
    const uint8_t* p = body_ + pos_;
    *v = little_
             ? (uint32_t{p[0]} | uint32_t{p[1]} << 8 | uint32_t{p[2]} << 16 | uint32_t{p[3]} << 24)
             : (uint32_t{p[3]} | uint32_t{p[2]} << 8 | uint32_t{p[1]} << 16 | uint32_t{p[0]} << 24);
    pos_ += 4;
    return Status::Ok();
  }

  Status Charge(size_t bytes) {
    decoded_ += bytes;
    if (decoded_ > max_decoded_) {
      return Status::ResourceExhausted("sample would decode into more than " +
                                       std::to_string(max_decoded_) + " bytes (field " + Path() +
                                       "); its declared lengths are out of proportion to its size");
    }
    return Status::Ok();
  }

  Status String() {
    uint32_t length = 0;
    HIMM_RETURN_IF_ERROR(ReadU32(&length));
    if (length == 0) return Status::Ok();
    if (length > Left()) {
      return Error("string of " + std::to_string(length) + " bytes but only " +
                   std::to_string(Left()) + " remain");
    }
    const uint8_t* chars = body_ + pos_;
    if (chars[length - 1] != 0) return Error("string is not NUL-terminated");
    if (std::memchr(chars, 0, length - 1) != nullptr) return Error("string holds a NUL character");
    const std::string_view text(reinterpret_cast<const char*>(chars), length - 1);
    if (const auto bad = FirstInvalidUtf8(text)) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02x", chars[*bad]);
      return Error(std::string("text is not UTF-8 (byte ") + hex + " at offset " +
                   std::to_string(*bad) + " of the string)");
    }
    pos_ += length;
    return Charge(length - 1 > kSmallString ? length : 0);
  }

  Status Value(const CdrField& f) {
    switch (f.kind) {
      case CdrKind::kString:
        return String();
      case CdrKind::kStruct:
        return Struct(CdrStructs()[static_cast<size_t>(f.type)]);
      case CdrKind::kBool:
        if (Left() < 1) return Error("ends before the boolean");
        if (body_[pos_] > 1) {
          return Error("boolean byte is " + std::to_string(body_[pos_]) + ", not 0 or 1");
        }
        ++pos_;
        return Status::Ok();
      default: {
        const size_t n = WireSize(f.kind);
        if (!Align(n) || Left() < n) return Error("ends inside the value");
        pos_ += n;
        return Status::Ok();
      }
    }
  }

  // A fixed array: its elements one after the other, with no length before them.
  Status Array(const CdrField& f) {
    for (uint32_t i = 0; i < f.array; ++i) {
      path_.push_back("[" + std::to_string(i) + "]");
      HIMM_RETURN_IF_ERROR(Value(f));
      path_.pop_back();
    }
    return Status::Ok();
  }

  Status Sequence(const CdrField& f) {
    uint32_t count = 0;
    HIMM_RETURN_IF_ERROR(ReadU32(&count));
    if (f.bound != 0 && count > f.bound) {
      return Error("sequence of " + std::to_string(count) + " elements, over its bound of " +
                   std::to_string(f.bound));
    }
    if (count == 0) return Status::Ok();
    const size_t min_size = MinWireSize(f);
    if (static_cast<uint64_t>(count) * min_size > Left()) {
      return Error("sequence claims " + std::to_string(count) + " elements of at least " +
                   std::to_string(min_size) + " bytes but only " + std::to_string(Left()) +
                   " bytes remain");
    }
    HIMM_RETURN_IF_ERROR(Charge(static_cast<size_t>(count) * CppSize(f)));
    if (f.kind == CdrKind::kBool) {
      for (uint32_t i = 0; i < count; ++i) {
        if (body_[pos_ + i] > 1) return Error("boolean byte is not 0 or 1");
      }
    }
    if (f.kind != CdrKind::kString && f.kind != CdrKind::kStruct) {
      const size_t n = WireSize(f.kind);
      if (!Align(n) || Left() < count * n) return Error("sequence ends early");
      pos_ += count * n;
      return Status::Ok();
    }
    for (uint32_t i = 0; i < count; ++i) {
      path_.push_back("[" + std::to_string(i) + "]");
      HIMM_RETURN_IF_ERROR(Value(f));
      path_.pop_back();
    }
    return Status::Ok();
  }

  const uint8_t* body_;
  size_t size_;
  bool little_;
  size_t max_decoded_;
  size_t pos_ = 0;
  size_t decoded_ = 0;
  std::vector<std::string> path_;
};

}  // namespace

const CdrStruct* FindCdrStruct(std::string_view name) {
  // ROS 2 naming: "<pkg>::<kind>::dds_::<Type>_".
  std::string plain(name);
  if (const auto dds = plain.find("::dds_::"); dds != std::string::npos && plain.back() == '_') {
    plain = plain.substr(0, dds) + "::" + plain.substr(dds + 8, plain.size() - dds - 9);
  }
  for (const CdrStruct& s : CdrStructs()) {
    if (plain == s.name) return &s;
  }
  return nullptr;
}

Status CheckCdr(const CdrStruct& type, std::span<const uint8_t> payload, const CdrLimits& limits) {
  if (payload.size() > limits.max_bytes) {
    return Status::ResourceExhausted("sample is " + std::to_string(payload.size()) +
                                     " bytes, over the limit of " +
                                     std::to_string(limits.max_bytes) + " for " + type.name);
  }
  if (payload.size() < kEncapsulationBytes) {
    return Status::InvalidArgument("sample of " + std::to_string(payload.size()) +
                                   " bytes has no CDR encapsulation header");
  }
  // Classic CDR only: {0x00, 0x00} big endian, {0x00, 0x01} little endian.
  if (payload[0] != 0 || payload[1] > 1) {
    char kind[16];
    std::snprintf(kind, sizeof kind, "0x%02x%02x", payload[0], payload[1]);
    return Status::InvalidArgument(std::string("encapsulation kind ") + kind +
                                   " is not plain CDR (0x0000 or 0x0001)");
  }
  const size_t max_decoded = limits.max_decoded_bytes != 0 ? limits.max_decoded_bytes
                                                           : (size_t{1} << 20) + 8 * payload.size();
  Walker walker(payload.data() + kEncapsulationBytes, payload.size() - kEncapsulationBytes,
                payload[1] == 1, max_decoded);
  return walker.Struct(type).WithContext(type.name);
}

}  // namespace himm::wire

namespace himm::wire {
namespace {
thread_local Status t_decode_error;
}  // namespace

namespace internal {
void SetDecodeError(Status status) { t_decode_error = std::move(status); }
}  // namespace internal

Status TakeDecodeError() { return std::exchange(t_decode_error, Status::Ok()); }

}  // namespace himm::wire
