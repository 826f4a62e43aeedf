#pragma once

// The one list of DdsOptions' configuration fields, by the names config files give them
// (himmd's dds: and security: sections, himm-recorder's himm: section). A visitor has
// Field(name, member) for each; `D` is DdsOptions or const DdsOptions.

#include "himm/wire/dds_options.h"

namespace himm::wire {

template <typename D, typename Visitor>
void VisitDdsFields(D& dds, Visitor& v) {
  v.Field("domain", dds.domain);
  v.Field("partition", dds.partition);
  v.Field("shm_segment_bytes", dds.shm_segment_bytes);
  v.Field("socket_buffer_bytes", dds.socket_buffer_bytes);
  v.Field("interfaces", dds.interfaces);
  v.Field("initial_peers", dds.initial_peers);
  v.Field("discovery_servers", dds.discovery_servers);
  v.Field("transport", dds.transport);
  v.Field("tcp_port", dds.tcp_port);
  v.Field("udp_max_message_bytes", dds.udp_max_message_bytes);
  v.Field("max_bytes_per_second", dds.max_bytes_per_second);
  v.Field("heartbeat_period_ms", dds.heartbeat_period_ms);
  v.Field("reply_wait_ms", dds.reply_wait_ms);
  v.Field("shared_memory", dds.shared_memory);
  v.Field("server_discovery_ms", dds.server_discovery_ms);
  v.Field("allow_other_servers", dds.allow_other_servers);
}

template <typename S, typename Visitor>
void VisitSecurityFields(S& security, Visitor& v) {
  v.Field("enable", security.enable);
  v.Field("keystore", security.keystore);
  v.Field("enclave", security.enclave);
  v.Field("strategy", security.strategy);
}

}  // namespace himm::wire
