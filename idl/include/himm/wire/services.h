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

#define HIMM_WIRE_SERVICE(Name, ros_name, bulk, QueryType, ReplyType)     \
  struct Name##Service {                                                  \
    using Request = himm_msgs::srv::Name##_Request;                       \
    using Response = himm_msgs::srv::Name##_Response;                     \
    using RequestType = himm_msgs::srv::Name##_RequestPubSubType;         \
    using ResponseType = himm_msgs::srv::Name##_ResponsePubSubType;       \
    using Query = QueryType;                                              \
    using Reply = ReplyType;                                              \
    static constexpr std::string_view kName = ros_name;                   \
    static constexpr bool kBulkRequest = bulk;                            \
    /* Header and status are the edge's; these fill and read the rest. */ \
    static void Encode(const Query& in, Request* out);                    \
    static Result<Query> Decode(const Request& in);                       \
    static void Encode(Reply in, Response* out);                          \
    static Result<Reply> Decode(Response in);                             \
  }

// Name, ROS 2 name, bulk request, Query, Reply.
HIMM_WIRE_SERVICE(BeginEpisode, "begin_episode", false, Episode, BeginResult);
HIMM_WIRE_SERVICE(EndEpisode, "end_episode", false, EndEpisodeQuery, Duplicate);
HIMM_WIRE_SERVICE(GetEpisode, "get_episode", false, EpisodeId, Episode);
HIMM_WIRE_SERVICE(ListEpisodes, "list_episodes", false, EpisodeFilter, EpisodePage);
HIMM_WIRE_SERVICE(DeleteEpisode, "delete_episode", false, EpisodeId, Count);
HIMM_WIRE_SERVICE(IngestObservation, "ingest_observation", true, Observation, IngestResult);
HIMM_WIRE_SERVICE(GetObservation, "get_observation", false, ObservationQuery, StoredObservation);
HIMM_WIRE_SERVICE(ServerStatus, "server_status", false, CheckIntegrity, ServerInfo);
HIMM_WIRE_SERVICE(BackupDatabase, "backup_database", false, BackupPath, BackupResult);
HIMM_WIRE_SERVICE(GetMap, "get_map", false, MapQuery, MapView);
HIMM_WIRE_SERVICE(Decompose, "decompose", false, Text, Decomposition);
HIMM_WIRE_SERVICE(QueryRegions, "query_regions", false, GoalQuery, GoalQueryResult);
HIMM_WIRE_SERVICE(Recall, "recall", true, RecallQuery, RecallResult);
HIMM_WIRE_SERVICE(PruneFrontiers, "prune_frontiers", false, PruneQuery, PruneResult);
HIMM_WIRE_SERVICE(ExtractRules, "extract_rules", false, EpisodeId, ExtractionResult);
HIMM_WIRE_SERVICE(QueryRules, "query_rules", false, RuleQuery, RuleQueryResult);
HIMM_WIRE_SERVICE(ListRules, "list_rules", false, RuleFilter, Rules);
HIMM_WIRE_SERVICE(GetRule, "get_rule", false, RuleId, Rule);
HIMM_WIRE_SERVICE(DeleteRule, "delete_rule", false, RuleId, Deleted);
HIMM_WIRE_SERVICE(ImportRules, "import_rules", true, Rules, ImportResult);
HIMM_WIRE_SERVICE(ListObjects, "list_objects", false, ObjectFilter, ObjectList);
HIMM_WIRE_SERVICE(GetObject, "get_object", false, ObjectQuery, ObjectHistory);

#undef HIMM_WIRE_SERVICE

// Every service, for code that handles them all alike (the client's requesters, checks,
// tests, fuzzers).
using AllServices =
    std::tuple<BeginEpisodeService, EndEpisodeService, GetEpisodeService, ListEpisodesService,
               DeleteEpisodeService, IngestObservationService, GetObservationService,
               ServerStatusService, GetMapService, DecomposeService, QueryRegionsService,
               RecallService, PruneFrontiersService, ExtractRulesService, QueryRulesService,
               ListRulesService, GetRuleService, DeleteRuleService, ImportRulesService,
               BackupDatabaseService, ListObjectsService, GetObjectService>;

}  // namespace himm::wire
