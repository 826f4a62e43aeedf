#pragma once

// How a himm process joins DDS: a plain struct, so that the client, configuration and
// simulator headers need no Fast DDS header (himm/wire/dds.h turns it into a participant).

#include <cstdint>
#include <string>
#include <vector>

namespace himm::wire {

struct DdsOptions {
  // DDS domain. Default: $ROS_DOMAIN_ID, else 0.
  int domain = DefaultDomain();
  // DDS partition of every endpoint; servers and clients must agree. Default: none.
  std::string partition;
  // Shared-memory segment per participant. Default: 16 MiB (Fast DDS' 512 KiB default makes
  // image-sized samples crawl).
  uint32_t shm_segment_bytes = 16u << 20;
  // UDP socket send and receive buffers. Default: 4 MiB.
  uint32_t socket_buffer_bytes = 4u << 20;
  // Network interfaces to use (addresses); empty = all. Default: all.
  std::vector<std::string> interfaces;
  // Unicast discovery peers ("127.0.0.1"); empty = multicast discovery. Default: none.
  std::vector<std::string> initial_peers;
  // Use the shared-memory transport for peers on the same host. Default: false. Fast DDS
  // 2.9's shared-memory ports do not survive a peer killed mid-transfer: after a kill -9
  // of himmd or of a client, later processes on the host can stay cut off until every one
  // of them restarts (docs/robustness.md). UDP on loopback costs about 0.2 ms per MB.
  bool shared_memory = false;

  static int DefaultDomain();
};

}  // namespace himm::wire
