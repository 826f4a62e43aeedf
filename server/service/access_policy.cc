#include "himm/server/access_policy.h"

#include "himm/wire/dds_options.h"

namespace himm::server {
namespace {

std::string Joined(const std::vector<std::string>& parts) {
  std::string s;
  for (const std::string& p : parts) {
    if (!s.empty()) s += ',';
    s += p.empty() ? "<default>" : p;
  }
  return s.empty() ? "<default>" : s;
}

}  // namespace

std::string Caller::ToString() const {
  switch (kind) {
    case Kind::kAnyone:
      return "an unauthenticated client";
    case Kind::kAdmin:
      return "admin (partition " + partitions + ")";
    case Kind::kRobot:
      return "robot '" + robot_id + "'";
    case Kind::kOther:
      break;
  }
  return "an identity of partitions " + partitions;
}

Caller AuthenticatedCaller(std::string_view base, const std::vector<std::string>& partitions) {
  Caller c;
  c.partitions = Joined(partitions);
  if (std::string robot = wire::RobotOfPartitions(base, partitions); !robot.empty()) {
    c.kind = Caller::Kind::kRobot;
    c.robot_id = std::move(robot);
  } else if ((partitions.empty() && base.empty()) ||
             (partitions.size() == 1 && partitions.front() == base)) {
    c.kind = Caller::Kind::kAdmin;
  } else {
    c.kind = Caller::Kind::kOther;
  }
  return c;
}

Status AccessPolicy::MayBegin(const Caller& caller, const Episode& episode) const {
  if (caller.kind == Caller::Kind::kRobot && episode.robot_id != caller.robot_id) {
    return Status::PermissionDenied(caller.ToString() + " may begin episodes only as itself; " +
                                    (episode.episode_id.empty()
                                         ? std::string("the new episode")
                                         : "episode '" + episode.episode_id + "'") +
                                    " names robot_id '" + episode.robot_id + "'");
  }
  return MayWrite(caller, "begin_episode", episode.episode_id);
}

Status AccessPolicy::MayWrite(const Caller& caller, std::string_view service,
                              const std::string& episode_id) const {
  switch (caller.kind) {
    case Caller::Kind::kAnyone:
    case Caller::Kind::kAdmin:
      return Status::Ok();
    case Caller::Kind::kOther:
      return Status::PermissionDenied(caller.ToString() + " may not call " + std::string(service) +
                                      " (episode '" + episode_id +
                                      "'): its partitions prove no robot and no admin");
    case Caller::Kind::kRobot:
      break;
  }
  if (episode_id.empty()) return Status::Ok();
  Result<Episode> stored = episodes_.GetEpisode(episode_id);
  if (!stored.ok()) return stored.status().IsNotFound() ? Status::Ok() : stored.status();
  if (stored->robot_id == caller.robot_id) return Status::Ok();
  return Status::PermissionDenied(caller.ToString() + " may not write episode '" + episode_id +
                                  "' (" + std::string(service) + "): it belongs to robot '" +
                                  stored->robot_id + "'");
}

Status AccessPolicy::MayAdminister(const Caller& caller, std::string_view service) {
  if (caller.kind == Caller::Kind::kAnyone || caller.kind == Caller::Kind::kAdmin) {
    return Status::Ok();
  }
  return Status::PermissionDenied(caller.ToString() + " may not call " + std::string(service) +
                                  ": it is for admins");
}

}  // namespace himm::server
