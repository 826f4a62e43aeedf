#include "himm/common/episode_format.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "himm/common/json_codec.h"
#include "himm/common/text.h"
#include "himm/common/validation.h"

namespace himm {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string StepName(uint32_t step) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06u", step);
  return buf;
}

std::string_view Extension(ImageEncoding e) {
  switch (e) {
    case ImageEncoding::kJpeg:
      return ".jpg";
    case ImageEncoding::kFloat32M:
      return ".f32";
    default:
      return ".png";
  }
}

Result<Eigen::Vector3d> ParseVec(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() ||
      !j[2].is_number()) {
    return Status::InvalidArgument(where + " must be an array of 3 numbers");
  }
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

json EmbeddingJson(const Embedding& e) { return {{"space", e.space}, {"values", e.values}}; }

// An integer member within T's range: nlohmann's get<uint32_t>() would turn -1 into
// 4294967295 and 2^32 + 5 into 5.
template <typename T>
Result<T> Integer(const json& v, const std::string& path) {
  if (!v.is_number_integer()) return Status::InvalidArgument(path + " must be an integer");
  const bool fits =
      v.is_number_unsigned()
          ? v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max())
          : v.get<int64_t>() >= static_cast<int64_t>(std::numeric_limits<T>::min()) &&
                (std::is_unsigned_v<T> ||
                 v.get<int64_t>() <= static_cast<int64_t>(std::numeric_limits<T>::max()));
  if (!fits) {
    return Status::InvalidArgument(path + " = " + v.dump() + " is outside " +
                                   std::to_string(std::numeric_limits<T>::min()) + ".." +
                                   std::to_string(std::numeric_limits<T>::max()));
  }
  return v.get<T>();
}

// Typed access to JSON members with errors that name the path.
class Fields {
 public:
  Fields(const json& j, std::string where) : j_(j), where_(std::move(where)) {}

  template <typename T>
  Result<T> Get(const char* key, std::optional<T> fallback = std::nullopt) const {
    const std::string path = where_ + "." + key;
    if (!j_.is_object() || !j_.contains(key) || j_[key].is_null()) {
      if (fallback) return *fallback;
      return Status::InvalidArgument(path + " is missing");
    }
    try {
      if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
        return Integer<T>(j_[key], path);
      } else if constexpr (std::is_same_v<T, std::string>) {
        // JSON's \u0000 is a NUL that every later step would cut the text at.
        std::string text = j_[key].get<std::string>();
        if (auto problem = TextProblem(text)) {
          return Status::InvalidArgument(path + " " + *problem);
        }
        return text;
      } else {
        return j_[key].get<T>();
      }
    } catch (const json::exception& e) {
      return Status::InvalidArgument(path + " has the wrong type: " + e.what());
    }
  }
  const json* Child(const char* key) const {
    return (j_.is_object() && j_.contains(key) && !j_[key].is_null()) ? &j_[key] : nullptr;
  }
  std::string Path(const std::string& key) const { return where_ + "." + key; }

 private:
  const json& j_;
  std::string where_;
};

Result<Intrinsics> ParseIntrinsics(const json& j, const std::string& where) {
  Fields f(j, where);
  Intrinsics k;
  HIMM_ASSIGN_OR_RETURN(k.width, f.Get<uint32_t>("width"));
  HIMM_ASSIGN_OR_RETURN(k.height, f.Get<uint32_t>("height"));
  HIMM_ASSIGN_OR_RETURN(k.fx, f.Get<double>("fx"));
  HIMM_ASSIGN_OR_RETURN(k.fy, f.Get<double>("fy"));
  HIMM_ASSIGN_OR_RETURN(k.cx, f.Get<double>("cx"));
  HIMM_ASSIGN_OR_RETURN(k.cy, f.Get<double>("cy"));
  return k;
}

Result<Embedding> ParseEmbedding(const json* j, const std::string& where) {
  Embedding e;
  if (!j) return e;
  Fields f(*j, where);
  HIMM_ASSIGN_OR_RETURN(e.space, f.Get<std::string>("space"));
  HIMM_ASSIGN_OR_RETURN(e.values, f.Get<std::vector<float>>("values"));
  return e;
}

// One field of a field list read from its JSON value `v` (present and not null).
template <class T>
Status ReadField(const json& v, const std::string& path, T& value) {
  static_assert(std::is_integral_v<T> && !std::is_same_v<T, bool>, "a field type without a reader");
  HIMM_ASSIGN_OR_RETURN(value, Integer<T>(v, path));
  return Status::Ok();
}
Status ReadField(const json& v, const std::string& path, std::string& value) {
  if (!v.is_string()) return Status::InvalidArgument(path + " must be a string");
  value = v.get<std::string>();
  // JSON's \u0000 is a NUL that every later step would cut the text at.
  if (auto problem = TextProblem(value)) return Status::InvalidArgument(path + " " + *problem);
  return Status::Ok();
}
Status ReadField(const json& v, const std::string& path, TaskKind& value) {
  std::string name;
  HIMM_RETURN_IF_ERROR(ReadField(v, path, name));
  HIMM_ASSIGN_OR_RETURN(value, ParseTaskKind(name));
  return Status::Ok();
}
Status ReadField(const json& v, const std::string& path, Split& value) {
  std::string name;
  HIMM_RETURN_IF_ERROR(ReadField(v, path, name));
  HIMM_ASSIGN_OR_RETURN(value, ParseSplit(name));
  return Status::Ok();
}
Status ReadField(const json& v, const std::string& path, bool& value) {
  if (!v.is_boolean()) return Status::InvalidArgument(path + " must be true or false");
  value = v.get<bool>();
  return Status::Ok();
}
Status ReadField(const json& v, const std::string& path, double& value) {
  if (!v.is_number()) return Status::InvalidArgument(path + " must be a number");
  value = v.get<double>();
  return Status::Ok();
}
// true or false as judged (absent or null: unknown, the default).
Status ReadField(const json& v, const std::string& path, Success& value) {
  bool success = false;
  HIMM_RETURN_IF_ERROR(ReadField(v, path, success));
  value = success ? Success::kYes : Success::kNo;
  return Status::Ok();
}
template <class S>
Status ReadFields(const json& j, const std::string& where, S& s);
Status ReadField(const json& v, const std::string& path, Outcome& value) {
  return ReadFields(v, path, value);
}
Status ReadField(const json& v, const std::string& path, std::vector<Eigen::Vector3d>& value) {
  if (!v.is_array()) return Status::InvalidArgument(path + " must be an array");
  value.clear();
  for (size_t i = 0; i < v.size(); ++i) {
    HIMM_ASSIGN_OR_RETURN(auto p, ParseVec(v[i], path + "[" + std::to_string(i) + "]"));
    value.push_back(p);
  }
  return Status::Ok();
}

// The value at a field list's JSON pointer ("/ground_truth/answer"), or null when a step of
// it is absent, null or not an object; its path as errors name it, appended to `path`.
const json* AtPointer(const json& j, std::string_view pointer, std::string& path) {
  const json* at = &j;
  while (!pointer.empty()) {
    pointer.remove_prefix(1);  // the '/'
    const size_t end = std::min(pointer.find('/'), pointer.size());
    const std::string key(pointer.substr(0, end));
    pointer.remove_prefix(end);
    path += "." + key;
    if (!at->is_object() || !at->contains(key) || (*at)[key].is_null()) return nullptr;
    at = &(*at)[key];
  }
  return at;
}

// The kFile fields of `s`'s list read from `j` at their JSON pointers, each absent or null
// one at its default; errors name the path below `where`.
template <class S>
Status ReadFields(const json& j, const std::string& where, S& s) {
  Status status;
  VisitFields(s, [&](const char*, const char* pointer, auto forms, auto& value) {
    if constexpr ((decltype(forms)::value & field::kFile) != 0) {
      if (!status.ok()) return;
      std::string path = where;
      if (const json* v = AtPointer(j, pointer, path)) status = ReadField(*v, path, value);
    }
  });
  return status;
}

// episode.json's "episode": the fields of HIMM_EPISODE_FIELDS it holds (field::kFile); the
// ids checked as himmd checks them.
Result<Episode> ParseEpisode(const json& j) {
  const std::string where = "episode.json.episode";
  Episode e;
  HIMM_RETURN_IF_ERROR(ReadFields(j, where, e));
  if (e.environment_id.empty())
    return Status::InvalidArgument(where + ".environment_id is missing");
  if (e.robot_id.empty()) return Status::InvalidArgument(where + ".robot_id is missing");
  const ValidationLimits limits;
  for (const auto& [id, name] : {std::pair{&e.episode_id, "episode_id"},
                                 {&e.environment_id, "environment_id"},
                                 {&e.robot_id, "robot_id"}}) {
    if (id->empty() && id == &e.episode_id) continue;  // himmd names it
    HIMM_RETURN_IF_ERROR(ValidateId(*id, where + "." + name, limits));
  }
  return e;
}

}  // namespace

Result<std::vector<uint8_t>> ReadRecordingFile(const fs::path& dir, const std::string& relative,
                                               const std::string& field) {
  const fs::path rel(relative);
  const bool climbs =
      std::any_of(rel.begin(), rel.end(), [](const fs::path& p) { return p == ".."; });
  if (relative.empty() || rel.is_absolute() || climbs) {
    return Status::InvalidArgument(field + " = " + Printable(relative) +
                                   " is not a path inside the recording's folder (relative, "
                                   "without '..')");
  }
  // A symbolic link inside the folder may still lead out of it.
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(dir, ec);
  const fs::path target = fs::weakly_canonical(dir / rel, ec);
  const auto [end, _] = std::mismatch(root.begin(), root.end(), target.begin(), target.end());
  if (ec || end != root.end()) {
    return Status::InvalidArgument(field + " = " + Printable(relative) + " leads to " +
                                   target.string() + ", outside the recording's folder " +
                                   root.string());
  }
  return ReadFileBytes(target);
}

Result<std::vector<uint8_t>> ReadFileBytes(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    return fs::exists(path, ec) ? Status::InvalidArgument(path.string() + " is not a regular file")
                                : Status::NotFound("cannot open " + path.string());
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound("cannot open " + path.string());
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  if (in.bad()) return Status::Internal("cannot read " + path.string());
  return bytes;
}

Status WriteFileBytes(const fs::path& path, const std::vector<uint8_t>& bytes) {
  auto failed = [&](int err) {
    return Status::FailedPrecondition("cannot write " + path.string() + ": " + std::strerror(err));
  };
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return failed(errno);
  for (size_t done = 0; done < bytes.size();) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      return failed(err);
    }
    done += static_cast<size_t>(n);
  }
  if (::close(fd) != 0) return failed(errno);
  return Status::Ok();
}

// ---------------------------------------------------------------------------------------
struct EpisodeReader::Impl {
  fs::path dir;
  json steps;
  Episode episode;
  std::optional<Intrinsics> default_intrinsics;
  std::vector<EmbeddingSpace> spaces;
};

EpisodeReader::EpisodeReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
EpisodeReader::~EpisodeReader() = default;
const Episode& EpisodeReader::episode() const { return impl_->episode; }
const std::vector<EmbeddingSpace>& EpisodeReader::embedding_spaces() const { return impl_->spaces; }
size_t EpisodeReader::step_count() const { return impl_->steps.size(); }

Result<std::unique_ptr<EpisodeReader>> EpisodeReader::Open(const fs::path& dir) {
  const fs::path file = dir / "episode.json";
  HIMM_ASSIGN_OR_RETURN(auto bytes, ReadFileBytes(file));
  json root;
  try {
    root = json::parse(bytes.begin(), bytes.end());
  } catch (const json::exception& e) {  // parse errors, and numbers such as 1e999
    return Status::InvalidArgument(file.string() + " is not valid JSON: " + e.what());
  }
  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  Fields top(root, "episode.json");
  HIMM_ASSIGN_OR_RETURN(std::string format, top.Get<std::string>("format"));
  if (format != kEpisodeFormatVersion) {
    return Status::InvalidArgument("episode.json format '" + format + "' is not '" +
                                   std::string(kEpisodeFormatVersion) + "'");
  }
  const json* ej = top.Child("episode");
  if (!ej) return Status::InvalidArgument("episode.json.episode is missing");
  HIMM_ASSIGN_OR_RETURN(impl->episode, ParseEpisode(*ej));
  if (const json* kj = top.Child("intrinsics")) {
    HIMM_ASSIGN_OR_RETURN(impl->default_intrinsics,
                          ParseIntrinsics(*kj, "episode.json.intrinsics"));
  }
  if (const json* sj = top.Child("embedding_spaces")) {
    for (size_t i = 0; i < sj->size(); ++i) {
      Fields sf((*sj)[i], "episode.json.embedding_spaces[" + std::to_string(i) + "]");
      EmbeddingSpace s;
      HIMM_ASSIGN_OR_RETURN(s.name, sf.Get<std::string>("name"));
      HIMM_ASSIGN_OR_RETURN(s.dimension, sf.Get<uint32_t>("dimension"));
      impl->spaces.push_back(std::move(s));
    }
  }
  const json* steps = top.Child("steps");
  if (!steps || !steps->is_array()) {
    return Status::InvalidArgument("episode.json.steps must be an array");
  }
  impl->steps = *steps;
  return std::unique_ptr<EpisodeReader>(new EpisodeReader(std::move(impl)));
}

Result<Observation> EpisodeReader::LoadStep(size_t index) const {
  if (index >= impl_->steps.size()) return Status::InvalidArgument("step index out of range");
  const std::string where = "episode.json.steps[" + std::to_string(index) + "]";
  Fields f(impl_->steps[index], where);
  Observation o;
  o.episode_id = impl_->episode.episode_id;
  HIMM_ASSIGN_OR_RETURN(o.step, f.Get<uint32_t>("step"));
  HIMM_ASSIGN_OR_RETURN(o.stamp_ns, f.Get<int64_t>("stamp_ns", int64_t{0}));
  const json* pj = f.Child("pose");
  if (!pj) return Status::InvalidArgument(where + ".pose is missing");
  Fields pf(*pj, where + ".pose");
  HIMM_ASSIGN_OR_RETURN(auto pos, pf.Get<std::vector<double>>("position"));
  HIMM_ASSIGN_OR_RETURN(auto ori, pf.Get<std::vector<double>>("orientation"));
  if (pos.size() != 3 || ori.size() != 4) {
    return Status::InvalidArgument(where +
                                   ".pose needs position [x,y,z] and orientation [x,y,z,w]");
  }
  o.pose.position = {pos[0], pos[1], pos[2]};
  o.pose.orientation = Eigen::Quaterniond(ori[3], ori[0], ori[1], ori[2]);
  if (const json* kj = f.Child("intrinsics")) {
    HIMM_ASSIGN_OR_RETURN(o.intrinsics, ParseIntrinsics(*kj, where + ".intrinsics"));
  } else if (impl_->default_intrinsics) {
    o.intrinsics = *impl_->default_intrinsics;
  } else {
    return Status::InvalidArgument(where + " has no intrinsics and the file has no default");
  }
  HIMM_ASSIGN_OR_RETURN(std::string rgb_file, f.Get<std::string>("rgb"));
  HIMM_ASSIGN_OR_RETURN(o.rgb.data, ReadRecordingFile(impl_->dir, rgb_file, where + ".rgb"));
  o.rgb.encoding = rgb_file.ends_with(".jpg") || rgb_file.ends_with(".jpeg") ? ImageEncoding::kJpeg
                                                                             : ImageEncoding::kPng;
  HIMM_ASSIGN_OR_RETURN(std::string depth_file, f.Get<std::string>("depth", std::string()));
  if (!depth_file.empty()) {
    HIMM_ASSIGN_OR_RETURN(o.depth.data,
                          ReadRecordingFile(impl_->dir, depth_file, where + ".depth"));
    o.depth.encoding =
        depth_file.ends_with(".f32") ? ImageEncoding::kFloat32M : ImageEncoding::kPng16Mm;
  }
  HIMM_ASSIGN_OR_RETURN(o.global_embedding,
                        ParseEmbedding(f.Child("global_embedding"), where + ".global_embedding"));
  if (const json* rj = f.Child("regions")) {
    for (size_t i = 0; i < rj->size(); ++i) {
      const std::string rw = where + ".regions[" + std::to_string(i) + "]";
      Fields rf((*rj)[i], rw);
      Region r;
      HIMM_ASSIGN_OR_RETURN(r.label, rf.Get<std::string>("label"));
      HIMM_ASSIGN_OR_RETURN(r.score, rf.Get<float>("score", 1.0f));
      HIMM_ASSIGN_OR_RETURN(auto box, rf.Get<std::vector<float>>("box"));
      if (box.size() != 4) return Status::InvalidArgument(rw + ".box must be [x, y, w, h]");
      r.box = {box[0], box[1], box[2], box[3]};
      HIMM_ASSIGN_OR_RETURN(std::string mask, rf.Get<std::string>("mask", std::string()));
      if (!mask.empty()) {
        HIMM_ASSIGN_OR_RETURN(r.mask_png, ReadRecordingFile(impl_->dir, mask, rw + ".mask"));
      }
      if (const json* bj = rf.Child("box_3d")) {
        Fields bf(*bj, rw + ".box_3d");
        Box3D b;
        const json* mn = bf.Child("min");
        const json* mx = bf.Child("max");
        if (!mn || !mx) return Status::InvalidArgument(rw + ".box_3d needs min and max");
        HIMM_ASSIGN_OR_RETURN(b.min, ParseVec(*mn, rw + ".box_3d.min"));
        HIMM_ASSIGN_OR_RETURN(b.max, ParseVec(*mx, rw + ".box_3d.max"));
        r.box_3d = b;
      }
      HIMM_ASSIGN_OR_RETURN(r.embedding, ParseEmbedding(rf.Child("embedding"), rw + ".embedding"));
      o.regions.push_back(std::move(r));
    }
  }
  HIMM_ASSIGN_OR_RETURN(std::string state, f.Get<std::string>("cognitive_state", std::string()));
  HIMM_ASSIGN_OR_RETURN(o.cognitive_state, ParseCognitiveState(state));
  HIMM_ASSIGN_OR_RETURN(o.decision_log, f.Get<std::string>("decision_log", std::string()));
  return o;
}

// ---------------------------------------------------------------------------------------
struct EpisodeWriter::Impl {
  fs::path dir;
  json root;
};

EpisodeWriter::EpisodeWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
EpisodeWriter::~EpisodeWriter() = default;

Result<std::unique_ptr<EpisodeWriter>> EpisodeWriter::Create(const fs::path& dir,
                                                             const Episode& e) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_empty(dir, ec)) {
    return Status::AlreadyExists(dir.string() + " exists and is not empty");
  }
  for (const char* sub : {"rgb", "depth", "masks"}) {
    fs::create_directories(dir / sub, ec);
    if (ec) return Status::Internal("cannot create " + (dir / sub).string() + ": " + ec.message());
  }
  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  impl->root = {{"format", kEpisodeFormatVersion},
                {"episode", ToJson(e)},
                {"embedding_spaces", json::array()},
                {"steps", json::array()}};
  return std::unique_ptr<EpisodeWriter>(new EpisodeWriter(std::move(impl)));
}

void EpisodeWriter::SetEmbeddingSpaces(std::vector<EmbeddingSpace> spaces) {
  json arr = json::array();
  for (const auto& s : spaces) arr.push_back({{"name", s.name}, {"dimension", s.dimension}});
  impl_->root["embedding_spaces"] = arr;
}

Status EpisodeWriter::AddStep(const Observation& o) {
  const std::string name = StepName(o.step);
  json step = {{"step", o.step},
               {"stamp_ns", o.stamp_ns},
               {"pose", ToJson(o.pose)},
               {"intrinsics", ToJson(o.intrinsics)}};
  const std::string rgb = "rgb/" + name + std::string(Extension(o.rgb.encoding));
  HIMM_RETURN_IF_ERROR(WriteFileBytes(impl_->dir / rgb, o.rgb.data));
  step["rgb"] = rgb;
  if (!o.depth.empty()) {
    const std::string depth = "depth/" + name + std::string(Extension(o.depth.encoding));
    HIMM_RETURN_IF_ERROR(WriteFileBytes(impl_->dir / depth, o.depth.data));
    step["depth"] = depth;
  }
  if (!o.global_embedding.empty()) step["global_embedding"] = EmbeddingJson(o.global_embedding);
  json regions = json::array();
  for (size_t i = 0; i < o.regions.size(); ++i) {
    const Region& r = o.regions[i];
    json rj = {{"label", r.label},
               {"score", r.score},
               {"box", {r.box.x, r.box.y, r.box.width, r.box.height}}};
    if (!r.mask_png.empty()) {
      char suffix[24];
      std::snprintf(suffix, sizeof suffix, "_%02zu", i);
      const std::string mask = "masks/" + name + suffix + ".png";
      HIMM_RETURN_IF_ERROR(WriteFileBytes(impl_->dir / mask, r.mask_png));
      rj["mask"] = mask;
    }
    if (r.box_3d) rj["box_3d"] = ToJson(*r.box_3d);
    if (!r.embedding.empty()) rj["embedding"] = EmbeddingJson(r.embedding);
    regions.push_back(std::move(rj));
  }
  step["regions"] = std::move(regions);
  step["cognitive_state"] = ToString(o.cognitive_state);
  step["decision_log"] = o.decision_log;
  impl_->root["steps"].push_back(std::move(step));
  return Status::Ok();
}

Status EpisodeWriter::Finish() {
  const fs::path tmp = impl_->dir / "episode.json.tmp";
  const std::string text = DumpJson(impl_->root, 1) + "\n";
  HIMM_RETURN_IF_ERROR(WriteFileBytes(tmp, std::vector<uint8_t>(text.begin(), text.end())));
  std::error_code ec;
  fs::rename(tmp, impl_->dir / "episode.json", ec);
  if (ec) return Status::Internal("cannot rename " + tmp.string() + ": " + ec.message());
  return Status::Ok();
}

}  // namespace himm
