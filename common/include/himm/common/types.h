#pragma once

// The domain model of himm: episodes and their posed RGB-D observation steps.
// These are plain value types; the DDS wire types are converted to them at the service edge
// and the core never sees generated code.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "himm/common/status.h"

namespace himm {

enum class TaskKind { kEqa, kGoat, kFree };
enum class Split { kTrain, kTest, kLive };
enum class CognitiveState {
  kUnspecified,
  kExploration,
  kTargetVerification,
  kTargetApproaching,
  kCheckReadyToAnswer,
};

std::string_view ToString(TaskKind v);
std::string_view ToString(Split v);
std::string_view ToString(CognitiveState v);
// What a change event reports (MemoryEvent): "episode_begun", "episode_ended",
// "episode_deleted", "rules_added", "rule_deleted".
enum class EventKind { kEpisodeBegun, kEpisodeEnded, kEpisodeDeleted, kRulesAdded, kRuleDeleted };
std::string_view ToString(EventKind v);
Result<EventKind> ParseEventKind(std::string_view s);
// The state of an object instance: "present", "absent", "uncertain".
enum class ObjectState { kPresent, kAbsent, kUncertain };
std::string_view ToString(ObjectState v);
Result<ObjectState> ParseObjectState(std::string_view s);
// Whether a task succeeded, as its judge decided: reached within the task's distance, or the
// answer right. kUnknown where nothing judged it (a robot that only knows it stopped).
enum class Success { kUnknown, kYes, kNo };
// "yes", "no", "unknown"; ParseSuccess reads an empty string as "unknown".
std::string_view ToString(Success v);
Result<Success> ParseSuccess(std::string_view s);
// Parse the lower-case wire names ("eqa", "train", "target_verification", ...).
// Return INVALID_ARGUMENT naming the accepted values otherwise.
Result<TaskKind> ParseTaskKind(std::string_view s);
Result<Split> ParseSplit(std::string_view s);
Result<CognitiveState> ParseCognitiveState(std::string_view s);

// Camera pose in the environment frame: position in metres, orientation a unit quaternion
// rotating camera coordinates (x right, y down, z forward) into the environment frame.
struct Pose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();

  // The same numbers (not the same rotation: q and -q are unequal).
  bool operator==(const Pose& o) const {
    return position == o.position && orientation.coeffs() == o.orientation.coeffs();
  }
};

// Pinhole intrinsics in pixels.
struct Intrinsics {
  uint32_t width = 0;
  uint32_t height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;

  bool operator==(const Intrinsics&) const = default;
};

struct Box2D {
  float x = 0, y = 0, width = 0, height = 0;

  bool operator==(const Box2D&) const = default;
};

// Axis-aligned box in the environment frame, metres.
struct Box3D {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();

  Eigen::Vector3d centre() const { return (min + max) / 2; }

  bool operator==(const Box3D&) const = default;
};

// A vector in a named space. An empty space means "absent".
struct Embedding {
  std::string space;
  std::vector<float> values;
  bool empty() const { return space.empty(); }

  bool operator==(const Embedding&) const = default;
};

enum class ImageEncoding { kNone, kJpeg, kPng, kPng16Mm, kFloat32M };
std::string_view ToString(ImageEncoding v);
// Accepts "jpeg", "png", "png16_mm", "f32_m"; an empty string is kNone.
Result<ImageEncoding> ParseImageEncoding(std::string_view s);

// Encoded image bytes as received; decoding happens in validation and consumers.
struct Image {
  ImageEncoding encoding = ImageEncoding::kNone;
  std::vector<uint8_t> data;
  bool empty() const { return data.empty(); }

  bool operator==(const Image&) const = default;
};

struct Region {
  std::string label;
  float score = 0;
  Box2D box;
  std::vector<uint8_t> mask_png;  // optional 8-bit PNG mask of the image's size
  std::optional<Box3D> box_3d;
  Embedding embedding;  // optional
  // Who found it: empty for the robot's own, "himmd:<model>" for a region himmd proposed
  // with a vision-language model (docs/ros2.md, "Regions for robots without a detector").
  std::string source;

  bool operator==(const Region&) const = default;
};

// One observation step of an episode.
struct Observation {
  std::string episode_id;
  uint32_t step = 0;
  int64_t stamp_ns = 0;
  Pose pose;
  Intrinsics intrinsics;
  Image rgb;
  Image depth;
  Embedding global_embedding;  // optional
  std::vector<Region> regions;
  CognitiveState cognitive_state = CognitiveState::kUnspecified;
  std::string decision_log;

  bool operator==(const Observation&) const = default;
};

// The forms a domain struct's field takes, for its field list.
namespace field {
inline constexpr unsigned kWire = 1;    // the DDS message (the IDL has a member of that name)
inline constexpr unsigned kFile = 2;    // episode.json, written and read back
inline constexpr unsigned kView = 4;    // himmctl --json (kFile fields and these)
inline constexpr unsigned kDigest = 8;  // the content digest a resend is recognised by
inline constexpr unsigned kAll = kWire | kFile | kView | kDigest;
// Absent from the JSON and the digest while empty (hashed as "name:value" when set), so
// that records made before the field existed keep their digests.
inline constexpr unsigned kOmitEmpty = 16;
}  // namespace field

// Calls visit(name, json_pointer, forms, member) for each field of a field list, in its
// order; `forms` is a std::integral_constant, so that `if constexpr (decltype(forms)::value
// & ...)` compiles a form's code only for the fields it carries. The wire conversion
// (idl/src/convert.cc), the JSON (json_codec.cc, episode_format.cc) and the digest
// (digest.cc) are loops over a struct's list; EpisodeFieldsTest checks every entry of each.
#define HIMM_VISIT_FIELD(member, json, forms) \
  visit(#member, json, std::integral_constant<unsigned, (forms)>{}, s.member);
#define HIMM_FIELD_VISITOR(Type, LIST)                  \
  template <class S, class Visit>                       \
  requires std::is_same_v<std::remove_const_t<S>, Type> \
  void VisitFields(S& s, Visit&& visit) { LIST(HIMM_VISIT_FIELD) }

// Outcome's fields, each once: member, JSON pointer, forms. ContentDigest hashes them in
// this order (an EndEpisode sent again is recognised by it).
#define HIMM_OUTCOME_FIELDS(X)                    \
  X(success, "/success", field::kAll)             \
  X(reported_done, "/reported_done", field::kAll) \
  X(answer, "/answer", field::kAll)               \
  X(path_length, "/path_length", field::kAll)

struct Outcome {
  Success success = Success::kUnknown;
  bool reported_done = false;  // the robot declared the task done (stopped, answered)
  std::string answer;
  double path_length = 0;  // metres

  bool operator==(const Outcome&) const = default;
};

struct Episode {
  std::string episode_id;
  std::string environment_id;
  std::string robot_id;
  TaskKind task_kind = TaskKind::kFree;
  std::string instruction;
  // The task's category, e.g. an A-EQA question category ("object localization"); rules
  // extracted from the episode carry it. May be empty.
  std::string category;
  Split split = Split::kLive;
  int64_t start_ns = 0;
  int64_t end_ns = 0;  // 0 while open
  Outcome outcome;
  std::string ground_truth_answer;
  std::vector<Eigen::Vector3d> ground_truth_trajectory;
  uint32_t observation_count = 0;  // maintained by the store

  bool ended() const { return end_ns != 0; }

  bool operator==(const Episode&) const = default;
};

// Episode's fields, each once: its member, its place in the JSON (a JSON pointer into the
// episode object) and its forms, in the digest's order. A field added to Episode and here
// reaches each form; EpisodeFieldsTest checks every entry, and that the list names every
// member.
#define HIMM_EPISODE_FIELDS(X)                                        \
  X(episode_id, "/episode_id", field::kAll)                           \
  X(environment_id, "/environment_id", field::kAll)                   \
  X(robot_id, "/robot_id", field::kAll)                               \
  X(task_kind, "/task_kind", field::kAll)                             \
  X(instruction, "/instruction", field::kAll)                         \
  X(split, "/split", field::kAll)                                     \
  X(start_ns, "/start_ns", field::kAll)                               \
  X(category, "/category", field::kAll | field::kOmitEmpty)           \
  X(ground_truth_answer, "/ground_truth/answer", field::kAll)         \
  X(ground_truth_trajectory, "/ground_truth/trajectory", field::kAll) \
  X(end_ns, "/end_ns", field::kWire | field::kFile | field::kView)    \
  X(outcome, "/outcome", field::kWire | field::kFile | field::kView)  \
  X(observation_count, "/observation_count", field::kWire | field::kView)

HIMM_FIELD_VISITOR(Outcome, HIMM_OUTCOME_FIELDS)
HIMM_FIELD_VISITOR(Episode, HIMM_EPISODE_FIELDS)

// A labelled point of the environment frame, drawn on a map render: a recalled target, an
// object instance, a goal.
struct MapMark {
  Eigen::Vector3d at = Eigen::Vector3d::Zero();
  std::string label;

  bool operator==(const MapMark&) const = default;
};

// A cluster of free cells bordering unknown space on an episode's exploration map.
struct Frontier {
  uint32_t id = 0;  // stable across updates while the frontier persists
  Eigen::Vector2d point = Eigen::Vector2d::Zero();     // reachable representative, metres
  uint32_t cells = 0;                                  // cluster size
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();  // metres

  bool operator==(const Frontier&) const = default;
};

// An embedding space: its name, fixed dimension and who provides the vectors.
struct EmbeddingSpace {
  std::string name;
  uint32_t dimension = 0;
  std::string provider;  // "client", "builtin", or an endpoint name

  bool operator==(const EmbeddingSpace&) const = default;
};

}  // namespace himm
