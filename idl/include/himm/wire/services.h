#pragma once

// The himm services, each declared once: its ROS 2 service name, its request and response
// types with their Fast DDS type supports, whether its requests carry bulk data (images,
// rule sets) and so get the larger request size limit, the domain types it carries (Query
// in, Reply out) and its codec, the four conversions between them (src/codecs.cc).
//
// The server (server/dds/dds_server.cc) serves a service from one line of its table and the
// client (client/src/client.cc) calls it through one template; docs/architecture.md shows
// how to add one. A wire field left 0 or empty means "the default", and the defaults are
// the domain structs' (himm/common/service_types.h), nowhere else.

#include <cstdint>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "himm/common/service_types.h"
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

// Names for the domain types that are not structs of their own.
using EpisodeId = std::string;
using RuleId = std::string;
using Text = std::string;
using CheckIntegrity = bool;
using Duplicate = bool;
using Deleted = bool;
using Count = uint32_t;
using BackupPath = std::string;
using Rules = std::vector<Rule>;

// Who may call a service when DDS Security is on (docs/security.md). deploy/security/roles.txt,
// from which himm-keystore grants the topics, is tested equal to the rows below.
enum class Role : uint8_t {
  kFleet,  // every identity of the fleet, robots and admins: the reads
  kOwner,  // a robot for its own episodes, an admin for any: begin, end, ingest
  kAdmin,  // admins only: what deletes, imports or copies the whole memory
};

// Every service, one row each: name, ROS 2 name, bulk request, role, Query, Reply. The
// service structs and AllServices are made from this list alone.
#define HIMM_WIRE_SERVICES(X)                                                              \
  X(BeginEpisode, "begin_episode", false, kOwner, Episode, BeginResult)                    \
  X(EndEpisode, "end_episode", false, kOwner, EndEpisodeQuery, Duplicate)                  \
  X(GetEpisode, "get_episode", false, kFleet, EpisodeId, Episode)                          \
  X(ListEpisodes, "list_episodes", false, kFleet, EpisodeFilter, EpisodePage)              \
  X(DeleteEpisode, "delete_episode", false, kAdmin, EpisodeId, Count)                      \
  X(IngestObservation, "ingest_observation", true, kOwner, Observation, IngestResult)      \
  X(GetObservation, "get_observation", false, kFleet, ObservationQuery, StoredObservation) \
  X(ServerStatus, "server_status", false, kFleet, CheckIntegrity, ServerInfo)              \
  X(GetMap, "get_map", false, kFleet, MapQuery, MapView)                                   \
  X(Decompose, "decompose", false, kFleet, Text, Decomposition)                            \
  X(QueryRegions, "query_regions", false, kFleet, GoalQuery, GoalQueryResult)              \
  X(Recall, "recall", true, kFleet, RecallQuery, RecallResult)                             \
  X(PruneFrontiers, "prune_frontiers", false, kFleet, PruneQuery, PruneResult)             \
  X(ExtractRules, "extract_rules", false, kAdmin, EpisodeId, ExtractionResult)             \
  X(QueryRules, "query_rules", false, kFleet, RuleQuery, RuleQueryResult)                  \
  X(ListRules, "list_rules", false, kFleet, RuleFilter, Rules)                             \
  X(GetRule, "get_rule", false, kFleet, RuleId, Rule)                                      \
  X(DeleteRule, "delete_rule", false, kAdmin, RuleId, Deleted)                             \
  X(ImportRules, "import_rules", true, kAdmin, Rules, ImportResult)                        \
  X(BackupDatabase, "backup_database", false, kAdmin, BackupPath, BackupResult)            \
  X(ListObjects, "list_objects", false, kFleet, ObjectFilter, ObjectList)                  \
  X(GetObject, "get_object", false, kFleet, ObjectQuery, ObjectHistory)

#define HIMM_WIRE_SERVICE(Name, ros_name, bulk, role, QueryType, ReplyType) \
  struct Name##Service {                                                    \
    using Request = himm_msgs::srv::Name##_Request;                         \
    using Response = himm_msgs::srv::Name##_Response;                       \
    using RequestType = himm_msgs::srv::Name##_RequestPubSubType;           \
    using ResponseType = himm_msgs::srv::Name##_ResponsePubSubType;         \
    using Query = QueryType;                                                \
    using Reply = ReplyType;                                                \
    static constexpr std::string_view kName = ros_name;                     \
    static constexpr bool kBulkRequest = bulk;                              \
    static constexpr Role kRole = Role::role;                               \
    /* Header and status are the edge's; these fill and read the rest. */   \
    static void Encode(const Query& in, Request* out);                      \
    static Result<Query> Decode(const Request& in);                         \
    static void Encode(Reply in, Response* out);                            \
    static Result<Reply> Decode(Response in);                               \
  };
HIMM_WIRE_SERVICES(HIMM_WIRE_SERVICE)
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
using AllServices = internal::Tail<void HIMM_WIRE_SERVICES(HIMM_WIRE_SERVICE_TYPE)>::type;
#undef HIMM_WIRE_SERVICE_TYPE

}  // namespace himm::wire
