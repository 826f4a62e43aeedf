#include "himm/wire/dds.h"
#include "himm/common/mutex.h"

#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastdds/rtps/transport/TCPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>
#include <spdlog/spdlog.h>
#include <fastdds/rtps/flowcontrol/FlowControllerDescriptor.hpp>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/topic/IContentFilter.hpp>
#include <fastdds/dds/topic/IContentFilterFactory.hpp>
#include <filesystem>
#include <iostream>
#include <tuple>
#include <utility>

namespace himm::wire {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using eprosima::fastrtps::types::ReturnCode_t;

namespace {

// Accepts samples whose serialized payload starts with a CDR string equal to client_id_.
class ClientIdFilter final : public dds::IContentFilter {
 public:
  explicit ClientIdFilter(std::string client_id) : client_id_(std::move(client_id)) {}
  void set(std::string client_id) { client_id_ = std::move(client_id); }

  bool evaluate(const SerializedPayload& payload, const FilterSampleInfo& /*info*/,
                const eprosima::fastrtps::rtps::GUID_t& /*reader*/) const override {
    return ReplyIsFor(payload.data, payload.length, client_id_);
  }

 private:
  std::string client_id_;
};

class ClientIdFilterFactory final : public dds::IContentFilterFactory {
 public:
  ReturnCode_t create_content_filter(const char* /*filter_class_name*/, const char* /*type_name*/,
                                     const dds::TopicDataType* /*data_type*/,
                                     const char* filter_expression,
                                     const ParameterSeq& filter_parameters,
                                     dds::IContentFilter*& filter_instance) override {
    if (filter_expression != nullptr &&
        std::strcmp(filter_expression, kClientIdFilterExpression) != 0) {
      return ReturnCode_t::RETCODE_BAD_PARAMETER;
    }
    if (filter_parameters.length() != 1) return ReturnCode_t::RETCODE_BAD_PARAMETER;
    std::string value = filter_parameters[0];
    if (value.size() >= 2 && value.front() == '\'' && value.back() == '\'') {
      value = value.substr(1, value.size() - 2);
    }
    if (filter_instance != nullptr) {
      static_cast<ClientIdFilter*>(filter_instance)->set(std::move(value));
    } else {
      filter_instance = new ClientIdFilter(std::move(value));
    }
    return ReturnCode_t::RETCODE_OK;
  }

  ReturnCode_t delete_content_filter(const char* /*filter_class_name*/,
                                     dds::IContentFilter* filter_instance) override {
    delete static_cast<ClientIdFilter*>(filter_instance);
    return ReturnCode_t::RETCODE_OK;
  }
};

ClientIdFilterFactory& FilterFactory() {
  static ClientIdFilterFactory factory;
  return factory;
}

// Fast DDS's own log, on stderr as key=value lines like himm's (stdout stays for --json).
// Under DDS Security, access control refusing a remote participant's permissions or one of
// its endpoints is an audit line (event=authentication_refused, event=denied); a client whose own
// permissions refuse a service's topics reports PERMISSION_DENIED for it, and Fast DDS's errors
// about that refusal are left out. Everything else is kept.
class StderrLog final : public eprosima::fastdds::dds::LogConsumer {
 public:
  void Consume(const eprosima::fastdds::dds::Log::Entry& e) override {
    using Kind = eprosima::fastdds::dds::Log::Kind;
    const std::string_view m = e.message;
    const char* level = e.kind == Kind::Error ? "error" : e.kind == Kind::Warning ? "warn" : "info";
    const char* event = "fastdds";
    if (secured_.load()) {
      if (m.find("Error checking create remote") != std::string_view::npos) {
        level = "warn";
        event = "denied source=access_control";
      } else if (m.find("Error validating remote permissions") != std::string_view::npos) {
        // Permissions not signed by this process's permissions CA (e.g. a revoked identity).
        level = "warn";
        event = "authentication_refused source=access_control";
      } else if (m.find("topic not found in allow rule") != std::string_view::npos ||
                 m.find("Error checking creation of local") != std::string_view::npos ||
                 m.find("Problem creating associated") != std::string_view::npos) {
        return;
      }
    }
    std::string text(m);
    for (char& c : text) {
      if (c == '"' || c == '\n') c = '\'';
    }
    MutexLock lock(mu_);
    std::cerr << "ts=" << e.timestamp << " level=" << level << " event=" << event
              << " category=" << (e.context.category != nullptr ? e.context.category : "")
              << " message=\"" << text << "\"\n";
  }

  // Set once a participant of this process uses DDS Security: only then are refused topics
  // expected, and their errors left out.
  static inline std::atomic<bool> secured_{false};

 private:
  Mutex mu_;
};

void RouteFastDdsLog() {
  static std::once_flag once;
  std::call_once(once, [] {
    using eprosima::fastdds::dds::Log;
    Log::ClearConsumers();
    Log::RegisterConsumer(std::make_unique<StderrLog>());
  });
}

// The DDS Security properties of an enclave: PKI-DH, Access-Permissions and AES-GCM-GMAC
// with the enclave's files. FAILED_PRECONDITION names a file that is missing.
Status AddSecurity(const SecurityOptions& sec, dds::DomainParticipantQos& qos) {
  if (sec.keystore.empty() || sec.enclave.empty()) {
    return Status::FailedPrecondition(
        "security is on but no keystore or enclave is set (security.keystore and "
        "security.enclave, or ROS_SECURITY_KEYSTORE and ROS_SECURITY_ENCLAVE)");
  }
  std::error_code ec;
  const std::filesystem::path dir = std::filesystem::absolute(sec.EnclaveDir(), ec);
  const std::pair<const char*, const char*> files[] = {
      {"dds.sec.auth.builtin.PKI-DH.identity_ca", "identity_ca.cert.pem"},
      {"dds.sec.auth.builtin.PKI-DH.identity_certificate", "cert.pem"},
      {"dds.sec.auth.builtin.PKI-DH.private_key", "key.pem"},
      {"dds.sec.access.builtin.Access-Permissions.permissions_ca", "permissions_ca.cert.pem"},
      {"dds.sec.access.builtin.Access-Permissions.governance", "governance.p7s"},
      {"dds.sec.access.builtin.Access-Permissions.permissions", "permissions.p7s"},
  };
  auto& props = qos.properties().properties();
  props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
  for (const auto& [property, file] : files) {
    const std::filesystem::path path = dir / file;
    if (!std::filesystem::is_regular_file(path, ec)) {
      return Status::FailedPrecondition("enclave " + sec.enclave + ": " + path.string() +
                                        " is missing (deploy/himm-keystore add)");
    }
    props.emplace_back(property, "file://" + path.string());
  }
  return Status::Ok();
}

// "IP" or "IP:PORT" as a unicast locator of the transport (PORT default_port if left out).
Result<eprosima::fastrtps::rtps::Locator_t> PeerLocator(const std::string& peer, bool tcp,
                                                        uint32_t default_port = 0) {
  const size_t colon = peer.rfind(':');
  const std::string ip = peer.substr(0, colon);
  uint32_t port = default_port;
  if (colon != std::string::npos) {
    char* end = nullptr;
    const long p = std::strtol(peer.c_str() + colon + 1, &end, 10);
    if (end == peer.c_str() + colon + 1 || *end != '\0' || p < 1 || p > 65535) {
      return Status::InvalidArgument("DDS address '" + peer + "' is not IP or IP:PORT");
    }
    port = static_cast<uint32_t>(p);
  }
  rtps::Locator_t loc;
  loc.kind = tcp ? LOCATOR_KIND_TCPv4 : LOCATOR_KIND_UDPv4;
  if (!rtps::IPLocator::isIPv4(ip) || !rtps::IPLocator::setIPv4(loc, ip)) {
    return Status::InvalidArgument("DDS address '" + peer + "' is not an IPv4 address");
  }
  if (tcp && port == 0) {
    return Status::InvalidArgument("TCP peer '" + peer +
                                   "' needs the port himmd listens on "
                                   "(IP:PORT, dds.tcp_port)");
  }
  if (tcp) {
    rtps::IPLocator::setPhysicalPort(loc, static_cast<uint16_t>(port));
  } else {
    loc.port = port;
  }
  return loc;
}

// Makes the participant a discovery client of `servers` ("IP:PORT", the position is the id).
Status AddDiscoveryServers(const std::vector<std::string>& servers,
                           dds::DomainParticipantQos& qos) {
  auto& discovery = qos.wire_protocol().builtin.discovery_config;
  for (size_t id = 0; id < servers.size(); ++id) {
    const std::string& entry = servers[id];
    if (entry.empty()) continue;
    eprosima::fastdds::rtps::RemoteServerAttributes server;
    HIMM_ASSIGN_OR_RETURN(eprosima::fastrtps::rtps::Locator_t locator,
                          PeerLocator(entry, /*tcp=*/false, /*default_port=*/11811));
    server.metatrafficUnicastLocatorList.push_back(locator);
    if (!eprosima::fastdds::rtps::get_server_client_default_guidPrefix(static_cast<int>(id),
                                                                       server.guidPrefix)) {
      return Status::InvalidArgument("discovery server id " + std::to_string(id) +
                                     " is out of range");
    }
    discovery.m_DiscoveryServers.push_back(server);
  }
  if (!discovery.m_DiscoveryServers.empty()) {
    discovery.discoveryProtocol = eprosima::fastrtps::rtps::DiscoveryProtocol_t::CLIENT;
  }
  return Status::Ok();
}

}  // namespace

bool ReplyIsFor(const uint8_t* data, uint32_t length, std::string_view client_id) {
  // 4-byte encapsulation header (byte 1 holds the endianness), then the uint32 length and
  // the characters including the terminating NUL.
  if (data == nullptr || length < 8) return false;
  const bool little = (data[1] & 1) != 0;
  const uint8_t* p = data + 4;
  const uint32_t len =
      little ? (uint32_t{p[0]} | uint32_t{p[1]} << 8 | uint32_t{p[2]} << 16 | uint32_t{p[3]} << 24)
             : (uint32_t{p[3]} | uint32_t{p[2]} << 8 | uint32_t{p[1]} << 16 | uint32_t{p[0]} << 24);
  if (len == 0 || len > length - 8) return false;
  const size_t chars = len - 1;  // without the NUL
  return chars == client_id.size() && std::memcmp(data + 8, client_id.data(), chars) == 0;
}

namespace {

// The flow controller of max_bytes_per_second, shared by a participant's service writers;
// its budget is handed out every kFlowPeriodMs, so bursts stay within a link queue's depth.
constexpr const char* kLinkFlowController = "himm_link";
constexpr uint64_t kFlowPeriodMs = 10;
// Without a link limit, replies still go through a flow controller: Fast DDS 2.9 sizes a
// fragment by the writer's flow controller and the transport's largest message and leaves no
// room for the inline QoS it adds for writer-side filtered readers (a 16-byte signature per
// matched filter), so with two or more clients matched a reply that goes out in fragments
// never fits its message ("Buffer too small") and is never sent (docs/robustness.md). A
// period's budget of a message less kFilterInfoSlack keeps every fragment that much smaller.
constexpr const char* kReplyFlowController = "himm_replies";

// The flow controller replies go through: the link's when it has a limit, else the replies'.
const char* ReplyFlowController(const DdsOptions& o) {
  return o.max_bytes_per_second > 0 ? kLinkFlowController : kReplyFlowController;
}

// The room left in each message for the filter information: 8 KiB (500 filtered readers), a
// quarter of the message below 32 KiB (1400-byte datagrams: 21 readers).
uint32_t FilterInfoSlack(uint32_t max_message) { return std::min<uint32_t>(8192, max_message / 4); }

// How `bytes_per_second` (0: as fast as the budget allows, one budget a millisecond) is paced
// so that no period's budget is larger than a fragment may be.
std::pair<uint64_t, int32_t> FragmentSafePace(uint64_t bytes_per_second, uint32_t max_message) {
  const uint64_t cap = max_message - FilterInfoSlack(max_message);
  if (bytes_per_second == 0) return {1, static_cast<int32_t>(cap)};
  uint64_t period = kFlowPeriodMs;
  if (bytes_per_second * period / 1000 > cap)
    period = std::max<uint64_t>(1, cap * 1000 / bytes_per_second);
  const uint64_t bytes = std::clamp<uint64_t>(bytes_per_second * period / 1000, 1, cap);
  return {period, static_cast<int32_t>(bytes)};
}
constexpr uint32_t kSecureMinMessageBytes = 16384;

Status CheckLinkTuning(const DdsOptions& o) {
  if (o.udp_max_message_bytes < 1000 || o.udp_max_message_bytes > 65500) {
    return Status::InvalidArgument("dds.udp_max_message_bytes " +
                                   std::to_string(o.udp_max_message_bytes) +
                                   " is outside 1000..65500 (1400 fits a 1500-byte MTU)");
  }
  // The DDS Security handshake (certificates, signed permissions) travels on builtin
  // writers that do not fragment: below about 9 KB datagrams it never completes.
  if (o.security.enable && o.transport == "udp" &&
      o.udp_max_message_bytes < kSecureMinMessageBytes) {
    return Status::InvalidArgument(
        "dds.udp_max_message_bytes " + std::to_string(o.udp_max_message_bytes) + " is below " +
        std::to_string(kSecureMinMessageBytes) +
        ", the least DDS Security's unfragmented handshake needs; pace the writers with "
        "dds.max_bytes_per_second instead");
  }
  if (o.max_bytes_per_second * kFlowPeriodMs / 1000 > uint64_t{INT32_MAX}) {
    return Status::InvalidArgument("dds.max_bytes_per_second " +
                                   std::to_string(o.max_bytes_per_second) +
                                   " is above 214748364700 (0 = no limit)");
  }
  if (o.heartbeat_period_ms < 1 || o.heartbeat_period_ms > 60000) {
    return Status::InvalidArgument("dds.heartbeat_period_ms " +
                                   std::to_string(o.heartbeat_period_ms) + " is outside 1..60000");
  }
  if (o.reply_wait_ms > 60000) {
    return Status::InvalidArgument("dds.reply_wait_ms " + std::to_string(o.reply_wait_ms) +
                                   " is outside 0..60000");
  }
  return Status::Ok();
}

}  // namespace

namespace {

constexpr const char* kAnnounceHost = "himm.server.host";
constexpr const char* kAnnouncePid = "himm.server.pid";
constexpr const char* kAnnounceDatabase = "himm.server.database";
constexpr const char* kAnnouncePartition = "himm.server.partition";
constexpr const char* kAnnounceStarted = "himm.server.started_ns";

int64_t ParseInt64(const std::string& s) {
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  return end != nullptr && *end == '\0' ? static_cast<int64_t>(v) : 0;
}

}  // namespace

std::string ServerAnnouncement::Describe() const {
  return "host " + host + " pid " + std::to_string(pid) + " database " + database;
}

bool ServerDirectory::Discovered(const rtps::ParticipantDiscoveryInfo& info) {
  const rtps::GuidPrefix_t prefix = info.info.m_guid.guidPrefix;
  MutexLock lock(mu_);
  if (info.status == rtps::ParticipantDiscoveryInfo::REMOVED_PARTICIPANT ||
      info.status == rtps::ParticipantDiscoveryInfo::DROPPED_PARTICIPANT) {
    servers_.erase(prefix);
    return false;
  }
  ServerAnnouncement a;
  bool himmd = false;
  for (const auto& p : info.info.m_properties) {
    const std::string key = p.first(), value = p.second();
    if (key == kAnnounceHost) {
      a.host = value;
      himmd = true;
    } else if (key == kAnnouncePid) {
      a.pid = ParseInt64(value);
    } else if (key == kAnnounceDatabase) {
      a.database = value;
    } else if (key == kAnnouncePartition) {
      a.partition = value;
    } else if (key == kAnnounceStarted) {
      a.started_ns = ParseInt64(value);
    }
  }
  if (!himmd) return false;
  // One database is served by one himmd at a time (its lock file): an older announcement of
  // the same host and database is a himmd that was killed and restarted, whose lease has not
  // run out yet.
  std::erase_if(servers_, [&](const auto& entry) {
    const ServerAnnouncement& o = entry.second;
    return entry.first != prefix && o.host == a.host && o.database == a.database &&
           o.started_ns <= a.started_ns;
  });
  return servers_.insert_or_assign(prefix, std::move(a)).second;
}

std::vector<ServerAnnouncement> ServerDirectory::InPartition(const std::string& partition) const {
  MutexLock lock(mu_);
  std::vector<ServerAnnouncement> out;
  for (const auto& [prefix, a] : servers_) {
    if (a.partition == partition) out.push_back(a);
  }
  return out;
}

namespace {

// The transports of `o` (UDP or TCP, shared memory beside UDP) and its link's flow
// controller into `qos`.
Status AddTransports(const DdsOptions& o, dds::DomainParticipantQos& qos) {
  qos.transport().use_builtin_transports = false;
  const bool tcp = o.transport == "tcp";
  if (!tcp && o.transport != "udp") {
    return Status::InvalidArgument("DDS transport '" + o.transport + "' is neither udp nor tcp");
  }
  if (o.shared_memory && !tcp) {
    auto shm = std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>();
    shm->segment_size(o.shm_segment_bytes);
    qos.transport().user_transports.push_back(shm);
  }
  uint32_t max_message = o.udp_max_message_bytes;
  if (tcp) {
    auto t = std::make_shared<eprosima::fastdds::rtps::TCPv4TransportDescriptor>();
    max_message = t->maxMessageSize;
    t->sendBufferSize = o.socket_buffer_bytes;
    t->receiveBufferSize = o.socket_buffer_bytes;
    t->interfaceWhiteList = o.interfaces;
    if (o.tcp_port > 65535) {
      return Status::InvalidArgument("dds.tcp_port " + std::to_string(o.tcp_port) +
                                     " is outside 0..65535");
    }
    if (o.tcp_port != 0) t->add_listener_port(static_cast<uint16_t>(o.tcp_port));
    qos.transport().user_transports.push_back(t);
  } else {
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->sendBufferSize = o.socket_buffer_bytes;
    udp->receiveBufferSize = o.socket_buffer_bytes;
    udp->interfaceWhiteList = o.interfaces;
    udp->maxInitialPeersRange = 32;
    udp->maxMessageSize = o.udp_max_message_bytes;
    qos.transport().user_transports.push_back(udp);
  }
  // The link's pace when it has one (requests and replies), else the replies' (see
  // kReplyFlowController).
  auto flow = std::make_shared<eprosima::fastdds::rtps::FlowControllerDescriptor>();
  flow->name = ReplyFlowController(o);
  std::tie(flow->period_ms, flow->max_bytes_per_period) =
      FragmentSafePace(o.max_bytes_per_second, max_message);
  qos.flow_controllers().push_back(flow);
  qos.transport().send_socket_buffer_size = o.socket_buffer_bytes;
  qos.transport().listen_socket_buffer_size = o.socket_buffer_bytes;
  return Status::Ok();
}

// DDS Security by `sec` into `qos`, when enabled: whether it is on. Under the Permissive
// strategy, security files that cannot be used leave it off with a warning.
Result<bool> AddSecurityOptions(const SecurityOptions& sec, dds::DomainParticipantQos& qos) {
  if (!sec.enable) return false;
  if (sec.strategy != "Enforce" && sec.strategy != "Permissive") {
    return Status::InvalidArgument("security strategy '" + sec.strategy +
                                   "' is neither Enforce nor Permissive");
  }
  Status st = AddSecurity(sec, qos);
  if (st.ok()) {
    StderrLog::secured_ = true;
    return true;
  }
  if (sec.strategy == "Enforce") return st;
  qos.properties().properties().clear();
  spdlog::warn("event=security_off strategy=Permissive reason=\"{}\"", st.message());
  return false;
}

// The server's announcement as propagated participant properties.
void AddAnnouncement(const ServerAnnouncement& announce, dds::DomainParticipantQos& qos) {
  auto& props = qos.properties().properties();
  for (const auto& [key, value] : {std::pair{kAnnounceHost, announce.host},
                                   {kAnnouncePid, std::to_string(announce.pid)},
                                   {kAnnounceDatabase, announce.database},
                                   {kAnnouncePartition, announce.partition},
                                   {kAnnounceStarted, std::to_string(announce.started_ns)}}) {
    props.emplace_back(key, value, /*propagate=*/true);
  }
}

}  // namespace

Result<dds::DomainParticipant*> CreateParticipant(const DdsOptions& o, const std::string& name,
                                                  dds::DomainParticipantListener* listener,
                                                  const ServerAnnouncement* announce) {
  if (o.domain < 0 || o.domain > 232) {
    return Status::InvalidArgument("DDS domain " + std::to_string(o.domain) + " is outside 0..232");
  }
  HIMM_RETURN_IF_ERROR(CheckLinkTuning(o));
  RouteFastDdsLog();
  dds::DomainParticipantQos qos;
  qos.name(name);
  HIMM_RETURN_IF_ERROR(AddTransports(o, qos));
  for (const std::string& peer : o.initial_peers) {
    HIMM_ASSIGN_OR_RETURN(eprosima::fastrtps::rtps::Locator_t loc,
                          PeerLocator(peer, o.transport == "tcp"));
    qos.wire_protocol().builtin.initialPeersList.push_back(loc);
  }
  HIMM_RETURN_IF_ERROR(AddDiscoveryServers(o.discovery_servers, qos));
  const SecurityOptions& sec = o.security;
  HIMM_ASSIGN_OR_RETURN(const bool secure, AddSecurityOptions(sec, qos));
  if (announce != nullptr) AddAnnouncement(*announce, qos);
  auto* participant = dds::DomainParticipantFactory::get_instance()->create_participant(
      o.domain, qos, listener, dds::StatusMask::none());
  if (participant == nullptr && secure) {
    return Status::FailedPrecondition(
        "Fast DDS refused the security files of enclave " + sec.enclave + " in " + sec.keystore +
        " (a certificate expired or not yet valid, a key that does not match, "
        "a document not signed by the permissions CA, or no grant for this identity)");
  }
  if (participant == nullptr) {
    return Status::Unavailable("Fast DDS could not create a participant on domain " +
                               std::to_string(o.domain));
  }
  if (participant->register_content_filter_factory(kClientIdFilterClass, &FilterFactory()) !=
      ReturnCode_t::RETCODE_OK) {
    DeleteParticipant(participant);
    return Status::Internal("cannot register the client-id content filter");
  }
  return participant;
}

bool UsesSecurity(const dds::DomainParticipant* participant) {
  const auto& props = participant->get_qos().properties().properties();
  return std::any_of(props.begin(), props.end(),
                     [](const auto& p) { return p.name() == "dds.sec.auth.plugin"; });
}

void SetPartitions(const std::vector<std::string>& partitions, dds::PublisherQos& publisher,
                   dds::SubscriberQos& subscriber) {
  for (const std::string& p : partitions) {
    publisher.partition().push_back(p.c_str());
    subscriber.partition().push_back(p.c_str());
  }
}

void DeleteParticipant(dds::DomainParticipant* participant) {
  if (participant == nullptr) return;
  participant->delete_contained_entities();
  dds::DomainParticipantFactory::get_instance()->delete_participant(participant);
}

namespace {

// The policies both ends of a service share: ROS 2's services_default, deeper. Payloads
// are allocated at their real size and reused: the generated types' "maximum" sizes (100 KB
// to 450 KB, from 100 elements per sequence) would otherwise be preallocated per sample.
template <typename Qos>
Qos ServiceQos(Qos qos, int depth) {
  qos.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
  qos.durability().kind = dds::VOLATILE_DURABILITY_QOS;
  qos.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  qos.history().depth = depth;
  qos.resource_limits().allocated_samples = std::min(depth, 16);
  qos.endpoint().history_memory_policy = eprosima::fastrtps::rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
  return qos;
}

}  // namespace

dds::DataWriterQos ServiceWriterQos(const DdsOptions& options, int depth) {
  dds::DataWriterQos qos = ServiceQos(dds::DATAWRITER_QOS_DEFAULT, depth);
  qos.publish_mode().kind = dds::SYNCHRONOUS_PUBLISH_MODE;
  if (options.max_bytes_per_second > 0) {
    qos.publish_mode().kind = dds::ASYNCHRONOUS_PUBLISH_MODE;
    qos.publish_mode().flow_controller_name = kLinkFlowController;
  }
  const uint32_t hb = std::clamp<uint32_t>(options.heartbeat_period_ms, 1, 60000);
  qos.reliable_writer_qos().times.heartbeatPeriod =
      eprosima::fastrtps::Duration_t(static_cast<int32_t>(hb / 1000), (hb % 1000) * 1000000u);
  // Filter on the writer side for up to 256 clients; more still work, filtered by the reader.
  qos.writer_resource_limits().reader_filters_allocation =
      eprosima::fastrtps::ResourceLimitedContainerConfig(0, 256u, 1u);
  return qos;
}

dds::DataWriterQos ReplyWriterQos(const DdsOptions& options, int depth) {
  dds::DataWriterQos qos = ServiceWriterQos(options, depth);
  qos.publish_mode().kind = dds::ASYNCHRONOUS_PUBLISH_MODE;
  qos.publish_mode().flow_controller_name = ReplyFlowController(options);
  return qos;
}

dds::DataReaderQos ServiceReaderQos(int depth) {
  return ServiceQos(dds::DATAREADER_QOS_DEFAULT, depth);
}

dds::DataWriterQos TopicWriterQos(const DdsOptions& options, int depth) {
  dds::DataWriterQos qos = ServiceWriterQos(options, depth);
  qos.durability().kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
  return qos;
}

dds::DataReaderQos TopicReaderQos(int depth) {
  dds::DataReaderQos qos = ServiceReaderQos(depth);
  qos.durability().kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
  return qos;
}

std::string RosRequestTopic(std::string_view ros_service) {
  return "rq" + std::string(ros_service) + "Request";
}

std::string RosReplyTopic(std::string_view ros_service) {
  return "rr" + std::string(ros_service) + "Reply";
}

std::string RequestTopic(std::string_view service) {
  return RosRequestTopic("/himm/" + std::string(service));
}

std::string ReplyTopic(std::string_view service) {
  return RosReplyTopic("/himm/" + std::string(service));
}

}  // namespace himm::wire
