#include "sql_stores.h"

#include <algorithm>
#include <map>

#include "himm/common/text.h"

namespace himm::server {

Result<std::optional<StoredMap>> SqlMaps::GetMap(const std::string& id) const {
  return db_.Read([&](Connection& c) -> Result<std::optional<StoredMap>> {
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare("SELECT e.id, m.state, m.last_observation_id, "
                                                    "m.observations, m.last_step, m.step_ordered "
                                                    "FROM episodes e LEFT JOIN maps m "
                                                    "ON m.episode_id = e.id WHERE e.uid = ?"));
    st->Bind(1, id);
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) return Status::NotFound("unknown episode '" + id + "'");
    std::optional<StoredMap> out;
    if (!st->IsNull(1)) {
      out = StoredMap{st->Blob(1), st->Int(2), static_cast<uint32_t>(st->Int(3)), st->Int(4),
                      st->Int(5) != 0};
    }
    st->Reset();
    return out;
  });
}

namespace {

// Inserts the instances `e` created (setting their ids), then its sightings and absences;
// evidence already stored (a batch replayed after a crash between the two) is kept once.
Status PutObjectEvidence(Connection& c, ObjectEvidence& e, int64_t now_ns) {
  std::vector<ObjectInstance>& objects = *e.instances;
  HIMM_ASSIGN_OR_RETURN(Statement * add,
                        c.Prepare("INSERT INTO objects (environment_id, label, attributes, "
                                  "created_ns) VALUES (?, ?, ?, ?) RETURNING id"));
  for (size_t i : e.created) {
    ObjectInstance& o = objects.at(i);
    add->Bind(1, o.environment_id)
        .Bind(2, o.label)
        .Bind(3, JoinWords(o.attributes))
        .Bind(4, now_ns);
    HIMM_ASSIGN_OR_RETURN(o.id, InsertReturningId(*add));
  }
  HIMM_ASSIGN_OR_RETURN(Statement * seen,
                        c.Prepare("INSERT INTO object_sightings (object_id, region_id) VALUES (?, "
                                  "?) ON CONFLICT DO NOTHING"));
  for (const auto& s : e.sightings) {
    HIMM_RETURN_IF_ERROR(seen->Bind(1, objects.at(s.instance).id).Bind(2, s.region_id).Run());
  }
  HIMM_ASSIGN_OR_RETURN(Statement * gone,
                        c.Prepare("INSERT INTO object_absences (object_id, observation_id, "
                                  "missed) VALUES (?, ?, ?) ON CONFLICT DO NOTHING"));
  for (const auto& a : e.absences) {
    HIMM_RETURN_IF_ERROR(gone->Bind(1, objects.at(a.instance).id)
                             .Bind(2, a.observation_id)
                             .Bind(3, int64_t{a.missed ? 1 : 0})
                             .Run());
  }
  return Status::Ok();
}

}  // namespace

Status SqlMaps::PutMap(const std::string& id, const StoredMap& map, ObjectEvidence* objects) {
  const int64_t now = db_.clock().NowNs();
  return db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("INSERT INTO maps (episode_id, state, last_observation_id, observations, "
                  "updated_ns, last_step, step_ordered) "
                  "SELECT id, ?2, ?3, ?4, ?5, ?6, ?7 FROM episodes WHERE uid = ?1 "
                  "ON CONFLICT (episode_id) DO UPDATE SET state = excluded.state, "
                  "last_observation_id = excluded.last_observation_id, "
                  "observations = excluded.observations, updated_ns = excluded.updated_ns, "
                  "last_step = excluded.last_step, step_ordered = excluded.step_ordered"));
    HIMM_RETURN_IF_ERROR(st->Bind(1, id)
                             .BindBlob(2, map.state.data(), map.state.size())
                             .Bind(3, map.last_observation_id)
                             .Bind(4, int64_t{map.observations})
                             .Bind(5, now)
                             .Bind(6, map.last_step)
                             .Bind(7, int64_t{map.step_ordered ? 1 : 0})
                             .Run());
    if (c.Changes() == 0) return Status::NotFound("unknown episode '" + id + "'");
    if (objects == nullptr || objects->instances == nullptr) return Status::Ok();
    return PutObjectEvidence(c, *objects, now);
  });
}

namespace {

// The regions with a 3D box of the observations in `inputs`, into them.
Status ReadMapRegions(Connection& c, std::vector<MapInput>& inputs) {
  if (inputs.empty()) return Status::Ok();
  std::map<int64_t, MapInput*> by_id;
  for (MapInput& in : inputs) by_id.emplace(in.observation_id, &in);
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("SELECT observation_id, id, label, min_x, min_y, min_z, max_x, max_y, max_z, "
                "embedding_space, embedding FROM regions WHERE observation_id BETWEEN ? AND ? "
                "AND has_box_3d = 1 ORDER BY observation_id, idx"));
  st->Bind(1, by_id.begin()->first).Bind(2, by_id.rbegin()->first);
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) break;
    const auto at = by_id.find(st->Int(0));
    if (at == by_id.end()) continue;  // another episode's observation
    StoredRegion r;
    r.region_id = st->Int(1);
    r.label = st->Text(2);
    r.box = BoxColumns(*st, 3);
    r.embedding = EmbeddingColumns(*st, 9, 10);
    at->second->regions.push_back(std::move(r));
  }
  st->Reset();
  return Status::Ok();
}

}  // namespace

Result<std::vector<MapInput>> SqlMaps::MapInputs(const std::string& id, int64_t after_step,
                                                 uint32_t limit) const {
  return db_.Read([&](Connection& c) -> Result<std::vector<MapInput>> {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT o.id, o.px, o.py, o.pz, o.qx, o.qy, o.qz, o.qw, o.width, o.height, "
                  "o.fx, o.fy, o.cx, o.cy, i.depth_encoding, i.depth, e.environment_id, o.step, "
                  "o.stamp_ns FROM observations o "
                  "JOIN episodes e ON e.id = o.episode_id "
                  "JOIN observation_images i ON i.observation_id = o.id "
                  "WHERE e.uid = ? AND o.step > ? ORDER BY o.step LIMIT ?"));
    st->Bind(1, id).Bind(2, after_step).Bind(3, int64_t{limit});
    std::vector<MapInput> out;
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      MapInput in;
      in.observation_id = st->Int(0);
      in.pose = PoseColumns(*st, 1);
      in.intrinsics = {static_cast<uint32_t>(st->Int(8)),
                       static_cast<uint32_t>(st->Int(9)),
                       st->Real(10),
                       st->Real(11),
                       st->Real(12),
                       st->Real(13)};
      if (auto e = ParseImageEncoding(st->Text(14)); e.ok()) in.depth.encoding = *e;
      in.depth.data = st->Blob(15);
      in.environment_id = st->Text(16);
      in.step = static_cast<uint32_t>(st->Int(17));
      in.stamp_ns = st->Int(18);
      out.push_back(std::move(in));
    }
    st->Reset();
    HIMM_RETURN_IF_ERROR(ReadMapRegions(c, out));
    return out;
  });
}

namespace {

// The instances of `where` ("b.environment_id = ?1" or "b.id = ?1", bound by `bind`) with
// what their stored sightings and absences of observations stamped before `before_ns` (0:
// all) sum to; see MapStore::Objects.
template <typename Bind>
Result<std::vector<ObjectInstance>> ReadObjects(Connection& c, const std::string& where, Bind bind,
                                                int64_t before_ns = 0) {
  // Parameter 9 is the cut-off, whatever `where` binds.
  const std::string before = " AND (?9 = 0 OR ob.stamp_ns < ?9)";
  // Each instance's sightings in time order: the last one gives its box and embedding, and
  // each its region label's reading of the attributes.
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("SELECT b.id, b.label, r.label, ob.stamp_ns, r.min_x, r.min_y, r.min_z, "
                "r.max_x, r.max_y, r.max_z, r.embedding_space, r.embedding, b.environment_id, r.id "
                "FROM objects b JOIN object_sightings s ON s.object_id = b.id "
                "JOIN regions r ON r.id = s.region_id "
                "JOIN observations ob ON ob.id = r.observation_id WHERE " +
                where + before + " ORDER BY b.id, ob.stamp_ns, r.id"));
  bind(*st);
  st->Bind(9, before_ns);
  std::vector<ObjectInstance> out;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) break;
    if (out.empty() || out.back().id != st->Int(0)) {
      ObjectInstance o;
      o.id = st->Int(0);
      o.environment_id = st->Text(12);
      o.label = st->Text(1);
      o.first_seen_ns = st->Int(3);
      out.push_back(std::move(o));
    }
    ObjectInstance& o = out.back();
    ++o.sightings;
    o.last_seen_ns = st->Int(3);
    o.box = BoxColumns(*st, 4);
    o.last_region_id = st->Int(13);
    o.embedding = EmbeddingColumns(*st, 10, 11);
    // Counted as the tracker counts them (objects.attributes keeps the first sighting's).
    o.attributes = VoteAttributes(o.attribute_votes, SplitLabel(st->Text(2)).second, o.attributes);
  }
  st->Reset();
  HIMM_ASSIGN_OR_RETURN(
      Statement * ab, c.Prepare("SELECT a.object_id, ob.stamp_ns, a.missed FROM object_absences a "
                                "JOIN objects b ON b.id = a.object_id "
                                "JOIN observations ob ON ob.id = a.observation_id WHERE " +
                                where + before + " ORDER BY a.object_id"));
  bind(*ab);
  ab->Bind(9, before_ns);
  size_t at = 0;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, ab->Step());
    if (!row) break;
    const int64_t object = ab->Int(0), stamp = ab->Int(1);
    while (at < out.size() && out[at].id < object) ++at;
    if (at == out.size() || out[at].id != object) continue;
    ObjectInstance& o = out[at];
    const bool missed = ab->Int(2) != 0;
    int64_t& last = missed ? o.last_missed_ns : o.last_absent_ns;
    last = std::max(last, stamp);
    if (stamp > o.last_seen_ns) ++(missed ? o.misses : o.absences);
  }
  ab->Reset();
  return out;
}

}  // namespace

Result<std::vector<ObjectInstance>> SqlMaps::Objects(const std::string& environment,
                                                     const std::string& label,
                                                     int64_t before_ns) const {
  return db_.Read([&](Connection& c) {
    if (label.empty()) {
      return ReadObjects(
          c, "b.environment_id = ?1", [&](Statement& st) { st.Bind(1, environment); }, before_ns);
    }
    return ReadObjects(
        c, "b.environment_id = ?1 AND b.label = ?2",
        [&](Statement& st) { st.Bind(1, environment).Bind(2, label); }, before_ns);
  });
}

Result<std::map<int64_t, ObjectInstance>> SqlMaps::ObjectsOfRegions(
    const std::vector<int64_t>& region_ids, int64_t before_ns) const {
  std::map<int64_t, ObjectInstance> out;
  if (region_ids.empty()) return out;
  // The ids as one JSON array parameter, so that one prepared statement serves any count.
  std::string ids = "[";
  for (const int64_t id : region_ids) ids += (ids.size() > 1 ? "," : "") + std::to_string(id);
  ids += "]";
  const std::string kOfRegions =
      "SELECT region_id, object_id FROM object_sightings WHERE region_id IN (" +
      IdsOfJsonArray(db_.dialect(), 1) + ")";
  return db_.Read([&](Connection& c) -> Result<std::map<int64_t, ObjectInstance>> {
    HIMM_ASSIGN_OR_RETURN(
        std::vector<ObjectInstance> objects,
        ReadObjects(
            c, "b.id IN (SELECT object_id FROM (" + kOfRegions + ") AS of_regions)",
            [&](Statement& st) { st.Bind(1, ids); }, before_ns));
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare(kOfRegions));
    st->Bind(1, ids);
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      const int64_t region = st->Int(0), object = st->Int(1);
      const auto it =
          std::lower_bound(objects.begin(), objects.end(), object,
                           [](const ObjectInstance& o, int64_t id) { return o.id < id; });
      if (it != objects.end() && it->id == object) out.emplace(region, *it);
    }
    st->Reset();
    return out;
  });
}

Result<std::pair<ObjectInstance, std::vector<ObjectEvent>>> SqlMaps::ObjectHistory(
    int64_t id) const {
  using History = std::pair<ObjectInstance, std::vector<ObjectEvent>>;
  return db_.Read([&](Connection& c) -> Result<History> {
    HIMM_ASSIGN_OR_RETURN(auto found,
                          ReadObjects(c, "b.id = ?1", [&](Statement& st) { st.Bind(1, id); }));
    if (found.empty()) return Status::NotFound("unknown object " + std::to_string(id));
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT 0, e.uid, ob.step, ob.stamp_ns, ob.px, ob.py, ob.pz, ob.qx, ob.qy, "
                  "ob.qz, ob.qw, r.min_x, r.min_y, r.min_z, r.max_x, r.max_y, r.max_z, ob.id "
                  "FROM object_sightings s JOIN regions r ON r.id = s.region_id "
                  "JOIN observations ob ON ob.id = r.observation_id "
                  "JOIN episodes e ON e.id = ob.episode_id WHERE s.object_id = ?1 "
                  "UNION ALL "
                  "SELECT 1, e.uid, ob.step, ob.stamp_ns, ob.px, ob.py, ob.pz, ob.qx, ob.qy, "
                  "ob.qz, ob.qw, 0, 0, 0, 0, 0, 0, ob.id FROM object_absences a "
                  "JOIN observations ob ON ob.id = a.observation_id "
                  "JOIN episodes e ON e.id = ob.episode_id WHERE a.object_id = ?1 "
                  "AND a.missed = 0 ORDER BY 4, 18"));
    st->Bind(1, id);
    History h{std::move(found.front()), {}};
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      ObjectEvent e;
      e.absent = st->Int(0) != 0;
      e.episode_id = st->Text(1);
      e.step = static_cast<uint32_t>(st->Int(2));
      e.stamp_ns = st->Int(3);
      e.pose = PoseColumns(*st, 4);
      e.box = BoxColumns(*st, 11);
      h.second.push_back(std::move(e));
    }
    st->Reset();
    return h;
  });
}

Result<bool> SqlMaps::HasLateObservations(const std::string& id, int64_t step,
                                          int64_t after_id) const {
  return db_.Read([&](Connection& c) -> Result<bool> {
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare("SELECT 1 FROM observations o JOIN episodes e "
                                    "ON e.id = o.episode_id WHERE e.uid = ? AND o.id > ? "
                                    "AND o.step <= ? LIMIT 1"));
    st->Bind(1, id).Bind(2, after_id).Bind(3, step);
    HIMM_ASSIGN_OR_RETURN(bool late, st->Step());
    st->Reset();
    return late;
  });
}

Result<std::vector<std::string>> SqlMaps::EpisodesWithStaleMaps() const {
  return db_.Read([&](Connection& c) -> Result<std::vector<std::string>> {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT e.uid FROM episodes e LEFT JOIN maps m ON m.episode_id = e.id "
                  "WHERE COALESCE(m.step_ordered, 1) = 0 OR EXISTS (SELECT 1 FROM observations o "
                  "WHERE o.episode_id = e.id AND (o.id > COALESCE(m.last_observation_id, 0) "
                  "OR o.step > COALESCE(m.last_step, -1)))"));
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
