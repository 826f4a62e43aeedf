#pragma once

// The himm services: for each, its ROS 2 service name, its request/response types with
// their Fast DDS type supports, and whether its requests carry bulk data (images, rule
// sets) and so get the larger request size limit. Both the server and the client library
// are written once against these traits.

#include <string_view>
#include <tuple>

#include "himm_msgs/srv/EpisodesPubSubTypes.h"
#include "himm_msgs/srv/EpisodicPubSubTypes.h"
#include "himm_msgs/srv/MapsPubSubTypes.h"
#include "himm_msgs/srv/ObservationsPubSubTypes.h"
#include "himm_msgs/srv/QueryPubSubTypes.h"
#include "himm_msgs/srv/RulesPubSubTypes.h"
#include "himm_msgs/srv/ServerPubSubTypes.h"

namespace himm::wire {

#define HIMM_WIRE_SERVICE(Name, ros_name, bulk)                     \
  struct Name##Service {                                            \
    using Request = himm_msgs::srv::Name##_Request;                 \
    using Response = himm_msgs::srv::Name##_Response;               \
    using RequestType = himm_msgs::srv::Name##_RequestPubSubType;   \
    using ResponseType = himm_msgs::srv::Name##_ResponsePubSubType; \
    static constexpr std::string_view kName = ros_name;             \
    static constexpr bool kBulkRequest = bulk;                      \
  }

HIMM_WIRE_SERVICE(BeginEpisode, "begin_episode", false);
HIMM_WIRE_SERVICE(EndEpisode, "end_episode", false);
HIMM_WIRE_SERVICE(GetEpisode, "get_episode", false);
HIMM_WIRE_SERVICE(ListEpisodes, "list_episodes", false);
HIMM_WIRE_SERVICE(DeleteEpisode, "delete_episode", false);
HIMM_WIRE_SERVICE(IngestObservation, "ingest_observation", true);
HIMM_WIRE_SERVICE(GetObservation, "get_observation", false);
HIMM_WIRE_SERVICE(ServerStatus, "server_status", false);
HIMM_WIRE_SERVICE(GetMap, "get_map", false);
HIMM_WIRE_SERVICE(Decompose, "decompose", false);
HIMM_WIRE_SERVICE(QueryRegions, "query_regions", false);
HIMM_WIRE_SERVICE(Recall, "recall", true);
HIMM_WIRE_SERVICE(PruneFrontiers, "prune_frontiers", false);
HIMM_WIRE_SERVICE(ExtractRules, "extract_rules", false);
HIMM_WIRE_SERVICE(QueryRules, "query_rules", false);
HIMM_WIRE_SERVICE(ListRules, "list_rules", false);
HIMM_WIRE_SERVICE(DeleteRule, "delete_rule", false);
HIMM_WIRE_SERVICE(ImportRules, "import_rules", true);

#undef HIMM_WIRE_SERVICE

// Every service, for code that handles them all alike (checks, tests, fuzzers).
using AllServices =
    std::tuple<BeginEpisodeService, EndEpisodeService, GetEpisodeService, ListEpisodesService,
               DeleteEpisodeService, IngestObservationService, GetObservationService,
               ServerStatusService, GetMapService, DecomposeService, QueryRegionsService,
               RecallService, PruneFrontiersService, ExtractRulesService, QueryRulesService,
               ListRulesService, DeleteRuleService, ImportRulesService>;

}  // namespace himm::wire
