#include "observation_rows.h"

#include "database.h"
#include "proto/himm_store.pb.h"
#include "text_repair.h"

namespace himm::server {
namespace {

Status InsertRegion(Connection& c, int64_t obs_id, int64_t idx, const Region& r) {
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("INSERT INTO regions (observation_id, idx, label, score, bx, by, bw, bh, mask, "
                "has_box_3d, min_x, min_y, min_z, max_x, max_y, max_z, embedding_space, "
                "embedding, source) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)"));
  st->Bind(1, obs_id)
      .Bind(2, idx)
      .Bind(3, r.label)
      .Bind(4, double{r.score})
      .Bind(5, double{r.box.x})
      .Bind(6, double{r.box.y})
      .Bind(7, double{r.box.width})
      .Bind(8, double{r.box.height});
  if (r.mask_png.empty())
    st->BindNull(9);
  else
    st->BindBlob(9, r.mask_png.data(), r.mask_png.size());
  st->Bind(10, int64_t{r.box_3d.has_value()});
  for (int i = 0; i < 3; ++i) {
    if (r.box_3d) {
      st->Bind(11 + i, r.box_3d->min[i]).Bind(14 + i, r.box_3d->max[i]);
    } else {
      st->BindNull(11 + i).BindNull(14 + i);
    }
  }
  const auto emb = FloatBlob(r.embedding.values);
  if (r.embedding.empty()) {
    st->BindNull(17).BindNull(18);
  } else {
    st->Bind(17, r.embedding.space).BindBlob(18, emb.data(), emb.size());
  }
  st->Bind(19, r.source);
  return st->Run();
}

Result<std::vector<Region>> ReadRegions(Connection& c, int64_t obs_id, bool include_images) {
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("SELECT label, score, bx, by, bw, bh, CASE WHEN ?2 <> 0 THEN mask END, has_box_3d, "
                "min_x, min_y, min_z, max_x, max_y, max_z, embedding_space, embedding, source "
                "FROM regions WHERE observation_id = ?1 ORDER BY idx"));
  st->Bind(1, obs_id).Bind(2, int64_t{include_images});
  std::vector<Region> out;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) break;
    Region r;
    r.label = st->Text(0);
    r.score = static_cast<float>(st->Real(1));
    r.box = {static_cast<float>(st->Real(2)), static_cast<float>(st->Real(3)),
             static_cast<float>(st->Real(4)), static_cast<float>(st->Real(5))};
    r.mask_png = st->Blob(6);
    if (st->Int(7)) {
      r.box_3d = BoxColumns(*st, 8);
    }
    if (!st->IsNull(14)) {
      r.embedding.space = st->Text(14);
      r.embedding.values = BlobFloats(st->Blob(15));
    }
    r.source = st->Text(16);
    out.push_back(std::move(r));
  }
  st->Reset();
  return out;
}

}  // namespace

Status InsertRegions(Connection& c, int64_t obs_id, int64_t first_idx,
                     const std::vector<Region>& regions) {
  for (size_t i = 0; i < regions.size(); ++i) {
    HIMM_RETURN_IF_ERROR(InsertRegion(c, obs_id, first_idx + static_cast<int64_t>(i), regions[i]));
  }
  return Status::Ok();
}

// Columns read by ReadObservationRow; ?3 says whether image payloads come along.
const char* const kObservationSelect =
    "SELECT o.id, o.stamp_ns, o.px, o.py, o.pz, o.qx, o.qy, o.qz, o.qw, "
    "o.width, o.height, o.fx, o.fy, o.cx, o.cy, o.cognitive_state, o.log, "
    "i.rgb_encoding, i.depth_encoding, "
    "CASE WHEN ?3 <> 0 THEN i.rgb END, CASE WHEN ?3 <> 0 THEN i.depth END, "
    "g.space, g.vector, o.step, e.uid FROM observations o "
    "JOIN episodes e ON e.id = o.episode_id "
    "JOIN observation_images i ON i.observation_id = o.id "
    "LEFT JOIN global_embeddings g ON g.observation_id = o.id ";

// Reads the current row of a kObservationSelect statement, with its regions, and resets it.
Result<StoredObservation> ReadObservationRow(Connection& c, Statement& row, bool include_images) {
  Statement* st = &row;
  StoredObservation out;
  Observation& o = out.observation;
  out.observation_id = st->Int(0);
  o.episode_id = st->Text(24);
  o.step = static_cast<uint32_t>(st->Int(23));
  o.stamp_ns = st->Int(1);
  o.pose = PoseColumns(*st, 2);
  o.intrinsics = {static_cast<uint32_t>(st->Int(9)),
                  static_cast<uint32_t>(st->Int(10)),
                  st->Real(11),
                  st->Real(12),
                  st->Real(13),
                  st->Real(14)};
  Status parsed = Status::Ok();
  if (auto cs = ParseCognitiveState(st->Text(15)); cs.ok()) {
    o.cognitive_state = *cs;
  } else {
    parsed = cs.status();
  }
  if (!st->IsNull(16)) {
    if (auto log = ParseStepLog(st->Blob(16))) {
      o.decision_log = std::move(*log);
    } else {
      parsed = Status::DataLoss("observation " + std::to_string(out.observation_id) +
                                ": step log is corrupt");
    }
  }
  if (auto e = ParseImageEncoding(st->Text(17)); e.ok()) o.rgb.encoding = *e;
  if (auto e = ParseImageEncoding(st->Text(18)); e.ok()) o.depth.encoding = *e;
  o.rgb.data = st->Blob(19);
  o.depth.data = st->Blob(20);
  if (!st->IsNull(21)) {
    o.global_embedding.space = st->Text(21);
    o.global_embedding.values = BlobFloats(st->Blob(22));
  }
  st->Reset();
  HIMM_RETURN_IF_ERROR(parsed);
  HIMM_ASSIGN_OR_RETURN(o.regions, ReadRegions(c, out.observation_id, include_images));
  return out;
}

// The observation's rows: metadata, images, global embedding, regions. Returns its id.
Result<int64_t> InsertObservation(Connection& c, int64_t episode_row, const Observation& o,
                                  int64_t digest, const std::vector<uint8_t>& log_blob) {
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("INSERT INTO observations (episode_id, step, stamp_ns, px, py, pz, qx, qy, "
                "qz, qw, width, height, fx, fy, cx, cy, cognitive_state, log, digest) "
                "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?) RETURNING id"));
  const auto& p = o.pose.position;
  const auto& r = o.pose.orientation;
  const auto& k = o.intrinsics;
  st->Bind(1, episode_row)
      .Bind(2, int64_t{o.step})
      .Bind(3, o.stamp_ns)
      .Bind(4, p.x())
      .Bind(5, p.y())
      .Bind(6, p.z())
      .Bind(7, r.x())
      .Bind(8, r.y())
      .Bind(9, r.z())
      .Bind(10, r.w())
      .Bind(11, int64_t{k.width})
      .Bind(12, int64_t{k.height})
      .Bind(13, k.fx)
      .Bind(14, k.fy)
      .Bind(15, k.cx)
      .Bind(16, k.cy)
      .Bind(17, ToString(o.cognitive_state))
      .BindBlob(18, log_blob.data(), log_blob.size())
      .Bind(19, digest);
  HIMM_ASSIGN_OR_RETURN(const int64_t obs_id, InsertReturningId(*st));

  HIMM_ASSIGN_OR_RETURN(Statement * im, c.Prepare("INSERT INTO observation_images (observation_id, "
                                                  "rgb_encoding, rgb, depth_encoding, depth) "
                                                  "VALUES (?,?,?,?,?)"));
  im->Bind(1, obs_id)
      .Bind(2, ToString(o.rgb.encoding))
      .BindBlob(3, o.rgb.data.data(), o.rgb.data.size())
      .Bind(4, ToString(o.depth.encoding));
  if (o.depth.empty()) {
    im->BindNull(5);
  } else {
    im->BindBlob(5, o.depth.data.data(), o.depth.data.size());
  }
  HIMM_RETURN_IF_ERROR(im->Run());

  if (!o.global_embedding.empty()) {
    const auto blob = FloatBlob(o.global_embedding.values);
    HIMM_ASSIGN_OR_RETURN(Statement * ge,
                          c.Prepare("INSERT INTO global_embeddings (observation_id, space, "
                                    "vector) VALUES (?,?,?)"));
    HIMM_RETURN_IF_ERROR(ge->Bind(1, obs_id)
                             .Bind(2, o.global_embedding.space)
                             .BindBlob(3, blob.data(), blob.size())
                             .Run());
  }
  HIMM_RETURN_IF_ERROR(InsertRegions(c, obs_id, 0, o.regions));
  return obs_id;
}

}  // namespace himm::server
