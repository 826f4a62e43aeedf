#pragma once

// What the server's stores hold and hand between its parts: rows that never cross the wire
// and are no part of the SDK (the client and its domain model are himm/common and
// himm/client).

#include <cstdint>
#include <string>
#include <vector>

#include "himm/common/service_types.h"
#include "himm/common/types.h"

namespace himm {

// A persisted map. Maps integrate observations in step order: the map holds exactly the
// observations with step <= last_step and id <= last_observation_id (a row with a lower step
// stored after a higher one was integrated makes the map rebuild in step order).
struct StoredMap {
  std::vector<uint8_t> state;       // OccupancyMap::Serialize()
  int64_t last_observation_id = 0;  // the highest observation id in it
  uint32_t observations = 0;        // observations integrated (refused ones not counted)
  int64_t last_step = -1;           // the highest step in it; -1 when none
  // False for a map stored before maps followed step order (schema version 7): it holds the
  // observations with id <= last_observation_id in id order, and is rebuilt when loaded.
  bool step_ordered = true;

  bool operator==(const StoredMap&) const = default;
};

// A stored region with a 3D box, as object tracking needs it.
struct StoredRegion {
  int64_t region_id = 0;
  std::string label;  // as detected, attributes included ("red armchair")
  Box3D box;
  Embedding embedding;  // optional

  bool operator==(const StoredRegion&) const = default;
};

// What map building and object tracking need of an observation.
struct MapInput {
  int64_t observation_id = 0;
  std::string environment_id;
  uint32_t step = 0;
  int64_t stamp_ns = 0;
  Pose pose;
  Intrinsics intrinsics;
  Image depth;
  std::vector<StoredRegion> regions;  // those with a 3D box

  bool operator==(const MapInput&) const = default;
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

  bool operator==(const VectorRow&) const = default;
};

// One change of an extraction: a new rule, or a new source of an existing (near-duplicate)
// rule.
struct RuleWrite {
  Rule rule;  // new: the whole rule; merge: rule_id and the source
  bool merge = false;

  bool operator==(const RuleWrite&) const = default;
};

}  // namespace himm
