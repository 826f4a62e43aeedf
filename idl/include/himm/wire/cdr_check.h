#pragma once

// Checks a serialized sample against the layout of its IDL type before anything decodes it.
//
// Fast CDR trusts what it reads: a sequence's declared length is checked against the bytes
// left but each element is allocated at its C++ size first (a Region is ~180 bytes, so every
// byte sent can cost 180), a bad boolean or encapsulation throws exceptions the generated
// code does not catch, and a string may carry NUL characters that later code truncates at.
// CheckCdr walks the bytes with the tables himm-cdr-schema generates from the IDL and refuses
// everything Fast CDR could choke on, so that decoding a sample that passed cannot throw and
// allocates no more than `CdrLimits::max_decoded_bytes`.
//
// Thread-safe: the tables are immutable and CheckCdr keeps no state.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "himm/common/status.h"

namespace himm::wire {

// The kinds of field the himm IDL uses.
enum class CdrKind : uint8_t {
  kBool,
  kInt8,
  kUint8,
  kInt32,
  kUint32,
  kInt64,
  kUint64,
  kFloat,
  kDouble,
  kString,
  kStruct,
};

struct CdrField {
  const char* name;
  CdrKind kind;
  bool sequence;       // sequence<kind>
  uint32_t bound;      // most elements of a bounded sequence; 0 = unbounded
  int32_t type;        // index into CdrStructs() when kind is kStruct, else -1
  uint32_t array = 0;  // elements of a fixed array kind[array] (no length on the wire); 0 = none
};

struct CdrStruct {
  const char* name;      // "himm_msgs::msg::Pose"
  uint32_t first_field;  // index into CdrFields()
  uint32_t field_count;
  size_t cpp_size;  // sizeof the generated C++ class: what one sequence element costs
};

// Every struct of the IDL, in declaration order; generated at build time.
std::span<const CdrStruct> CdrStructs();
std::span<const CdrField> CdrFields();

// The struct named `name`, either as the IDL spells it ("himm_msgs::srv::Recall_Request")
// or as ROS 2 registers it ("himm_msgs::srv::dds_::Recall_Request_"); nullptr when unknown.
const CdrStruct* FindCdrStruct(std::string_view name);

struct CdrLimits {
  // Largest serialized sample accepted, encapsulation included. Default: 64 MiB.
  size_t max_bytes = 64u << 20;
  // Most bytes decoding may allocate (sequence buffers at their C++ element size, string
  // characters). Default: 1 MiB plus 8 bytes per byte of the sample, set by CheckCdr when 0.
  size_t max_decoded_bytes = 0;
};

// Checks `payload` (a serialized sample with its 4-byte encapsulation header, CDR big or
// little endian) against `type`: alignment and bounds of every field, booleans 0 or 1,
// strings NUL-terminated UTF-8 with no NUL inside, sequence lengths within the bytes left and
// within their IDL bound, and the decoded size within the limit. Bytes after the last field
// are allowed (writers pad samples to four bytes).
// Returns OK; RESOURCE_EXHAUSTED when the sample or its decoded size is over a limit;
// INVALID_ARGUMENT naming the field and the problem otherwise.
Status CheckCdr(const CdrStruct& type, std::span<const uint8_t> payload,
                const CdrLimits& limits = {});

}  // namespace himm::wire
