#include <cstdio>

#include "himm/common/digest.h"
#include "observation_rows.h"
#include "proto/himm_store.pb.h"
#include "sql_stores.h"

namespace himm::server {
namespace {

constexpr const char* kEpisodeColumns =
    "uid, environment_id, robot_id, task_kind, instruction, split, start_ns, end_ns, success, "
    "answer, path_length, ground_truth_answer, ground_truth_trajectory, observation_count, id, "
    "category, reported_done";

// Most text (instructions, answers, categories) one list_episodes page carries: 16 MiB.
constexpr size_t kMaxPageTextBytes = size_t{16} << 20;

// The success column: 1 yes, 0 no, -1 unknown (schema version 7).
int64_t SuccessColumn(Success s) { return s == Success::kYes ? 1 : s == Success::kNo ? 0 : -1; }
Success SuccessOfColumn(int64_t v) {
  return v == 1 ? Success::kYes : v == 0 ? Success::kNo : Success::kUnknown;
}

// Reads a row selected with kEpisodeColumns. The ground-truth trajectory (up to
// limits.max_trajectory_points points) is parsed only when asked for.
Result<Episode> ReadEpisodeRow(const Statement& st, bool with_trajectory) {
  Episode e;
  e.episode_id = st.Text(0);
  e.environment_id = st.Text(1);
  e.robot_id = st.Text(2);
  HIMM_ASSIGN_OR_RETURN(e.task_kind, ParseTaskKind(st.Text(3)));
  e.instruction = st.Text(4);
  HIMM_ASSIGN_OR_RETURN(e.split, ParseSplit(st.Text(5)));
  e.start_ns = st.Int(6);
  e.end_ns = st.Int(7);
  if (e.end_ns != 0) e.outcome.success = SuccessOfColumn(st.Int(8));
  e.outcome.reported_done = st.Int(16) != 0;
  e.outcome.answer = st.Text(9);
  e.outcome.path_length = st.Real(10);
  e.ground_truth_answer = st.Text(11);
  if (with_trajectory && !st.IsNull(12)) {
    const auto blob = st.Blob(12);
    proto::Trajectory t;
    if (!t.ParseFromArray(blob.data(), static_cast<int>(blob.size()))) {
      return Status::DataLoss("episode " + e.episode_id + ": ground-truth trajectory is corrupt");
    }
    for (const auto& p : t.points()) e.ground_truth_trajectory.emplace_back(p.x(), p.y(), p.z());
  }
  e.observation_count = static_cast<uint32_t>(st.Int(13));
  e.category = st.Text(15);
  return e;
}

}  // namespace

Result<BeginResult> SqlEpisodes::BeginEpisode(const Episode& in) {
  Episode e = in;
  if (e.episode_id.empty()) e.episode_id = RandomId("ep-");
  const auto digest = static_cast<int64_t>(ContentDigest(in.episode_id.empty() ? e : in));
  if (e.start_ns == 0) e.start_ns = db_.clock().NowNs();
  BeginResult result{e.episode_id, false};
  HIMM_RETURN_IF_ERROR(db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * q, c.Prepare("SELECT digest FROM episodes WHERE uid = ?"));
    q->Bind(1, e.episode_id);
    HIMM_ASSIGN_OR_RETURN(bool exists, q->Step());
    if (exists) {
      const bool same = q->Int(0) == digest;
      q->Reset();
      if (!same) {
        return Status::AlreadyExists("episode '" + e.episode_id +
                                     "' already exists with other content");
      }
      result.duplicate = true;
      return Status::Ok();
    }
    q->Reset();
    proto::Trajectory t;
    for (const auto& p : e.ground_truth_trajectory) {
      auto* pt = t.add_points();
      pt->set_x(p.x());
      pt->set_y(p.y());
      pt->set_z(p.z());
    }
    const auto traj = ProtoBlob(t);
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("INSERT INTO episodes (uid, environment_id, robot_id, task_kind, "
                  "instruction, split, start_ns, ground_truth_answer, "
                  "ground_truth_trajectory, digest, category) VALUES (?,?,?,?,?,?,?,?,?,?,?)"));
    st->Bind(1, e.episode_id)
        .Bind(2, e.environment_id)
        .Bind(3, e.robot_id)
        .Bind(4, ToString(e.task_kind))
        .Bind(5, e.instruction)
        .Bind(6, ToString(e.split))
        .Bind(7, e.start_ns)
        .Bind(8, e.ground_truth_answer)
        .BindBlob(9, traj.data(), traj.size())
        .Bind(10, digest)
        .Bind(11, e.category);
    return st->Run();
  }));
  return result;
}

Result<bool> SqlEpisodes::EndEpisode(const std::string& id, int64_t end_ns,
                                     const Outcome& outcome) {
  if (end_ns == 0) end_ns = db_.clock().NowNs();
  const auto digest = static_cast<int64_t>(ContentDigest(outcome));
  bool duplicate = false;
  HIMM_RETURN_IF_ERROR(db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * q,
                          c.Prepare("SELECT end_ns, outcome_digest, start_ns FROM episodes "
                                    "WHERE uid = ?"));
    q->Bind(1, id);
    HIMM_ASSIGN_OR_RETURN(bool exists, q->Step());
    if (!exists) return Status::NotFound("unknown episode '" + id + "'");
    const int64_t ended = q->Int(0);
    const int64_t stored_digest = q->Int(1);
    const int64_t start = q->Int(2);
    q->Reset();
    if (ended != 0) {
      if (stored_digest != digest) {
        return Status::FailedPrecondition("episode '" + id +
                                          "' has already ended with another outcome");
      }
      duplicate = true;
      return Status::Ok();
    }
    if (end_ns < start) {
      return Status::InvalidArgument("end_ns " + std::to_string(end_ns) +
                                     " is before the episode's start_ns " + std::to_string(start));
    }
    HIMM_ASSIGN_OR_RETURN(
        Statement * st, c.Prepare("UPDATE episodes SET end_ns = ?, success = ?, reported_done = ?, "
                                  "answer = ?, path_length = ?, outcome_digest = ? WHERE uid = ?"));
    return st->Bind(1, end_ns)
        .Bind(2, SuccessColumn(outcome.success))
        .Bind(3, int64_t{outcome.reported_done})
        .Bind(4, outcome.answer)
        .Bind(5, outcome.path_length)
        .Bind(6, digest)
        .Bind(7, id)
        .Run();
  }));
  return duplicate;
}

Result<IngestResult> SqlEpisodes::PutObservation(const Observation& o) {
  const auto digest = static_cast<int64_t>(ContentDigest(o));
  proto::StepLog log;
  log.set_decision_log(o.decision_log);
  const auto log_blob = ProtoBlob(log);
  IngestResult result;
  HIMM_RETURN_IF_ERROR(db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * q,
                          c.Prepare("SELECT id, end_ns FROM episodes WHERE uid = ?"));
    q->Bind(1, o.episode_id);
    HIMM_ASSIGN_OR_RETURN(bool exists, q->Step());
    if (!exists) {
      return Status::NotFound("unknown episode '" + o.episode_id + "'; call BeginEpisode first");
    }
    const int64_t episode_row = q->Int(0);
    const bool ended = q->Int(1) != 0;
    q->Reset();
    HIMM_ASSIGN_OR_RETURN(Statement * d, c.Prepare("SELECT id, digest FROM observations "
                                                   "WHERE episode_id = ? AND step = ?"));
    d->Bind(1, episode_row).Bind(2, int64_t{o.step});
    HIMM_ASSIGN_OR_RETURN(bool stored, d->Step());
    if (stored) {
      result.observation_id = d->Int(0);
      const bool same = d->Int(1) == digest;
      d->Reset();
      if (!same) {
        return Status::AlreadyExists("step " + std::to_string(o.step) + " of episode '" +
                                     o.episode_id + "' is already stored with other content");
      }
      result.duplicate = true;
      return Status::Ok();
    }
    d->Reset();
    if (ended) {
      return Status::FailedPrecondition("episode '" + o.episode_id +
                                        "' has ended; begin a new episode to ingest more");
    }
    HIMM_ASSIGN_OR_RETURN(result.observation_id,
                          InsertObservation(c, episode_row, o, digest, log_blob));
    HIMM_ASSIGN_OR_RETURN(Statement * up, c.Prepare("UPDATE episodes SET observation_count = "
                                                    "observation_count + 1 WHERE id = ?"));
    return up->Bind(1, episode_row).Run();
  }));
  return result;
}

Status SqlEpisodes::AddRegions(int64_t observation_id, const std::vector<Region>& regions) {
  return db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * q, c.Prepare("SELECT (SELECT COUNT(*) FROM observations "
                                                   "WHERE id = ?1), (SELECT COALESCE(MAX(idx), "
                                                   "-1) FROM regions WHERE observation_id = ?1)"));
    q->Bind(1, observation_id);
    HIMM_ASSIGN_OR_RETURN(bool row, q->Step());
    const bool exists = row && q->Int(0) > 0;
    const int64_t last = row ? q->Int(1) : -1;
    q->Reset();
    if (!exists) {
      return Status::NotFound("observation " + std::to_string(observation_id) +
                              " is no longer stored");
    }
    return InsertRegions(c, observation_id, last + 1, regions);
  });
}

Result<uint32_t> SqlEpisodes::DeleteEpisode(const std::string& id) {
  uint32_t deleted = 0;
  auto apply = [&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * q,
                          c.Prepare("SELECT observation_count FROM episodes WHERE uid = ?"));
    q->Bind(1, id);
    HIMM_ASSIGN_OR_RETURN(bool exists, q->Step());
    if (!exists) return Status::NotFound("unknown episode '" + id + "'");
    deleted = static_cast<uint32_t>(q->Int(0));
    q->Reset();
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare("DELETE FROM episodes WHERE uid = ?"));
    HIMM_RETURN_IF_ERROR(st->Bind(1, id).Run());
    // Object instances seen only in this episode go with it.
    return c.Exec(
        "DELETE FROM objects WHERE NOT EXISTS "
        "(SELECT 1 FROM object_sightings s WHERE s.object_id = objects.id)");
  };
  HIMM_RETURN_IF_ERROR(db_.WriteUsingReserve(apply));
  return deleted;
}

Result<Episode> SqlEpisodes::GetEpisode(const std::string& id) const {
  return db_.Read([&](Connection& c) -> Result<Episode> {
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare(std::string("SELECT ") + kEpisodeColumns +
                                                    " FROM episodes WHERE uid = ?"));
    st->Bind(1, id);
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) return Status::NotFound("unknown episode '" + id + "'");
    auto e = ReadEpisodeRow(*st, true);
    st->Reset();
    return e;
  });
}

Result<EpisodePage> SqlEpisodes::ListEpisodes(const EpisodeFilter& f) const {
  int64_t after_start = 0, after_id = 0;
  bool has_token = false;
  if (!f.page_token.empty()) {
    if (std::sscanf(f.page_token.c_str(), "%ld:%ld", &after_start, &after_id) != 2) {
      return Status::InvalidArgument("page_token '" + f.page_token +
                                     "' is not one this server handed out");
    }
    has_token = true;
  }
  const uint32_t limit = f.page_size == 0 ? 100 : std::min<uint32_t>(f.page_size, 1000);
  return db_.Read([&](Connection& c) -> Result<EpisodePage> {
    // One statement with optional filters: a NULL parameter disables its condition (cast, so
    // that PostgreSQL knows its type when it is NULL).
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare(
            std::string("SELECT ") + kEpisodeColumns +
            " FROM episodes WHERE (CAST(?1 AS TEXT) IS NULL OR environment_id = ?1) "
            "AND (CAST(?2 AS TEXT) IS NULL OR robot_id = ?2) "
            "AND (CAST(?3 AS TEXT) IS NULL OR split = ?3) "
            "AND (CAST(?4 AS BIGINT) IS NULL OR start_ns > ?4) "
            "AND (CAST(?5 AS BIGINT) IS NULL OR start_ns < ?5) "
            "AND (CAST(?6 AS BIGINT) IS NULL OR start_ns < ?6 OR (start_ns = ?6 AND id < ?7)) "
            "ORDER BY start_ns DESC, id DESC LIMIT ?8"));
    auto text_or_null = [&](int i, const std::string& v) {
      if (v.empty())
        st->BindNull(i);
      else
        st->Bind(i, v);
    };
    text_or_null(1, f.environment_id);
    text_or_null(2, f.robot_id);
    if (f.split)
      st->Bind(3, ToString(*f.split));
    else
      st->BindNull(3);
    if (f.started_after_ns)
      st->Bind(4, f.started_after_ns);
    else
      st->BindNull(4);
    if (f.started_before_ns)
      st->Bind(5, f.started_before_ns);
    else
      st->BindNull(5);
    if (has_token)
      st->Bind(6, after_start).Bind(7, after_id);
    else
      st->BindNull(6);
    st->Bind(8, int64_t{limit} + 1);
    EpisodePage page;
    int64_t last_start = 0, last_id = 0;
    // A page also ends once its episodes' text passes kMaxPageTextBytes: each may hold four
    // texts of limits.max_text_bytes, and 1000 of them would be a reply no client takes.
    size_t text_bytes = 0;
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) break;
      if (page.episodes.size() == limit || text_bytes >= kMaxPageTextBytes) {
        page.next_page_token = std::to_string(last_start) + ":" + std::to_string(last_id);
        break;
      }
      auto e = ReadEpisodeRow(*st, false);
      if (!e.ok()) {
        st->Reset();
        return e.status();
      }
      last_start = e->start_ns;
      last_id = st->Int(14);
      text_bytes += e->instruction.size() + e->outcome.answer.size() +
                    e->ground_truth_answer.size() + e->category.size();
      page.episodes.push_back(std::move(e).value());
    }
    st->Reset();
    return page;
  });
}

Result<StoredObservation> SqlEpisodes::GetObservation(const std::string& episode_id, uint32_t step,
                                                      bool include_images, bool at_or_after) const {
  return db_.Read([&](Connection& c) -> Result<StoredObservation> {
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare(std::string(kObservationSelect) + "WHERE e.uid = ?1 AND " +
                                    std::string(at_or_after ? "o.step >= ?2 ORDER BY o.step LIMIT 1"
                                                            : "o.step = ?2")));
    st->Bind(1, episode_id).Bind(2, int64_t{step}).Bind(3, int64_t{include_images});
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) {
      st->Reset();
      // Tell an unknown episode from a missing step.
      HIMM_ASSIGN_OR_RETURN(Statement * q, c.Prepare("SELECT 1 FROM episodes WHERE uid = ?"));
      q->Bind(1, episode_id);
      HIMM_ASSIGN_OR_RETURN(bool known, q->Step());
      q->Reset();
      if (!known) return Status::NotFound("unknown episode '" + episode_id + "'");
      return Status::NotFound("episode '" + episode_id + "' has no step " +
                              std::string(at_or_after ? ">= " : "") + std::to_string(step));
    }
    return ReadObservationRow(c, *st, include_images);
  });
}

Result<std::vector<StoredObservation>> SqlEpisodes::GetObservations(const std::vector<int64_t>& ids,
                                                                    bool include_images) const {
  return db_.Read([&](Connection& c) -> Result<std::vector<StoredObservation>> {
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare(std::string(kObservationSelect) + "WHERE o.id = ?1"));
    std::vector<StoredObservation> out;
    for (int64_t id : ids) {
      st->Bind(1, id).Bind(3, int64_t{include_images});
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (!row) {
        st->Reset();
        continue;
      }
      HIMM_ASSIGN_OR_RETURN(StoredObservation o, ReadObservationRow(c, *st, include_images));
      out.push_back(std::move(o));
    }
    return out;
  });
}

}  // namespace himm::server
