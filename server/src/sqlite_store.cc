#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <unistd.h>

#include <atomic>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <filesystem>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "himm/common/digest.h"
#include "himm/server/store.h"
#include "migrations.h"
#include "proto/himm_store.pb.h"
#include "space_reserve.h"
#include "sqlite.h"

namespace himm::server {
namespace {

namespace fs = std::filesystem;

// Exclusive advisory lock on `<db>.lock`, held for the life of the store, so a second
// himmd on the same database refuses to start instead of corrupting it.
class LockFile {
 public:
  static Result<std::unique_ptr<LockFile>> Acquire(const std::string& db_path) {
    const std::string path = db_path + ".lock";
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return Status::Unavailable("cannot open lock file " + path);
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      char buf[32] = {};
      const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
      ::close(fd);
      std::string holder = n > 0 ? std::string(buf, static_cast<size_t>(n)) : "unknown";
      while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
      return Status::FailedPrecondition("database " + db_path +
                                        " is in use by another himmd (pid " + holder + ")");
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) < 0) {
      // The lock is what matters; the pid is only a hint for the error message.
    }
    return std::unique_ptr<LockFile>(new LockFile(fd));
  }
  ~LockFile() { ::close(fd_); }

 private:
  explicit LockFile(int fd) : fd_(fd) {}
  int fd_;
};

std::string SyncPragma(std::string_view level) { return level == "normal" ? "NORMAL" : "FULL"; }

std::vector<uint8_t> FloatBlob(const std::vector<float>& v) {
  const auto* p = reinterpret_cast<const uint8_t*>(v.data());
  return {p, p + v.size() * sizeof(float)};
}

std::vector<float> BlobFloats(const std::vector<uint8_t>& b) {
  std::vector<float> v(b.size() / sizeof(float));
  std::memcpy(v.data(), b.data(), v.size() * sizeof(float));
  return v;
}

template <typename Msg>
std::vector<uint8_t> ProtoBlob(const Msg& m) {
  std::vector<uint8_t> out(m.ByteSizeLong());
  m.SerializeToArray(out.data(), static_cast<int>(out.size()));
  return out;
}

constexpr const char* kEpisodeColumns =
    "uid, environment_id, robot_id, task_kind, instruction, split, start_ns, end_ns, success, "
    "answer, path_length, ground_truth_answer, ground_truth_trajectory, observation_count, id, "
    "category";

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
  e.outcome.success = st.Int(8) != 0;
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

// A queued write: runs inside the writer's transaction (within its own savepoint) and
// reports its Status through the promise once the transaction is durable.
struct WriteOp {
  std::function<Status(Connection&)> apply;
  std::promise<Status> done;
};

class SqliteStore final : public Store {
 public:
  SqliteStore(StoreOptions options, const Clock& clock, std::unique_ptr<LockFile> lock,
              std::unique_ptr<Connection> writer)
      : options_(std::move(options)),
        clock_(clock),
        lock_(std::move(lock)),
        writer_conn_(std::move(writer)),
        reserve_(options_.path + ".reserve", options_.reserve_bytes, options_.vfs) {}

  ~SqliteStore() override { (void)Close(); }

  Status Start() {
    for (size_t i = 0; i < std::max<size_t>(1, options_.read_connections); ++i) {
      HIMM_ASSIGN_OR_RETURN(auto conn,
                            Connection::Open(options_.path, false, options_.busy_timeout_ms,
                                             SyncPragma(options_.synchronous), options_.vfs));
      HIMM_RETURN_IF_ERROR(conn->Exec("PRAGMA query_only = ON"));
      idle_readers_.push_back(std::move(conn));
    }
    HIMM_RETURN_IF_ERROR(LoadSpaces());
    if (options_.reserve_bytes > 0 && !reserve_.Take()) {
      spdlog::warn(
          "event=reserve_unavailable path={}.reserve bytes={} (disk full?); deletes "
          "may fail while the disk is full",
          options_.path, options_.reserve_bytes);
    }
    writer_ = std::thread([this] { WriterLoop(); });
    return Status::Ok();
  }

  Status RegisterSpaces(const std::vector<EmbeddingSpace>& spaces) override {
    for (const auto& s : spaces) {
      if (auto dim = SpaceDimension(s.name); dim && *dim != s.dimension) {
        return Status::FailedPrecondition("embedding space '" + s.name +
                                          "' is stored with dimension " + std::to_string(*dim) +
                                          " but configured with " + std::to_string(s.dimension) +
                                          "; give the new model a new space name");
      }
    }
    HIMM_RETURN_IF_ERROR(Write([spaces](Connection& c) -> Status {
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

  std::optional<uint32_t> SpaceDimension(std::string_view space) const override {
    std::lock_guard lock(spaces_mu_);
    for (const auto& s : spaces_) {
      if (s.name == space) return s.dimension;
    }
    return std::nullopt;
  }

  std::vector<EmbeddingSpace> Spaces() const override {
    std::lock_guard lock(spaces_mu_);
    return spaces_;
  }

  Result<BeginResult> BeginEpisode(const Episode& in) override {
    Episode e = in;
    if (e.episode_id.empty()) e.episode_id = RandomId("ep-");
    const auto digest = static_cast<int64_t>(ContentDigest(in.episode_id.empty() ? e : in));
    if (e.start_ns == 0) e.start_ns = clock_.NowNs();
    BeginResult result{e.episode_id, false};
    HIMM_RETURN_IF_ERROR(Write([&](Connection& c) -> Status {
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

  Result<bool> EndEpisode(const std::string& id, int64_t end_ns, const Outcome& outcome) override {
    if (end_ns == 0) end_ns = clock_.NowNs();
    const auto digest = static_cast<int64_t>(ContentDigest(outcome));
    bool duplicate = false;
    HIMM_RETURN_IF_ERROR(Write([&](Connection& c) -> Status {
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
                                       " is before the episode's start_ns " +
                                       std::to_string(start));
      }
      HIMM_ASSIGN_OR_RETURN(Statement * st,
                            c.Prepare("UPDATE episodes SET end_ns = ?, success = ?, answer = ?, "
                                      "path_length = ?, outcome_digest = ? WHERE uid = ?"));
      return st->Bind(1, end_ns)
          .Bind(2, int64_t{outcome.success})
          .Bind(3, outcome.answer)
          .Bind(4, outcome.path_length)
          .Bind(5, digest)
          .Bind(6, id)
          .Run();
    }));
    return duplicate;
  }

  Result<IngestResult> PutObservation(const Observation& o) override {
    const auto digest = static_cast<int64_t>(ContentDigest(o));
    proto::StepLog log;
    log.set_decision_log(o.decision_log);
    const auto log_blob = ProtoBlob(log);
    IngestResult result;
    HIMM_RETURN_IF_ERROR(Write([&](Connection& c) -> Status {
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

  Result<uint32_t> DeleteEpisode(const std::string& id) override {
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
      return st->Bind(1, id).Run();
    };
    Status st = Write(apply);
    // The disk is full: give up the reserve so that this delete, which wins space back, can
    // write its transaction.
    if (st.code() == Code::kResourceExhausted && reserve_.Release()) {
      spdlog::warn("event=reserve_released bytes={} reason=\"{}\"", reserve_.bytes(), st.message());
      reserve_retry_ns_ = clock_.MonotonicNs() + 30'000'000'000;
      st = Write(apply);
    }
    HIMM_RETURN_IF_ERROR(st);
    return deleted;
  }

  Result<Episode> GetEpisode(const std::string& id) const override {
    return Read([&](Connection& c) -> Result<Episode> {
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

  Result<EpisodePage> ListEpisodes(const EpisodeFilter& f) const override {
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
    return Read([&](Connection& c) -> Result<EpisodePage> {
      // One statement with optional filters: a NULL parameter disables its condition.
      HIMM_ASSIGN_OR_RETURN(
          Statement * st,
          c.Prepare(std::string("SELECT ") + kEpisodeColumns +
                    " FROM episodes WHERE (?1 IS NULL OR environment_id = ?1) "
                    "AND (?2 IS NULL OR robot_id = ?2) AND (?3 IS NULL OR split = ?3) "
                    "AND (?4 IS NULL OR start_ns > ?4) AND (?5 IS NULL OR start_ns < ?5) "
                    "AND (?6 IS NULL OR start_ns < ?6 OR (start_ns = ?6 AND id < ?7)) "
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
      while (true) {
        HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
        if (!row) break;
        if (page.episodes.size() == limit) {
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
        page.episodes.push_back(std::move(e).value());
      }
      st->Reset();
      return page;
    });
  }

  Result<StoredObservation> GetObservation(const std::string& episode_id, uint32_t step,
                                           bool include_images, bool at_or_after) const override {
    return Read([&](Connection& c) -> Result<StoredObservation> {
      HIMM_ASSIGN_OR_RETURN(
          Statement * st, c.Prepare(std::string(kObservationSelect) + "WHERE e.uid = ?1 AND " +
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

  Result<std::vector<StoredObservation>> GetObservations(const std::vector<int64_t>& ids,
                                                         bool include_images) const override {
    return Read([&](Connection& c) -> Result<std::vector<StoredObservation>> {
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

  Result<std::optional<StoredMap>> GetMap(const std::string& id) const override {
    return Read([&](Connection& c) -> Result<std::optional<StoredMap>> {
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

  Status PutMap(const std::string& id, const StoredMap& map) override {
    const int64_t now = clock_.NowNs();
    return Write([&](Connection& c) -> Status {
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

  Result<std::vector<MapInput>> MapInputs(const std::string& id, int64_t after_id,
                                          uint32_t limit) const override {
    return Read([&](Connection& c) -> Result<std::vector<MapInput>> {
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
        in.pose.orientation =
            Eigen::Quaterniond(st->Real(7), st->Real(4), st->Real(5), st->Real(6));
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

  Result<std::vector<std::string>> EpisodesWithStaleMaps() const override {
    return Read([&](Connection& c) -> Result<std::vector<std::string>> {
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

  Result<std::vector<VectorRow>> VectorsAfter(VectorKind kind, int64_t after_id,
                                              uint32_t limit) const override {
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
    return Read([&](Connection& c) -> Result<std::vector<VectorRow>> {
      HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare(sql));
      st->Bind(1, after_id).Bind(2, int64_t{limit});
      std::vector<VectorRow> out;
      while (true) {
        HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
        if (!row) break;
        out.push_back({st->Int(0), st->Text(1), st->Text(2), st->Text(3), st->Int(4),
                       BlobFloats(st->Blob(5))});
      }
      st->Reset();
      return out;
    });
  }

  Result<std::vector<RegionRecord>> GetRegions(const std::vector<int64_t>& ids) const override {
    return Read([&](Connection& c) -> Result<std::vector<RegionRecord>> {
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
          r.pose.position = {st->Real(5), st->Real(6), st->Real(7)};
          r.pose.orientation =
              Eigen::Quaterniond(st->Real(11), st->Real(8), st->Real(9), st->Real(10));
          r.label = st->Text(12);
          r.score = static_cast<float>(st->Real(13));
          r.box = {static_cast<float>(st->Real(14)), static_cast<float>(st->Real(15)),
                   static_cast<float>(st->Real(16)), static_cast<float>(st->Real(17))};
          if (st->Int(18)) {
            r.box_3d = Box3D{{st->Real(19), st->Real(20), st->Real(21)},
                             {st->Real(22), st->Real(23), st->Real(24)}};
          }
          out.push_back(std::move(r));
        }
        st->Reset();
      }
      return out;
    });
  }

  Result<std::vector<Rule>> ListRules(const std::string& category,
                                      const std::string& key) const override {
    return Read([&](Connection& c) -> Result<std::vector<Rule>> {
      HIMM_ASSIGN_OR_RETURN(
          Statement * st,
          c.Prepare(std::string(kRuleSelect) +
                    "WHERE (?1 = '' OR category = ?1) AND (?2 = '' OR key = ?2) ORDER BY id"));
      st->Bind(1, category).Bind(2, key);
      return ReadRules(c, *st);
    });
  }

  Result<Rule> GetRule(const std::string& rule_id) const override {
    return Read([&](Connection& c) -> Result<Rule> {
      HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare(std::string(kRuleSelect) + "WHERE uid = ?1"));
      st->Bind(1, rule_id);
      HIMM_ASSIGN_OR_RETURN(auto rules, ReadRules(c, *st));
      if (rules.empty()) return Status::NotFound("unknown rule '" + rule_id + "'");
      return std::move(rules[0]);
    });
  }

  Result<std::optional<ExtractionRecord>> GetExtraction(
      const std::string& episode_id) const override {
    return Read([&](Connection& c) -> Result<std::optional<ExtractionRecord>> {
      HIMM_ASSIGN_OR_RETURN(
          Statement * st,
          c.Prepare("SELECT extractor, threshold, outcome, deviations, rules_added, rules_merged, "
                    "extracted_ns, pseudocode FROM rule_extractions WHERE episode_uid = ?"));
      st->Bind(1, episode_id);
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      std::optional<ExtractionRecord> out;
      if (row) {
        ExtractionRecord r;
        r.episode_id = episode_id;
        r.extractor = st->Text(0);
        r.threshold = st->Real(1);
        r.outcome = st->Text(2);
        r.deviations = StepsFromBlob(st->Blob(3));
        r.rules_added = static_cast<uint32_t>(st->Int(4));
        r.rules_merged = static_cast<uint32_t>(st->Int(5));
        r.extracted_ns = st->Int(6);
        r.pseudocode = st->Text(7);
        out = std::move(r);
      }
      st->Reset();
      return out;
    });
  }

  Status ApplyRules(const std::vector<RuleWrite>& writes,
                    const std::optional<ExtractionRecord>& record) override {
    const int64_t now = clock_.NowNs();
    return Write([&](Connection& c) -> Status {
      for (const RuleWrite& w : writes) {
        const Rule& r = w.rule;
        HIMM_ASSIGN_OR_RETURN(Statement * q, c.Prepare("SELECT id FROM rules WHERE uid = ?"));
        q->Bind(1, r.rule_id);
        HIMM_ASSIGN_OR_RETURN(bool exists, q->Step());
        int64_t id = exists ? q->Int(0) : 0;
        q->Reset();
        if (!exists && w.merge) return Status::NotFound("unknown rule '" + r.rule_id + "'");
        if (!exists) {
          proto::RuleBody body;
          body.set_when(r.when);
          body.set_then(r.then);
          const auto body_blob = ProtoBlob(body);
          const auto emb = FloatBlob(r.question_embedding.values);
          HIMM_ASSIGN_OR_RETURN(
              Statement * ins,
              c.Prepare("INSERT INTO rules (uid, key, form, body, category, question, space, "
                        "embedding, support, retrieved, created_ns, updated_ns) "
                        "VALUES (?,?,?,?,?,?,?,?,?,?,?,?)"));
          HIMM_RETURN_IF_ERROR(
              ins->Bind(1, r.rule_id)
                  .Bind(2, r.key)
                  .Bind(3, ToString(r.form))
                  .BindBlob(4, body_blob.data(), body_blob.size())
                  .Bind(5, r.category)
                  .Bind(6, r.question)
                  .Bind(7, r.question_embedding.space)
                  .BindBlob(8, emb.data(), emb.size())
                  .Bind(9, int64_t{r.sources.empty() ? 1 : static_cast<int64_t>(r.sources.size())})
                  .Bind(10, int64_t{r.retrieved})
                  .Bind(11, r.created_ns ? r.created_ns : now)
                  .Bind(12, now)
                  .Run());
          id = c.LastInsertRowid();
        }
        for (const RuleSource& src : r.sources) {
          HIMM_ASSIGN_OR_RETURN(Statement * add,
                                c.Prepare("INSERT OR IGNORE INTO rule_sources (rule_id, "
                                          "episode_uid, steps) VALUES (?,?,?)"));
          const auto steps = StepsBlob(src.steps);
          HIMM_RETURN_IF_ERROR(add->Bind(1, id)
                                   .Bind(2, src.episode_id)
                                   .BindBlob(3, steps.data(), steps.size())
                                   .Run());
          if (exists && c.Changes() > 0) {
            HIMM_ASSIGN_OR_RETURN(Statement * up,
                                  c.Prepare("UPDATE rules SET support = support + 1, "
                                            "updated_ns = ? WHERE id = ?"));
            HIMM_RETURN_IF_ERROR(up->Bind(1, now).Bind(2, id).Run());
          }
        }
      }
      if (!record) return Status::Ok();
      const auto devs = StepsBlob(record->deviations);
      HIMM_ASSIGN_OR_RETURN(
          Statement * rec,
          c.Prepare("INSERT INTO rule_extractions (episode_uid, extracted_ns, extractor, "
                    "threshold, outcome, deviations, rules_added, rules_merged, pseudocode) "
                    "VALUES (?,?,?,?,?,?,?,?,?)"));
      return rec->Bind(1, record->episode_id)
          .Bind(2, now)
          .Bind(3, record->extractor)
          .Bind(4, record->threshold)
          .Bind(5, record->outcome)
          .BindBlob(6, devs.data(), devs.size())
          .Bind(7, int64_t{record->rules_added})
          .Bind(8, int64_t{record->rules_merged})
          .Bind(9, record->pseudocode)
          .Run();
    });
  }

  Result<bool> DeleteRule(const std::string& rule_id) override {
    bool deleted = false;
    HIMM_RETURN_IF_ERROR(Write([&](Connection& c) -> Status {
      HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare("DELETE FROM rules WHERE uid = ?"));
      HIMM_RETURN_IF_ERROR(st->Bind(1, rule_id).Run());
      deleted = c.Changes() > 0;
      return Status::Ok();
    }));
    return deleted;
  }

  Status CountRetrievals(const std::vector<std::string>& rule_ids) override {
    if (rule_ids.empty()) return Status::Ok();
    return Write([&](Connection& c) -> Status {
      HIMM_ASSIGN_OR_RETURN(Statement * st,
                            c.Prepare("UPDATE rules SET retrieved = retrieved + 1 WHERE uid = ?"));
      for (const auto& id : rule_ids) HIMM_RETURN_IF_ERROR(st->Bind(1, id).Run());
      return Status::Ok();
    });
  }

  Result<StoreStats> Stats() const override {
    StoreStats s;
    {
      std::lock_guard lock(queue_mu_);
      s.write_queue_depth = static_cast<uint32_t>(queue_.size());
    }
    s.write_queue_capacity = static_cast<uint32_t>(options_.write_queue_capacity);
    s.schema_version = static_cast<uint32_t>(LatestSchemaVersion());
    std::error_code ec;
    for (const char* suffix : {"", "-wal"}) {
      const auto n = fs::file_size(options_.path + suffix, ec);
      if (!ec) s.database_bytes += n;
    }
    HIMM_RETURN_IF_ERROR(Read([&](Connection& c) -> Status {
      HIMM_ASSIGN_OR_RETURN(Statement * st,
                            c.Prepare("SELECT COUNT(*), COALESCE(SUM(end_ns = 0), 0), "
                                      "COALESCE(SUM(observation_count), 0) FROM episodes"));
      HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
      if (row) {
        s.episodes = static_cast<uint64_t>(st->Int(0));
        s.open_episodes = static_cast<uint64_t>(st->Int(1));
        s.observations = static_cast<uint64_t>(st->Int(2));
      }
      st->Reset();
      return Status::Ok();
    }));
    return s;
  }

  Result<std::string> IntegrityCheck() const override {
    return Read([&](Connection& c) -> Result<std::string> {
      HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare("PRAGMA integrity_check(20)"));
      std::string out;
      while (true) {
        HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
        if (!row) break;
        if (!out.empty()) out += "; ";
        out += st->Text(0);
      }
      st->Reset();
      return out;
    });
  }

  Status Close() override {
    {
      std::lock_guard lock(queue_mu_);
      if (closed_) return Status::Ok();
      closed_ = true;
    }
    queue_cv_.notify_all();
    if (writer_.joinable()) writer_.join();
    Status st = writer_conn_->Exec("PRAGMA wal_checkpoint(TRUNCATE)");
    {
      std::lock_guard lock(readers_mu_);
      readers_closed_ = true;
      idle_readers_.clear();
    }
    readers_cv_.notify_all();
    writer_conn_.reset();
    lock_.reset();
    return st;
  }

 private:
  static constexpr const char* kRuleSelect =
      "SELECT id, uid, key, form, body, category, question, space, embedding, support, "
      "retrieved, created_ns, updated_ns FROM rules ";

  static std::vector<uint8_t> StepsBlob(const std::vector<uint32_t>& steps) {
    proto::DeviationSteps d;
    for (uint32_t s : steps) d.add_steps(s);
    return ProtoBlob(d);
  }
  static std::vector<uint32_t> StepsFromBlob(const std::vector<uint8_t>& blob) {
    proto::DeviationSteps d;
    if (!d.ParseFromArray(blob.data(), static_cast<int>(blob.size()))) return {};
    return {d.steps().begin(), d.steps().end()};
  }

  // Reads every row of a kRuleSelect statement, with the sources, and resets it.
  static Result<std::vector<Rule>> ReadRules(Connection& c, Statement& st) {
    std::vector<std::pair<int64_t, Rule>> rows;
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, st.Step());
      if (!row) break;
      Rule r;
      r.rule_id = st.Text(1);
      r.key = st.Text(2);
      if (auto form = ParseRuleForm(st.Text(3)); form.ok()) r.form = *form;
      proto::RuleBody body;
      const auto blob = st.Blob(4);
      if (!body.ParseFromArray(blob.data(), static_cast<int>(blob.size()))) {
        st.Reset();
        return Status::DataLoss("rule " + r.rule_id + ": body is corrupt");
      }
      r.when = body.when();
      r.then = body.then();
      r.category = st.Text(5);
      r.question = st.Text(6);
      r.question_embedding = {st.Text(7), BlobFloats(st.Blob(8))};
      r.support = static_cast<uint32_t>(st.Int(9));
      r.retrieved = static_cast<uint32_t>(st.Int(10));
      r.created_ns = st.Int(11);
      r.updated_ns = st.Int(12);
      rows.emplace_back(st.Int(0), std::move(r));
    }
    st.Reset();
    HIMM_ASSIGN_OR_RETURN(Statement * src,
                          c.Prepare("SELECT episode_uid, steps FROM rule_sources WHERE rule_id = ? "
                                    "ORDER BY episode_uid"));
    std::vector<Rule> out;
    for (auto& [id, r] : rows) {
      src->Bind(1, id);
      while (true) {
        HIMM_ASSIGN_OR_RETURN(bool row, src->Step());
        if (!row) break;
        r.sources.push_back({src->Text(0), StepsFromBlob(src->Blob(1))});
      }
      src->Reset();
      out.push_back(std::move(r));
    }
    return out;
  }

  // Columns read by ReadObservationRow; ?3 says whether image payloads come along.
  static constexpr const char* kObservationSelect =
      "SELECT o.id, o.stamp_ns, o.px, o.py, o.pz, o.qx, o.qy, o.qz, o.qw, "
      "o.width, o.height, o.fx, o.fy, o.cx, o.cy, o.cognitive_state, o.log, "
      "i.rgb_encoding, i.depth_encoding, "
      "CASE WHEN ?3 THEN i.rgb END, CASE WHEN ?3 THEN i.depth END, "
      "g.space, g.vector, o.step, e.uid FROM observations o "
      "JOIN episodes e ON e.id = o.episode_id "
      "JOIN observation_images i ON i.observation_id = o.id "
      "LEFT JOIN global_embeddings g ON g.observation_id = o.id ";

  // Reads the current row of a kObservationSelect statement, with its regions, and resets it.
  static Result<StoredObservation> ReadObservationRow(Connection& c, Statement& row,
                                                      bool include_images) {
    Statement* st = &row;
    StoredObservation out;
    Observation& o = out.observation;
    out.observation_id = st->Int(0);
    o.episode_id = st->Text(24);
    o.step = static_cast<uint32_t>(st->Int(23));
    o.stamp_ns = st->Int(1);
    o.pose.position = {st->Real(2), st->Real(3), st->Real(4)};
    o.pose.orientation = Eigen::Quaterniond(st->Real(8), st->Real(5), st->Real(6), st->Real(7));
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
      const auto blob = st->Blob(16);
      proto::StepLog log;
      if (log.ParseFromArray(blob.data(), static_cast<int>(blob.size()))) {
        o.decision_log = log.decision_log();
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
  static Result<int64_t> InsertObservation(Connection& c, int64_t episode_row, const Observation& o,
                                           int64_t digest, const std::vector<uint8_t>& log_blob) {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("INSERT INTO observations (episode_id, step, stamp_ns, px, py, pz, qx, qy, "
                  "qz, qw, width, height, fx, fy, cx, cy, cognitive_state, log, digest) "
                  "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)"));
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
    HIMM_RETURN_IF_ERROR(st->Run());
    const int64_t obs_id = c.LastInsertRowid();

    HIMM_ASSIGN_OR_RETURN(Statement * im,
                          c.Prepare("INSERT INTO observation_images (observation_id, "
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
    for (size_t i = 0; i < o.regions.size(); ++i) {
      HIMM_RETURN_IF_ERROR(InsertRegion(c, obs_id, static_cast<int64_t>(i), o.regions[i]));
    }
    return obs_id;
  }

  static Status InsertRegion(Connection& c, int64_t obs_id, int64_t idx, const Region& r) {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("INSERT INTO regions (observation_id, idx, label, score, bx, by, bw, bh, mask, "
                  "has_box_3d, min_x, min_y, min_z, max_x, max_y, max_z, embedding_space, "
                  "embedding) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)"));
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
    return st->Run();
  }

  static Result<std::vector<Region>> ReadRegions(Connection& c, int64_t obs_id,
                                                 bool include_images) {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT label, score, bx, by, bw, bh, CASE WHEN ?2 THEN mask END, has_box_3d, "
                  "min_x, min_y, min_z, max_x, max_y, max_z, embedding_space, embedding "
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
        r.box_3d = Box3D{{st->Real(8), st->Real(9), st->Real(10)},
                         {st->Real(11), st->Real(12), st->Real(13)}};
      }
      if (!st->IsNull(14)) {
        r.embedding.space = st->Text(14);
        r.embedding.values = BlobFloats(st->Blob(15));
      }
      out.push_back(std::move(r));
    }
    st->Reset();
    return out;
  }

  Status LoadSpaces() {
    std::vector<EmbeddingSpace> spaces;
    HIMM_RETURN_IF_ERROR(Read([&](Connection& c) -> Status {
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
    std::lock_guard lock(spaces_mu_);
    spaces_ = std::move(spaces);
    return Status::Ok();
  }

  // Runs `fn` on an idle reader connection, waiting for one if all are busy.
  template <typename Fn>
  auto Read(Fn&& fn) const -> decltype(fn(std::declval<Connection&>())) {
    std::unique_ptr<Connection> conn;
    {
      std::unique_lock lock(readers_mu_);
      readers_cv_.wait(lock, [&] { return !idle_readers_.empty() || readers_closed_; });
      if (idle_readers_.empty()) return Status::Unavailable("store is closed");
      conn = std::move(idle_readers_.back());
      idle_readers_.pop_back();
    }
    auto result = fn(*conn);
    {
      std::lock_guard lock(readers_mu_);
      idle_readers_.push_back(std::move(conn));
    }
    readers_cv_.notify_one();
    return result;
  }

  // Queues `apply` for the writer thread and waits until its transaction is durable.
  Status Write(std::function<Status(Connection&)> apply) {
    auto op = std::make_unique<WriteOp>();
    op->apply = std::move(apply);
    auto done = op->done.get_future();
    {
      std::lock_guard lock(queue_mu_);
      if (closed_) return Status::Unavailable("store is shutting down");
      if (queue_.size() >= options_.write_queue_capacity) {
        return Status::Unavailable("write queue is full (" +
                                   std::to_string(options_.write_queue_capacity) +
                                   " pending writes); retry later");
      }
      queue_.push_back(std::move(op));
    }
    queue_cv_.notify_one();
    Status st = done.get();
    if (st.ok()) RetakeReserve();
    return st;
  }

  // After a successful write, takes the reserve again if it was given up, at most every 30 s
  // (a disk that is still full fails the attempt quickly and harmlessly).
  void RetakeReserve() {
    if (options_.reserve_bytes == 0 || reserve_.held()) return;
    const int64_t now = clock_.MonotonicNs();
    int64_t due = reserve_retry_ns_.load();
    if (now < due || !reserve_retry_ns_.compare_exchange_strong(due, now + 30'000'000'000)) return;
    if (reserve_.Take()) spdlog::info("event=reserve_taken bytes={}", reserve_.bytes());
  }

  void WriterLoop() {
    std::vector<std::unique_ptr<WriteOp>> batch;
    while (true) {
      {
        std::unique_lock lock(queue_mu_);
        queue_cv_.wait(lock, [&] { return !queue_.empty() || closed_; });
        if (queue_.empty()) return;  // closed and drained
        while (!queue_.empty() && batch.size() < options_.max_batch) {
          batch.push_back(std::move(queue_.front()));
          queue_.pop_front();
        }
      }
      CommitBatch(batch);
      batch.clear();
    }
  }

  // One transaction for the whole batch; each op in its own savepoint so that a failing op
  // rolls back alone. Results are released only after COMMIT returned.
  void CommitBatch(std::vector<std::unique_ptr<WriteOp>>& batch) {
    Connection& c = *writer_conn_;
    std::vector<Status> results(batch.size());
    Status txn = c.Exec("BEGIN IMMEDIATE");
    if (txn.ok()) {
      for (size_t i = 0; i < batch.size(); ++i) {
        Status sp = c.Exec("SAVEPOINT op");
        if (!sp.ok()) {
          results[i] = sp;
          continue;
        }
        results[i] = batch[i]->apply(c);
        if (!results[i].ok() && sqlite3_get_autocommit(c.raw()) != 0) {
          // SQLite rolled the whole transaction back (a full disk, an I/O error): nothing of
          // this batch is stored, and the op's error is why.
          txn = results[i];
          break;
        }
        if (!results[i].ok()) (void)c.Exec("ROLLBACK TO op");
        (void)c.Exec("RELEASE op");
      }
      if (txn.ok()) txn = c.Exec("COMMIT");
      if (!txn.ok() && sqlite3_get_autocommit(c.raw()) == 0) (void)c.Exec("ROLLBACK");
    }
    for (size_t i = 0; i < batch.size(); ++i) {
      batch[i]->done.set_value(txn.ok() ? results[i] : txn.WithContext("commit failed"));
    }
  }

  const StoreOptions options_;
  const Clock& clock_;
  std::unique_ptr<LockFile> lock_;
  std::unique_ptr<Connection> writer_conn_;  // used by the writer thread only
  SpaceReserve reserve_;
  std::atomic<int64_t> reserve_retry_ns_{0};  // when RetakeReserve may try next
  std::thread writer_;

  mutable std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::deque<std::unique_ptr<WriteOp>> queue_;  // GUARDED_BY(queue_mu_)
  bool closed_ = false;                         // GUARDED_BY(queue_mu_)

  mutable std::mutex readers_mu_;
  mutable std::condition_variable readers_cv_;
  mutable std::vector<std::unique_ptr<Connection>> idle_readers_;  // GUARDED_BY(readers_mu_)
  bool readers_closed_ = false;                                    // GUARDED_BY(readers_mu_)

  mutable std::mutex spaces_mu_;
  std::vector<EmbeddingSpace> spaces_;  // GUARDED_BY(spaces_mu_)
};

}  // namespace

Result<std::unique_ptr<Store>> Store::Open(const StoreOptions& options, const Clock& clock) {
  if (options.synchronous != "full" && options.synchronous != "normal") {
    return Status::InvalidArgument("store.synchronous must be 'full' or 'normal', not '" +
                                   options.synchronous + "'");
  }
  std::error_code ec;
  const fs::path parent = fs::path(options.path).parent_path();
  if (!parent.empty()) fs::create_directories(parent, ec);
  HIMM_ASSIGN_OR_RETURN(auto lock, LockFile::Acquire(options.path));
  HIMM_ASSIGN_OR_RETURN(auto writer,
                        Connection::Open(options.path, true, options.busy_timeout_ms,
                                         SyncPragma(options.synchronous), options.vfs));
  HIMM_RETURN_IF_ERROR(writer->Exec("PRAGMA journal_mode = WAL"));
  HIMM_RETURN_IF_ERROR(Migrate(*writer));
  auto store = std::make_unique<SqliteStore>(options, clock, std::move(lock), std::move(writer));
  HIMM_RETURN_IF_ERROR(store->Start());
  return std::unique_ptr<Store>(std::move(store));
}

}  // namespace himm::server
