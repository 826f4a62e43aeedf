#include "himm/bridge/bag_import.h"

#include <algorithm>
#include <limits>
#include <optional>
#include <set>

#include "himm/bridge/bag.h"
#include "himm/wire/ros_definition.h"

namespace himm::bridge {

namespace {

using ros_type::kCameraInfo;
using ros_type::kImage;
constexpr std::string_view kCompressed = ros_type::kCompressedImage;
constexpr std::string_view kTf = ros_type::kTfMessage;

enum class Role {
  kColour,
  kDepth,
  kCameraInfo,
  kDepthCameraInfo,
  kDetections,
  kTf,
  kTfStatic,
  kOther
};

// Each of the bag's topics' role; FAILED_PRECONDITION when a configured one is missing
// (except /tf_static, which a bag may lack) or of a type it cannot be.
Result<std::vector<Role>> Roles(const std::vector<BagTopic>& topics, const BagTopics& want) {
  std::vector<Role> roles(topics.size(), Role::kOther);
  const struct {
    const std::string& name;
    Role role;
    std::vector<std::string_view> types;
    bool required;
  } wanted[] = {{want.colour, Role::kColour, {kImage, kCompressed}, true},
                {want.depth, Role::kDepth, {kImage, kCompressed}, true},
                {want.camera_info, Role::kCameraInfo, {kCameraInfo}, true},
                {want.depth_camera_info, Role::kDepthCameraInfo, {kCameraInfo}, false},
                {want.detections, Role::kDetections, {ros_type::kDetection2DArray}, true},
                {want.tf, Role::kTf, {kTf}, true},
                {want.tf_static, Role::kTfStatic, {kTf}, false}};
  std::string listed;
  for (const BagTopic& t : topics) listed += "\n  " + t.name + " (" + t.type + ")";
  for (const auto& w : wanted) {
    if (w.name.empty()) continue;  // not configured
    bool found = false;
    for (size_t i = 0; i < topics.size(); ++i) {
      if (topics[i].name != w.name) continue;
      found = true;
      bool typed = false;
      for (std::string_view type : w.types) typed = typed || topics[i].type == type;
      if (!typed || topics[i].serialization_format != "cdr") {
        return Status::FailedPrecondition("topic " + w.name + " is " + topics[i].type + " in " +
                                          topics[i].serialization_format +
                                          ", not what it is configured as; the bag has:" + listed);
      }
      // A type of another layout than himm's under the same name is refused, never misread.
      if (!topics[i].definition.empty()) {
        if (Status same = wire::CompareRosDefinition(topics[i].type, topics[i].definition);
            !same.ok()) {
          return Status::FailedPrecondition(
              "topic " + w.name + " (" + topics[i].type +
              ") is laid out otherwise than himm reads it: " + same.message());
        }
      }
      roles[i] = w.role;
    }
    if (!found && w.required) {
      return Status::FailedPrecondition("the bag has no topic " + w.name +
                                        " (set it in --config); it has:" + listed);
    }
  }
  return roles;
}

Status AddTransforms(TransformBuffer& tf, std::span<const uint8_t> data, bool is_static,
                     uint64_t* taken) {
  HIMM_ASSIGN_OR_RETURN(auto transforms, DecodeTfMessage(data));
  for (const StampedTransform& t : transforms) {
    if (tf.Add(t, is_static).ok()) ++*taken;
  }
  return Status::Ok();
}

}  // namespace

Result<BagImportReport> ImportBag(const std::string& path, const BagImportOptions& options,
                                  const std::function<Status(Observation)>& store,
                                  const std::function<void(uint64_t, uint64_t)>& progress) {
  HIMM_ASSIGN_OR_RETURN(auto bag, OpenBag(path));
  HIMM_ASSIGN_OR_RETURN(std::vector<Role> roles, Roles(bag->topics(), options.topics));
  uint64_t camera_total = 0;
  for (size_t i = 0; i < roles.size(); ++i) {
    if (roles[i] == Role::kColour || roles[i] == Role::kDepth) {
      camera_total += bag->topics()[i].message_count;
    }
  }
  BagImportReport report;
  // The whole recording's transforms first; a bag of an hour at 100 Hz holds 360,000 per frame.
  TransformBuffer tf({.history_ns = std::numeric_limits<int64_t>::max() / 2,
                      .max_extrapolation_ns = 0,
                      .max_frames = 4096,
                      .max_samples_per_frame = 10'000'000});
  std::vector<Detections> detections;
  BagMessage m;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool more, bag->Next(&m));
    if (!more) break;
    const Role role = roles[m.topic];
    if (role == Role::kDetections) {
      if (auto d = DecodeDetection2DArray(m.data); d.ok()) {
        detections.push_back(std::move(*d));
      } else if (report.problems.size() < 16) {
        report.problems.push_back(bag->topics()[m.topic].name + ": " + d.status().message());
      }
      continue;
    }
    if (role == Role::kTf || role == Role::kTfStatic) {
      HIMM_RETURN_IF_ERROR(
          AddTransforms(tf, m.data, role == Role::kTfStatic, &report.transforms)
              .WithContext(bag->topics()[m.topic].name + " at " + std::to_string(m.stamp_ns)));
    }
  }
  // Then the camera, in a second pass over the same files.
  bag->Rewind();
  // Frames are checked and paired by their headers; only keyframes' pixels are decoded.
  ImageOptions headers = options.images;
  headers.header_only = true;
  // Every detection set waits for its frame: the whole bag's are kept.
  KeyframeOptions keyframes = options.keyframes;
  keyframes.max_detection_sets = std::max(keyframes.max_detection_sets, detections.size());
  ObservationPipeline pipeline(tf, {options.topics.map_frame}, keyframes, options.images);
  report.detections = detections.size();
  for (Detections& d : detections) pipeline.AddDetections(std::move(d));
  uint64_t done = 0;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool more, bag->Next(&m));
    if (!more) break;
    const Role role = roles[m.topic];
    if (role == Role::kCameraInfo || role == Role::kDepthCameraInfo) {
      if (auto info = DecodeCameraInfo(m.data); !info.ok()) {
        continue;
      } else if (role == Role::kCameraInfo) {
        pipeline.SetCalibration(std::move(*info));
      } else {
        pipeline.SetDepthCalibration(std::move(*info));
      }
      continue;
    }
    if (role != Role::kColour && role != Role::kDepth) continue;
    ++report.frames;
    if (progress) progress(++done, camera_total);
    const bool compressed = bag->topics()[m.topic].type == kCompressed;
    Result<CameraImage> frame =
        compressed ? DecodeCompressedImage(m.data, headers) : DecodeImage(m.data, headers);
    if (frame.ok() && frame->depth != (role == Role::kDepth)) {
      frame = Status::InvalidArgument(bag->topics()[m.topic].name + " carries " +
                                      (frame->depth ? "depth" : "colour") + " images");
    }
    if (!frame.ok()) {
      pipeline.CountUndecodable();
      if (report.problems.size() < 16) {
        report.problems.push_back(bag->topics()[m.topic].name + ": " + frame.status().message());
      }
      continue;
    }
    std::optional<Observation> obs = pipeline.Add(std::move(*frame));
    if (!obs) continue;
    if (report.first_stamp_ns == 0) report.first_stamp_ns = obs->stamp_ns;
    report.last_stamp_ns = obs->stamp_ns;
    HIMM_RETURN_IF_ERROR(store(std::move(*obs)));
  }
  report.cut_short = bag->cut_short();
  report.observations = pipeline.observations();
  for (size_t r = 0; r < report.dropped.size(); ++r) {
    report.dropped[r] = pipeline.dropped(static_cast<DropReason>(r));
  }
  if (!pipeline.last_problem().empty() && report.problems.size() < 16) {
    report.problems.push_back(pipeline.last_problem());
  }
  return report;
}

}  // namespace himm::bridge
