#pragma once

// Results and queries of the himm services, shared by the server core and the client
// library.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/types.h"

namespace himm {

struct BeginResult {
  std::string episode_id;
  bool duplicate = false;
};

struct IngestResult {
  int64_t observation_id = 0;
  bool duplicate = false;
};

struct EpisodeFilter {
  std::string environment_id;  // empty = any
  std::string robot_id;        // empty = any
  std::optional<Split> split;
  int64_t started_after_ns = 0;   // 0 = unbounded
  int64_t started_before_ns = 0;  // 0 = unbounded
  uint32_t page_size = 100;
  std::string page_token;  // from EpisodePage::next_page_token
};

struct EpisodePage {
  std::vector<Episode> episodes;
  std::string next_page_token;  // empty on the last page
};

// An episode's map as persisted: the OccupancyMap record and how far it got.
struct StoredMap {
  std::vector<uint8_t> state;       // OccupancyMap::Serialize()
  int64_t last_observation_id = 0;  // observations with larger ids are not in it yet
  uint32_t observations = 0;
};

// What map building needs of an observation.
struct MapInput {
  int64_t observation_id = 0;
  Pose pose;
  Intrinsics intrinsics;
  Image depth;
};

// The two kinds of vectors the semantic space indexes: an observation's global embedding
// (id = observation rowid) and a region's embedding (id = region rowid).
enum class VectorKind { kGlobal, kRegion };

// A stored vector with what searches filter on.
struct VectorRow {
  int64_t id = 0;
  std::string space;
  std::string environment_id;
  std::string episode_id;
  int64_t stamp_ns = 0;
  std::vector<float> values;
};

// A stored region with where it was seen: what a goal query returns as evidence.
struct RegionRecord {
  int64_t region_id = 0;
  int64_t observation_id = 0;
  std::string episode_id;
  std::string environment_id;
  uint32_t step = 0;
  int64_t stamp_ns = 0;
  Pose pose;
  std::string label;
  float score = 0;  // detection confidence
  Box2D box;
  std::optional<Box3D> box_3d;
};

// An instruction or question split into what the robot must find (HIMM, "Semantic and
// Physical Space").
struct Decomposition {
  std::string target_object;
  std::vector<std::string> relative_objects;
  std::vector<std::string> relative_areas;
  std::vector<std::string> attributes;  // of the target: "white", "wooden"
};

// Goal-query evidence comes in three tiers, ranked in this order.
enum class EvidenceTier { kTarget, kRelativeObject, kRelativeArea };
inline std::string_view ToString(EvidenceTier t) {
  switch (t) {
    case EvidenceTier::kTarget:
      return "target";
    case EvidenceTier::kRelativeObject:
      return "relative_object";
    case EvidenceTier::kRelativeArea:
      return "relative_area";
  }
  return "target";
}

// Where in memory the parts of an instruction were seen.
struct GoalQuery {
  std::string text;                            // instruction or question
  std::optional<Decomposition> decomposition;  // used instead of decomposing `text`
  std::string environment_id;                  // empty = every environment
  std::vector<std::string> episode_ids;        // empty = every episode
  std::string excluded_episode_id;             // empty = none
  uint32_t k = 5;                              // evidence per component
  std::string space;                           // region space; empty = the server's default
};

struct Evidence {
  EvidenceTier tier = EvidenceTier::kTarget;
  std::string query;     // the component it answers: "fridge", "kitchen"
  float similarity = 0;  // cosine of the component and the region embedding
  RegionRecord region;
};

struct GoalQueryResult {
  Decomposition decomposition;
  std::string space;
  std::vector<Evidence> evidence;  // target first, then relative objects, then areas
};

struct StoredObservation {
  int64_t observation_id = 0;
  Observation observation;
};

}  // namespace himm
