#pragma once

// What one robot process of the fleet runs: its episode plans, where its records go, its
// agent's options and how it joins DDS. The fleet writes it as one JSON file and
// `himm-sim robot --config FILE` runs it, so every option reaches the robot as the fleet
// holds it (no command line in between).

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "himm/agent/agent.h"
#include "himm/common/status.h"
#include "himm/sim/episode_runner.h"
#include "himm/wire/dds_options.h"

namespace himm::sim {

struct RobotConfig {
  std::vector<EpisodePlan> plans;
  std::string out;      // a JSON line per subtask is appended here
  std::string png_dir;  // trajectory and map PNGs; empty: none
  bool trace = false;   // print every step's cognitive state and decision
  agent::AgentOptions agent;
  wire::DdsOptions dds;
};

// Every field, the nested option structs whole; doubles as their shortest exact text, so the
// robot runs with exactly the values the fleet had.
nlohmann::json ToJson(const RobotConfig& config);
// An absent field keeps its default; INVALID_ARGUMENT naming what is wrong otherwise.
Result<RobotConfig> RobotConfigFromJson(const nlohmann::json& j);

}  // namespace himm::sim
