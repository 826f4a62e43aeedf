#include "sqlite_stores.h"

namespace himm::server {

Result<std::optional<StoredMap>> SqliteMaps::GetMap(const std::string& id) const {
  return db_.Read([&](Connection& c) -> Result<std::optional<StoredMap>> {
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare("SELECT e.id, m.state, m.last_observation_id, "
                                    "m.observations FROM episodes e LEFT JOIN maps m "
                                    "ON m.episode_id = e.id WHERE e.uid = ?"));
    st->Bind(1, id);
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) return Status::NotFound("unknown episode '" + id + "'");
    std::optional<StoredMap> out;
    if (!st->IsNull(1)) {
      out = StoredMap{st->Blob(1), st->Int(2), static_cast<uint32_t>(st->Int(3))};
    }
    st->Reset();
    return out;
  });
}

Status SqliteMaps::PutMap(const std::string& id, const StoredMap& map) {
  const int64_t now = db_.clock().NowNs();
  return db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("INSERT INTO maps (episode_id, state, last_observation_id, observations, "
                  "updated_ns) SELECT id, ?2, ?3, ?4, ?5 FROM episodes WHERE uid = ?1 "
                  "ON CONFLICT (episode_id) DO UPDATE SET state = excluded.state, "
                  "last_observation_id = excluded.last_observation_id, "
                  "observations = excluded.observations, updated_ns = excluded.updated_ns"));
    HIMM_RETURN_IF_ERROR(st->Bind(1, id)
                             .BindBlob(2, map.state.data(), map.state.size())
                             .Bind(3, map.last_observation_id)
                             .Bind(4, int64_t{map.observations})
                             .Bind(5, now)
                             .Run());
    if (c.Changes() == 0) return Status::NotFound("unknown episode '" + id + "'");
    return Status::Ok();
  });
}

Result<std::vector<MapInput>> SqliteMaps::MapInputs(const std::string& id, int64_t after_id,
                                                    uint32_t limit) const {
  return db_.Read([&](Connection& c) -> Result<std::vector<MapInput>> {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT o.id, o.px, o.py, o.pz, o.qx, o.qy, o.qz, o.qw, o.width, o.height, "
                  "o.fx, o.fy, o.cx, o.cy, i.depth_encoding, i.depth FROM observations o "
                  "JOIN episodes e ON e.id = o.episode_id "
                  "JOIN observation_images i ON i.observation_id = o.id "
                  "WHERE e.uid = ? AND o.id > ? ORDER BY o.id LIMIT ?"));
    st->Bind(1, id).Bind(2, after_id).Bind(3, int64_t{limit});
    std::vector<MapInput> out;
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      MapInput in;
      in.observation_id = st->Int(0);
      in.pose.position = {st->Real(1), st->Real(2), st->Real(3)};
      in.pose.orientation = Eigen::Quaterniond(st->Real(7), st->Real(4), st->Real(5), st->Real(6));
      in.intrinsics = {static_cast<uint32_t>(st->Int(8)),
                       static_cast<uint32_t>(st->Int(9)),
                       st->Real(10),
                       st->Real(11),
                       st->Real(12),
                       st->Real(13)};
      if (auto e = ParseImageEncoding(st->Text(14)); e.ok()) in.depth.encoding = *e;
      in.depth.data = st->Blob(15);
      out.push_back(std::move(in));
    }
    st->Reset();
    return out;
  });
}

Result<std::vector<std::string>> SqliteMaps::EpisodesWithStaleMaps() const {
  return db_.Read([&](Connection& c) -> Result<std::vector<std::string>> {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT e.uid FROM episodes e LEFT JOIN maps m ON m.episode_id = e.id "
                  "WHERE (SELECT MAX(o.id) FROM observations o WHERE o.episode_id = e.id) > "
                  "COALESCE(m.last_observation_id, 0)"));
    std::vector<std::string> out;
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      out.push_back(st->Text(0));
    }
    st->Reset();
    return out;
  });
}

}  // namespace himm::server
