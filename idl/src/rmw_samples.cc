#include "himm/wire/rmw_samples.h"

#include <string_view>

namespace himm::wire {

bool IsRmwCycloneClient(std::span<const uint8_t> user_data) {
  const std::string_view text(reinterpret_cast<const char*>(user_data.data()), user_data.size());
  // "clientid=<id>;" first, or after another "key=value;" entry.
  return text.starts_with("clientid=") || text.find(";clientid=") != std::string_view::npos;
}

namespace internal {
namespace {

// The encapsulation's second byte: 1 for little-endian CDR, 0 for big-endian.
bool LittleEndian(const uint8_t* payload) { return (payload[1] & 1) != 0; }

uint64_t Load(const uint8_t* p, bool little) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= uint64_t{p[little ? i : 7 - i]} << (8 * i);
  return v;
}

void Store(uint64_t v, uint8_t* p, bool little) {
  for (int i = 0; i < 8; ++i) p[little ? i : 7 - i] = static_cast<uint8_t>(v >> (8 * i));
}

}  // namespace

RmwCycloneHeader ReadRmwHeader(const uint8_t* payload) {
  const bool little = LittleEndian(payload);
  return {Load(payload + 4, little), static_cast<int64_t>(Load(payload + 12, little))};
}

void WriteRmwHeader(const RmwCycloneHeader& h, uint8_t* payload) {
  const bool little = LittleEndian(payload);
  Store(h.guid, payload + 4, little);
  Store(static_cast<uint64_t>(h.seq), payload + 12, little);
}

}  // namespace internal
}  // namespace himm::wire
