#pragma once

// What the agent has seen: object hypotheses built from detections (private to himm_agent).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "himm/agent/robot.h"

namespace himm::agent {

// One view's say on an object's colour or room, with the distance it was seen from.
struct Vote {
  std::string value;
  double distance = 0;
  uint32_t step = 0;
};

// An object the agent has seen: sightings of one category merged by position.
struct Hypothesis {
  std::string category;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  double weight = 0;
  float best_score = 0;
  uint32_t last_seen = 0;
  std::vector<Vote> colours, rooms;
  bool rejected = false;
};

// The majority of the votes cast within `max_distance` (ties go to the closer views); empty
// when there are none. `count`, when given, receives the number of votes counted.
std::string Majority(const std::vector<Vote>& votes, double max_distance, int* count);

// Where in the map plane a detection is: the box centre at the median depth of its central
// half. Nothing when no depth reading falls there.
std::optional<Eigen::Vector2d> Locate(const Frame& frame, const Detection& detection);

}  // namespace himm::agent
