#pragma once

// The himm services: for each, its ROS 2 service name and its request/response types with
// their Fast DDS type supports. Both the server and the client library are written once
// against these traits.

#include <string_view>

#include "himm_msgs/srv/EpisodesPubSubTypes.h"
#include "himm_msgs/srv/EpisodicPubSubTypes.h"
#include "himm_msgs/srv/MapsPubSubTypes.h"
#include "himm_msgs/srv/ObservationsPubSubTypes.h"
#include "himm_msgs/srv/QueryPubSubTypes.h"
#include "himm_msgs/srv/RulesPubSubTypes.h"
#include "himm_msgs/srv/ServerPubSubTypes.h"

namespace himm::wire {

#define HIMM_WIRE_SERVICE(Name, ros_name)                           \
  struct Name##Service {                                            \
    using Request = himm_msgs::srv::Name##_Request;                 \
    using Response = himm_msgs::srv::Name##_Response;               \
    using RequestType = himm_msgs::srv::Name##_RequestPubSubType;   \
    using ResponseType = himm_msgs::srv::Name##_ResponsePubSubType; \
    static constexpr std::string_view kName = ros_name;             \
  }

HIMM_WIRE_SERVICE(BeginEpisode, "begin_episode");
HIMM_WIRE_SERVICE(EndEpisode, "end_episode");
HIMM_WIRE_SERVICE(GetEpisode, "get_episode");
HIMM_WIRE_SERVICE(ListEpisodes, "list_episodes");
HIMM_WIRE_SERVICE(DeleteEpisode, "delete_episode");
HIMM_WIRE_SERVICE(IngestObservation, "ingest_observation");
HIMM_WIRE_SERVICE(GetObservation, "get_observation");
HIMM_WIRE_SERVICE(ServerStatus, "server_status");
HIMM_WIRE_SERVICE(GetMap, "get_map");
HIMM_WIRE_SERVICE(Decompose, "decompose");
HIMM_WIRE_SERVICE(QueryRegions, "query_regions");
HIMM_WIRE_SERVICE(Recall, "recall");
HIMM_WIRE_SERVICE(PruneFrontiers, "prune_frontiers");
HIMM_WIRE_SERVICE(ExtractRules, "extract_rules");
HIMM_WIRE_SERVICE(QueryRules, "query_rules");
HIMM_WIRE_SERVICE(ListRules, "list_rules");
HIMM_WIRE_SERVICE(DeleteRule, "delete_rule");
HIMM_WIRE_SERVICE(ImportRules, "import_rules");

#undef HIMM_WIRE_SERVICE

}  // namespace himm::wire
