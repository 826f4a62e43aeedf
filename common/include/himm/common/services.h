#pragma once

// The himm services, each declared once, in one row of HIMM_SERVICES: its name, its ROS 2
// service name, whether its requests carry bulk data (images, rule sets: the larger request
// size limit), who may call it, and the domain types it carries with where they sit in its
// DDS messages. Everything else is made from the rows:
//   - service::<Name>, the tag with the row's types and constants (here);
//   - wire::<Name>Service and its codec (himm/wire/services.h, idl/src/codecs.cc);
//   - the server's table and access checks (server/dds/dds_server.cc), which call
//     MemoryService::Handle(service::<Name>, ...) (himm/server/memory_service.h);
//   - the roles himm-keystore grants (share/himm/security/roles.txt, by himm-roles);
//   - the ROS 2 .srv files, from the IDL (ros/himm_msgs/srv_from_idl.cmake).
// docs/architecture.md, "Adding a service", walks through one.
//
// Query and reply are each one of
//   In(member, Type)  the value is the message's member `member` (a scalar, a list, or a
//                     message converted by himm/wire/convert.h);
//   Flat(Type)        the message's members are Type's fields, by name (Type's
//                     HIMM_WIRE_FIELDS list, himm/common/service_types.h);
//   Custom(Type)      the conversion is written by hand in idl/src/codecs.cc.
// A wire field left 0 or empty means "the default", and the defaults are the domain
// structs' (himm/common/service_types.h), nowhere else.

#include <cstdint>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "himm/common/service_types.h"
#include "himm/common/types.h"

namespace himm {

// Who may call a service when DDS Security is on (docs/security.md).
enum class Role : uint8_t {
  kFleet,  // every identity of the fleet, robots and admins: the reads
  kOwner,  // a robot for its own episodes, an admin for any: begin, end, ingest
  kAdmin,  // admins only: what deletes, imports or copies the whole memory
};

// The keystore roles (himm-keystore add --role) a Role lets call a service.
constexpr std::string_view GrantedRoles(Role role) {
  return role == Role::kAdmin ? "admin" : "robot admin";
}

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

// Every service, one row each: name, ROS 2 name, bulk request, role, query, reply.
#define HIMM_SERVICES(X)                                                                        \
  X(BeginEpisode, "begin_episode", false, kOwner, In(episode, Episode), Flat(BeginResult))      \
  X(EndEpisode, "end_episode", false, kOwner, Flat(EndEpisodeQuery), In(duplicate, Duplicate))  \
  X(GetEpisode, "get_episode", false, kFleet, In(episode_id, EpisodeId), In(episode, Episode))  \
  X(ListEpisodes, "list_episodes", false, kFleet, Flat(EpisodeFilter), Flat(EpisodePage))       \
  X(DeleteEpisode, "delete_episode", false, kAdmin, In(episode_id, EpisodeId),                  \
    In(observations_deleted, Count))                                                            \
  X(IngestObservation, "ingest_observation", true, kOwner, In(observation, Observation),        \
    Flat(IngestResult))                                                                         \
  X(GetObservation, "get_observation", false, kFleet, Flat(ObservationQuery),                   \
    Flat(StoredObservation))                                                                    \
  X(ServerStatus, "server_status", false, kFleet, In(check_integrity, CheckIntegrity),          \
    Flat(ServerInfo))                                                                           \
  X(GetMap, "get_map", false, kFleet, Custom(MapQuery), Custom(MapView))                        \
  X(Decompose, "decompose", false, kFleet, In(text, Text), In(decomposition, Decomposition))    \
  X(QueryRegions, "query_regions", false, kFleet, Flat(GoalQuery), Flat(GoalQueryResult))       \
  X(Recall, "recall", true, kFleet, Flat(RecallQuery), Flat(RecallResult))                      \
  X(PruneFrontiers, "prune_frontiers", false, kFleet, Flat(PruneQuery), Flat(PruneResult))      \
  X(ExtractRules, "extract_rules", false, kAdmin, In(episode_id, EpisodeId),                    \
    Flat(ExtractionResult))                                                                     \
  X(GetExtraction, "get_extraction", false, kFleet, In(episode_id, EpisodeId),                  \
    In(record, ExtractionRecord))                                                               \
  X(QueryRules, "query_rules", false, kFleet, Flat(RuleQuery), Custom(RuleQueryResult))         \
  X(ListRules, "list_rules", false, kFleet, Flat(RuleFilter), In(rules, Rules))                 \
  X(GetRule, "get_rule", false, kFleet, In(rule_id, RuleId), In(rule, Rule))                    \
  X(DeleteRule, "delete_rule", false, kAdmin, In(rule_id, RuleId), In(deleted, Deleted))        \
  X(ImportRules, "import_rules", true, kAdmin, In(rules, Rules), Flat(ImportResult))            \
  X(BackupDatabase, "backup_database", false, kAdmin, In(path, BackupPath), Flat(BackupResult)) \
  X(ListObjects, "list_objects", false, kFleet, Flat(ObjectFilter), Flat(ObjectList))           \
  X(GetObject, "get_object", false, kFleet, Flat(ObjectQuery), Flat(ObjectHistory))

// The domain type of a query or reply spec: HIMM_SERVICE_TYPE(In(rule_id, RuleId)) is RuleId.
#define HIMM_SERVICE_TYPE(spec) HIMM_SERVICE_TYPE_##spec
#define HIMM_SERVICE_TYPE_In(member, Type) Type
#define HIMM_SERVICE_TYPE_Flat(Type) Type
#define HIMM_SERVICE_TYPE_Custom(Type) Type

namespace service {

#define HIMM_SERVICE_TAG(Name, ros_name, bulk, role, query, reply) \
  struct Name {                                                    \
    using Query = HIMM_SERVICE_TYPE(query);                        \
    using Reply = HIMM_SERVICE_TYPE(reply);                        \
    static constexpr std::string_view kName = ros_name;            \
    static constexpr bool kBulkRequest = bulk;                     \
    static constexpr Role kRole = Role::role;                      \
  };
HIMM_SERVICES(HIMM_SERVICE_TAG)
#undef HIMM_SERVICE_TAG

}  // namespace service

}  // namespace himm
