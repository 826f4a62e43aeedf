#pragma once

// Samples of the himm wire types for tests and fuzzers: random well-formed CDR written from
// the layout tables (so it exercises every field the IDL has), and the Fast DDS type support
// of every request and reply, type-erased, to decode and re-encode them with the generated
// code.

#include <cstdint>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <memory>
#include <random>
#include <vector>

#include "himm/wire/cdr_check.h"

namespace himm::testing {

// A well-formed sample of `type`: 4-byte encapsulation header (little or big endian), every
// field filled at random, zero padding, sequences of 0..max_elements elements (within their
// IDL bound), strings of 0..max_elements * 4 printable characters.
std::vector<uint8_t> RandomCdr(const wire::CdrStruct& type, std::mt19937& rng, bool little,
                               uint32_t max_elements = 3);

// The generated type support of every request and reply of every service, and of every
// sample of every action (its services' requests and replies, feedback, status).
std::vector<std::unique_ptr<eprosima::fastdds::dds::TopicDataType>> AllServiceTypes();

// The bytes `type` (a generated or checked type support) writes for `msg`, encapsulation
// included.
template <typename Type, typename Msg>
std::vector<uint8_t> EncodeSample(Type& type, Msg& msg) {
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&msg)());
  if (!type.serialize(&msg, &payload)) return {};
  return {payload.data, payload.data + payload.length};
}

// Decodes `bytes` with the generated code of `type` and encodes the result again. Returns
// false when the generated code refused (or threw); otherwise `*out` holds the re-encoding.
bool DecodeAndEncode(eprosima::fastdds::dds::TopicDataType& type, const std::vector<uint8_t>& bytes,
                     std::vector<uint8_t>* out);

}  // namespace himm::testing
