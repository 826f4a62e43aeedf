#pragma once

// How a himm process joins DDS: a plain struct, so that the client, configuration and
// simulator headers need no Fast DDS header (himm/wire/dds.h turns it into a participant).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace himm::wire {

// DDS Security with an SROS2-layout keystore (docs/security.md): authentication (PKI-DH),
// access control (signed governance and permissions) and encryption (AES-GCM). The defaults
// come from the environment ROS 2 nodes read, so a himm process and an SROS2 node can use
// the same files.
struct SecurityOptions {
  // Turn DDS Security on. Default: $ROS_SECURITY_ENABLE is "true", else off.
  bool enable = false;
  // The keystore directory (deploy/himm-keystore create). Default: $ROS_SECURITY_KEYSTORE.
  std::string keystore;
  // This process's identity in it, e.g. "/himm/robots/tb4-02": the files are read from
  // <keystore>/enclaves<enclave>/. Default: $ROS_SECURITY_ENCLAVE.
  std::string enclave;
  // "Enforce": a missing or unusable security file is an error; "Permissive": the process
  // runs without security when its files are missing, and says so. Default:
  // $ROS_SECURITY_STRATEGY, else "Enforce".
  std::string strategy = "Enforce";

  // The options the SROS2 environment variables give.
  static SecurityOptions FromEnvironment();
  // <keystore>/enclaves<enclave>.
  std::string EnclaveDir() const;
};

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
  // Unicast discovery peers, "IP" or "IP:PORT" ("127.0.0.1"); empty = multicast
  // discovery. With the TCP transport, himmd's "IP:tcp_port". Default: none.
  std::vector<std::string> initial_peers;
  // "udp" (default), or "tcp" for WAN links and networks that carry no UDP: himmd listens on
  // tcp_port and clients connect to the initial_peers; no multicast, no UDP.
  std::string transport = "udp";
  // TCP: the port this participant listens on (himmd); 0 = it only connects (clients).
  // Default: 0.
  uint32_t tcp_port = 0;
  // Fast DDS Discovery Servers to discover through instead of multicast, "IP:PORT" (PORT
  // default 11811), each list position the server's id (`fastdds discovery -i ID`; an empty
  // entry skips an id), as in ROS_DISCOVERY_SERVER. Default: $ROS_DISCOVERY_SERVER
  // ("IP:PORT;IP:PORT"), else none (multicast discovery).
  std::vector<std::string> discovery_servers = DiscoveryServersFromEnvironment();
  // Link tuning for UDP over lossy or rate-limited links (docs/operations.md, "Slow and
  // lossy links"); the defaults suit a LAN and loopback.
  // UDP: the largest datagram this participant sends, in bytes (1000..65500); larger samples
  // go out in fragments of this size. Default: 65500, one datagram per 64 KB fragment. A
  // datagram above the path MTU travels as IP fragments and is lost whole when one of them
  // is, so on a lossy link use 1400: each DDS fragment fits one packet and a lost packet
  // costs one fragment to repair. Under DDS Security at least 16384: the authentication
  // handshake is not fragmented.
  uint32_t udp_max_message_bytes = 65500;
  // The most bytes per second this participant's service writers send together (a Fast DDS
  // flow controller; the writers then publish from its thread); 0 = no limit. Default: 0.
  // Set it somewhat below the narrowest link's rate where UDP crosses a rate-limited link:
  // a burst larger than the link's queue is dropped at the tail, and every loss waits for
  // a repair.
  uint64_t max_bytes_per_second = 0;
  // How often a reliable service writer with unacknowledged samples sends a heartbeat, the
  // message that makes readers ask for what they lost (1..60000 ms). Default: 100; Fast
  // DDS's own 3 s leaves a sample whose last fragment was lost waiting that long.
  uint32_t heartbeat_period_ms = 100;
  // himmd: how long a reply is held for a requester whose reply reader the reply writer has
  // not matched yet (0..60000 ms). A request can arrive before discovery has finished on
  // himmd's side — a client of another vendor sends as soon as it has matched himmd — and
  // a reply written then reaches no one (VOLATILE). Held replies go out the moment the
  // reader matches, or unmatched when the wait is over. Default: 2000; 0 writes at once.
  uint32_t reply_wait_ms = 2000;
  // Use the shared-memory transport for peers on the same host. Default: false. Fast DDS
  // 2.9's shared-memory ports do not survive a peer killed mid-transfer: after a kill -9
  // of himmd or of a client, later processes on the host can stay cut off until every one
  // of them restarts (docs/robustness.md). UDP on loopback costs about 0.2 ms per MB.
  bool shared_memory = false;
  // himmd: one answerer per domain and partition. himmd announces itself in discovery (host,
  // pid, database) and, for `server_discovery_ms` before it serves, looks for another himmd
  // on its domain and partition: one that started earlier makes it refuse to start, naming
  // it. With allow_other_servers (several himmd on purpose, each its own memory) both
  // serve and each logs event=other_server. Defaults: 1000 ms, false.
  uint32_t server_discovery_ms = 1000;
  bool allow_other_servers = false;
  // DDS Security. Default: from the SROS2 environment variables.
  SecurityOptions security = SecurityOptions::FromEnvironment();

  static int DefaultDomain();
  static std::vector<std::string> DiscoveryServersFromEnvironment();
};

// himmd's live views for ROS 2 tools (docs/ros2.md, "The fleet's memory in RViz"): an
// environment's map and object instances on /himm/views/<env>/{map,objects}, published once
// a reader of them appears, and from the start for `environments`.
struct ViewOptions {
  std::vector<std::string> environments;  // environment ids published from the start
  std::string frame = "map";              // the views' frame_id (REP 105's map frame)
  int period_ms = 1000;                   // how often a view is looked at for changes
};

// Robot identities (docs/security.md, "Ownership"). Under DDS Security a robot's signed
// permissions confine its endpoints to its own partition, "<partition>/robots/<robot id>"
// ("robots/<robot id>" when dds.partition is empty); himmd serves that partition of every
// robot besides dds.partition itself, and knows each request's robot by the partition its
// writer announced, which access control has checked against the robot's permissions.
std::string RobotPartition(std::string_view base, std::string_view robot_id);
// The robot id of a robot's enclave ".../robots/<id>"; empty for any other enclave.
std::string RobotOfEnclave(std::string_view enclave);
// The robot id that a writer's partitions prove under `base`: set when they are exactly
// one robot's partition, empty otherwise.
std::string RobotOfPartitions(std::string_view base, const std::vector<std::string>& partitions);
// The partitions of a client's endpoints: its robot partition when security is on and its
// enclave is a robot's, else dds.partition (none when empty).
std::vector<std::string> ClientPartitions(const DdsOptions& options);
// The partitions of himmd's endpoints: dds.partition (none when empty), and with security
// every robot partition below it.
std::vector<std::string> ServerPartitions(const DdsOptions& options);

}  // namespace himm::wire
