#include "himm/common/json_codec.h"

namespace himm {

using nlohmann::json;

json ToJson(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json ToJson(const Pose& p) {
  const auto& q = p.orientation;
  return {{"position", ToJson(p.position)}, {"orientation", {q.x(), q.y(), q.z(), q.w()}}};
}

json ToJson(const Intrinsics& k) {
  return {{"width", k.width}, {"height", k.height}, {"fx", k.fx},
          {"fy", k.fy},       {"cx", k.cx},         {"cy", k.cy}};
}

json SuccessJson(Success s) {
  if (s == Success::kUnknown) return nullptr;
  return s == Success::kYes;
}

json ToJson(const Box3D& b) { return {{"min", ToJson(b.min)}, {"max", ToJson(b.max)}}; }

json ToJson(const Episode& e) {
  json trajectory = json::array();
  for (const auto& p : e.ground_truth_trajectory) trajectory.push_back(ToJson(p));
  json j = {{"episode_id", e.episode_id},
            {"environment_id", e.environment_id},
            {"robot_id", e.robot_id},
            {"task_kind", ToString(e.task_kind)},
            {"instruction", e.instruction},
            {"split", ToString(e.split)},
            {"start_ns", e.start_ns},
            {"end_ns", e.end_ns},
            {"outcome",
             {{"success", SuccessJson(e.outcome.success)},
              {"reported_done", e.outcome.reported_done},
              {"answer", e.outcome.answer},
              {"path_length", e.outcome.path_length}}},
            {"ground_truth", {{"answer", e.ground_truth_answer}, {"trajectory", trajectory}}}};
  if (!e.category.empty()) j["category"] = e.category;  // absent when empty, as files had it
  return j;
}

std::string DumpJson(const nlohmann::json& j, int indent) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace himm
