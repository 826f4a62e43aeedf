#pragma once

// Results and queries of the himm services, shared by the server core and the client
// library.

#include <cstdint>
#include <optional>
#include <string>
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

struct StoredObservation {
  int64_t observation_id = 0;
  Observation observation;
};

}  // namespace himm
