#include "himm/sim/robot_config.h"

#include "himm/common/field_count.h"

// The JSON form of each options struct, its members listed once here; each list is checked
// against the struct's member count, so a member added to an options struct and not here
// fails the build rather than silently taking its default in every robot.
#define HIMM_JSON_STRUCT(Type, count, ...)                                                 \
  static_assert(::himm::MemberCount<Type>() == (count),                                    \
                #Type " has a member its JSON form (sim/src/robot_config.cc) leaves out"); \
  NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(Type, __VA_ARGS__)

namespace himm {
HIMM_JSON_STRUCT(MapOptions, 11, cell_size, floor_z, min_obstacle_height, max_obstacle_height,
                 max_depth, explored_radius, pixel_stride, min_frontier_cells, min_unknown_region,
                 frontier_match_distance, max_cells_per_side)
}  // namespace himm

namespace himm::client {
HIMM_JSON_STRUCT(CallOptions, 1, timeout_ms)
}  // namespace himm::client

namespace himm::wire {
HIMM_JSON_STRUCT(SecurityOptions, 4, enable, keystore, enclave, strategy)
HIMM_JSON_STRUCT(DdsOptions, 17, domain, partition, shm_segment_bytes, socket_buffer_bytes,
                 interfaces, initial_peers, transport, tcp_port, discovery_servers,
                 udp_max_message_bytes, max_bytes_per_second, heartbeat_period_ms, reply_wait_ms,
                 shared_memory, server_discovery_ms, allow_other_servers, security)
}  // namespace himm::wire

namespace himm::agent {
HIMM_JSON_STRUCT(NavigationOptions, 11, blocked_distance, clearance, clearance_cost, unknown_cost,
                 leave_cost, max_drive_turn, bump_ahead, stuck_bumps, stuck_window, stuck_progress,
                 look_turn)
HIMM_JSON_STRUCT(ExplorationOptions, 11, look_around_steps, patience_steps, frontier_reach,
                 frontier_step_budget, dead_end_radius, frontier_retries, min_floor_cells,
                 floor_penalty, recall_goal_radius, recall_view_reach, recall_goal_looks)
HIMM_JSON_STRUCT(VerificationOptions, 6, merge_radius, approach_margin, max_unseen_steps,
                 room_view_distance, min_room_views, min_colour_views)
HIMM_JSON_STRUCT(AnsweringOptions, 2, max_checks, look_offset)
HIMM_JSON_STRUCT(AgentOptions, 24, episodic, semantic, max_steps, recall_k, recall_evidence_k,
                 recall_cooldown_steps, rules_k, min_rule_similarity, rule_support,
                 min_detection_score, verify_distance, close_distance, answer_votes,
                 rule_answer_votes, stop_distance, step_length, landmark_radius, landmark_bonus,
                 navigation, exploration, verification, answering, map, call)
}  // namespace himm::agent

namespace himm::sim {

using nlohmann::json;

json ToJson(const RobotConfig& c) {
  json plans = json::array();
  for (const EpisodePlan& p : c.plans) plans.push_back(ToJson(p));
  return {{"plans", plans},   {"out", c.out},     {"png_dir", c.png_dir},
          {"trace", c.trace}, {"agent", c.agent}, {"dds", c.dds}};
}

namespace {

// `j` read into `value`; nlohmann names the type it wanted, not the member, so a failure
// names the member whose value alone fails ("agent.max_steps").
template <class T>
Status Read(const json& j, const std::string& where, T& value) {
  try {
    j.get_to(value);
    return Status::Ok();
  } catch (const json::exception& e) {
    std::string member = where;
    if (j.is_object()) {
      for (const auto& [key, v] : j.items()) {
        try {
          T probe{};
          json{{key, v}}.get_to(probe);
        } catch (const json::exception&) {
          member += "." + key;
          break;
        }
      }
    }
    return Status::InvalidArgument("robot configuration: " + member + ": " + e.what());
  }
}

}  // namespace

Result<RobotConfig> RobotConfigFromJson(const json& j) {
  if (!j.is_object()) return Status::InvalidArgument("a robot configuration is a JSON object");
  RobotConfig c;
  HIMM_RETURN_IF_ERROR(Read(j.value("out", json(c.out)), "out", c.out));
  HIMM_RETURN_IF_ERROR(Read(j.value("png_dir", json(c.png_dir)), "png_dir", c.png_dir));
  HIMM_RETURN_IF_ERROR(Read(j.value("trace", json(c.trace)), "trace", c.trace));
  if (j.contains("agent")) HIMM_RETURN_IF_ERROR(Read(j.at("agent"), "agent", c.agent));
  if (j.contains("dds")) HIMM_RETURN_IF_ERROR(Read(j.at("dds"), "dds", c.dds));
  if (c.out.empty()) return Status::InvalidArgument("robot configuration: \"out\" is missing");
  const json plans = j.value("plans", json::array());
  if (!plans.is_array())
    return Status::InvalidArgument("robot configuration: \"plans\" is not an array");
  for (size_t i = 0; i < plans.size(); ++i) {
    auto plan = PlanFromJson(plans[i]);
    if (!plan.ok()) return plan.status().WithContext("plans[" + std::to_string(i) + "]");
    c.plans.push_back(std::move(*plan));
  }
  return c;
}

}  // namespace himm::sim
