#pragma once

// The serialized size of a service's request and reply, as Fast DDS puts them on the wire:
// what the raw echo (raw_echo.h) repeats to measure the transport under a himm call.

#include <cstddef>
#include <utility>

namespace himm::bench {

template <typename Svc>
std::pair<size_t, size_t> WireSizes(const typename Svc::Query& query,
                                    const typename Svc::Reply& reply) {
  typename Svc::Request req;
  typename Svc::Response rep;
  Svc::Encode(query, &req);
  Svc::Encode(reply, &rep);
  typename Svc::RequestType req_type;
  typename Svc::ResponseType rep_type;
  return {req_type.getSerializedSizeProvider(&req)(), rep_type.getSerializedSizeProvider(&rep)()};
}

}  // namespace himm::bench
