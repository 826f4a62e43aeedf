#include "sql_stores.h"

namespace himm::server {

Status SqlVectors::LoadSpaces() {
  std::vector<EmbeddingSpace> spaces;
  HIMM_RETURN_IF_ERROR(db_.Read([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare("SELECT name, dimension, provider FROM embedding_spaces"));
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      spaces.push_back({st->Text(0), static_cast<uint32_t>(st->Int(1)), st->Text(2)});
    }
    st->Reset();
    return Status::Ok();
  }));
  MutexLock lock(spaces_mu_);
  spaces_ = std::move(spaces);
  return Status::Ok();
}

Status SqlVectors::RegisterSpaces(const std::vector<EmbeddingSpace>& spaces) {
  for (const auto& s : spaces) {
    if (auto dim = SpaceDimension(s.name); dim && *dim != s.dimension) {
      return Status::FailedPrecondition("embedding space '" + s.name +
                                        "' is stored with dimension " + std::to_string(*dim) +
                                        " but configured with " + std::to_string(s.dimension) +
                                        "; give the new model a new space name");
    }
  }
  HIMM_RETURN_IF_ERROR(db_.Write([spaces](Connection& c) -> Status {
    for (const auto& s : spaces) {
      HIMM_ASSIGN_OR_RETURN(Statement * st,
                            c.Prepare("INSERT INTO embedding_spaces (name, dimension, provider) "
                                      "VALUES (?, ?, ?) ON CONFLICT (name) DO UPDATE SET "
                                      "provider = excluded.provider"));
      HIMM_RETURN_IF_ERROR(
          st->Bind(1, s.name).Bind(2, int64_t{s.dimension}).Bind(3, s.provider).Run());
    }
    return Status::Ok();
  }));
  return LoadSpaces();
}

std::optional<uint32_t> SqlVectors::SpaceDimension(std::string_view space) const {
  MutexLock lock(spaces_mu_);
  for (const auto& s : spaces_) {
    if (s.name == space) return s.dimension;
  }
  return std::nullopt;
}

std::vector<EmbeddingSpace> SqlVectors::Spaces() const {
  MutexLock lock(spaces_mu_);
  return spaces_;
}

Result<std::vector<VectorRow>> SqlVectors::VectorsAfter(VectorKind kind, int64_t after_id,
                                                        uint32_t limit) const {
  const std::string sql =
      kind == VectorKind::kGlobal
          ? "SELECT g.observation_id, g.space, e.environment_id, e.uid, o.stamp_ns, g.vector "
            "FROM global_embeddings g JOIN observations o ON o.id = g.observation_id "
            "JOIN episodes e ON e.id = o.episode_id WHERE g.observation_id > ? "
            "ORDER BY g.observation_id LIMIT ?"
          : "SELECT r.id, r.embedding_space, e.environment_id, e.uid, o.stamp_ns, r.embedding "
            "FROM regions r JOIN observations o ON o.id = r.observation_id "
            "JOIN episodes e ON e.id = o.episode_id WHERE r.id > ? AND r.embedding IS NOT NULL "
            "ORDER BY r.id LIMIT ?";
  return db_.Read([&](Connection& c) -> Result<std::vector<VectorRow>> {
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare(sql));
    st->Bind(1, after_id).Bind(2, int64_t{limit});
    std::vector<VectorRow> out;
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      out.push_back(
          {st->Int(0), st->Text(1), st->Text(2), st->Text(3), st->Int(4), BlobFloats(st->Blob(5))});
    }
    st->Reset();
    return out;
  });
}

Result<std::vector<RegionRecord>> SqlVectors::GetRegions(const std::vector<int64_t>& ids) const {
  return db_.Read([&](Connection& c) -> Result<std::vector<RegionRecord>> {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT r.observation_id, e.uid, e.environment_id, o.step, o.stamp_ns, "
                  "o.px, o.py, o.pz, o.qx, o.qy, o.qz, o.qw, r.label, r.score, r.bx, r.by, "
                  "r.bw, r.bh, r.has_box_3d, r.min_x, r.min_y, r.min_z, r.max_x, r.max_y, "
                  "r.max_z FROM regions r JOIN observations o ON o.id = r.observation_id "
                  "JOIN episodes e ON e.id = o.episode_id WHERE r.id = ?"));
    std::vector<RegionRecord> out;
    out.reserve(ids.size());
    for (int64_t id : ids) {
      st->Bind(1, id);
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (row) {
        RegionRecord r;
        r.region_id = id;
        r.observation_id = st->Int(0);
        r.episode_id = st->Text(1);
        r.environment_id = st->Text(2);
        r.step = static_cast<uint32_t>(st->Int(3));
        r.stamp_ns = st->Int(4);
        r.pose = PoseColumns(*st, 5);
        r.label = st->Text(12);
        r.score = static_cast<float>(st->Real(13));
        r.box = {static_cast<float>(st->Real(14)), static_cast<float>(st->Real(15)),
                 static_cast<float>(st->Real(16)), static_cast<float>(st->Real(17))};
        if (st->Int(18)) {
          r.box_3d = BoxColumns(*st, 19);
        }
        out.push_back(std::move(r));
      }
      st->Reset();
    }
    return out;
  });
}

Result<std::vector<std::vector<float>>> SqlVectors::VectorValues(
    VectorKind kind, const std::vector<int64_t>& ids) const {
  const char* sql = kind == VectorKind::kGlobal
                        ? "SELECT vector FROM global_embeddings WHERE observation_id = ?"
                        : "SELECT embedding FROM regions WHERE id = ? AND embedding IS NOT NULL";
  return db_.Read([&](Connection& c) -> Result<std::vector<std::vector<float>>> {
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare(sql));
    std::vector<std::vector<float>> out(ids.size());
    for (size_t i = 0; i < ids.size(); ++i) {
      st->Bind(1, ids[i]);
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (row) out[i] = BlobFloats(st->Blob(0));
      st->Reset();
    }
    return out;
  });
}

}  // namespace himm::server
