#pragma once

// The wire side of the himm services (himm/common/services.h, one row each): each row's
// request and response types with their Fast DDS type supports, and its codec, the four
// conversions between the domain's Query and Reply and the messages (src/codecs.cc), made
// from the row's In / Flat / Custom specs.
//
// The server (server/dds/dds_server.cc) serves every row and the client (client/src/
// client.cc) calls a service through one template; docs/architecture.md shows how to add
// one.

#include <cstdint>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "himm/common/service_types.h"
#include "himm/common/services.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm_msgs/srv/EpisodesPubSubTypes.h"
#include "himm_msgs/srv/EpisodicPubSubTypes.h"
#include "himm_msgs/srv/MapsPubSubTypes.h"
#include "himm_msgs/srv/ObjectsPubSubTypes.h"
#include "himm_msgs/srv/ObservationsPubSubTypes.h"
#include "himm_msgs/srv/QueryPubSubTypes.h"
#include "himm_msgs/srv/RulesPubSubTypes.h"
#include "himm_msgs/srv/ServerPubSubTypes.h"

namespace himm::wire {

using himm::BackupPath;
using himm::CheckIntegrity;
using himm::Count;
using himm::Deleted;
using himm::Duplicate;
using himm::EpisodeId;
using himm::Role;
using himm::RuleId;
using himm::Rules;
using himm::Text;

// Where a row's query or reply sits in its message (himm/common/services.h).
template <class Member>
struct InMember {  // in one member; `member(msg)` is it
  Member member;
};
template <class Member>
InMember(Member) -> InMember<Member>;
struct FlatFields {};   // the message's members are the type's HIMM_WIRE_FIELDS
struct CustomCodec {};  // written by hand in src/codecs.cc

#define HIMM_WIRE_CODEC(spec) HIMM_WIRE_CODEC_##spec
#define HIMM_WIRE_CODEC_In(field, Type)                     \
  InMember {                                                \
    [](auto& msg) -> decltype(auto) { return msg.field(); } \
  }
#define HIMM_WIRE_CODEC_Flat(Type) \
  FlatFields {}
#define HIMM_WIRE_CODEC_Custom(Type) \
  CustomCodec {}

#define HIMM_WIRE_SERVICE(Name, ros_name, bulk, role, query, reply)       \
  struct Name##Service : service::Name {                                  \
    using Tag = service::Name;                                            \
    using Request = himm_msgs::srv::Name##_Request;                       \
    using Response = himm_msgs::srv::Name##_Response;                     \
    using RequestType = himm_msgs::srv::Name##_RequestPubSubType;         \
    using ResponseType = himm_msgs::srv::Name##_ResponsePubSubType;       \
    static constexpr auto kQueryCodec = HIMM_WIRE_CODEC(query);           \
    static constexpr auto kReplyCodec = HIMM_WIRE_CODEC(reply);           \
    /* Header and status are the edge's; these fill and read the rest. */ \
    static void Encode(const Query& in, Request* out);                    \
    static Result<Query> Decode(const Request& in);                       \
    static void Encode(Reply in, Response* out);                          \
    static Result<Reply> Decode(Response in);                             \
  };
HIMM_SERVICES(HIMM_WIRE_SERVICE)
#undef HIMM_WIRE_SERVICE

namespace internal {
template <typename First, typename... Rest>
struct Tail {
  using type = std::tuple<Rest...>;
};
}  // namespace internal

// Every service, in the rows' order, for code that handles them all alike (the server's
// table, the client's requesters, checks, tests, fuzzers).
#define HIMM_WIRE_SERVICE_TYPE(Name, ...) , Name##Service
using AllServices = internal::Tail<void HIMM_SERVICES(HIMM_WIRE_SERVICE_TYPE)>::type;
#undef HIMM_WIRE_SERVICE_TYPE

}  // namespace himm::wire
