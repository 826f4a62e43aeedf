#include "himm/bridge/bag_import.h"

#include <algorithm>
#include <limits>
#include <optional>
#include <set>

#include "himm/bridge/bag.h"
#include "himm/wire/ros_definition.h"

namespace himm::bridge {

namespace {

constexpr std::string_view kCompressed = ros_type::kCompressedImage;

// Each of the bag's topics' role; FAILED_PRECONDITION when a configured one is missing
// (except the depth camera's calibration and /tf_static, which a bag may lack) or of a type
// it cannot be.
Result<std::vector<FeedRole>> Roles(const std::vector<BagTopic>& topics, const FeedTopics& want) {
  std::vector<FeedRole> roles(topics.size(), FeedRole::kOther);
  std::string listed;
  for (const BagTopic& t : topics) listed += "\n  " + t.name + " (" + t.type + ")";
  for (size_t i = 0; i < topics.size(); ++i) {
    const FeedRole role = RoleOf(want, topics[i].name);
    if (role == FeedRole::kOther) continue;
    const bool typed = IsFrame(role)
                           ? topics[i].type == ros_type::kImage || topics[i].type == kCompressed
                           : topics[i].type == LiveTypeOf(role, topics[i].name);
    if (!typed || topics[i].serialization_format != "cdr") {
      return Status::FailedPrecondition("topic " + topics[i].name + " is " + topics[i].type +
                                        " in " + topics[i].serialization_format +
                                        ", not what it is configured as; the bag has:" + listed);
    }
    // A type of another layout than himm's under the same name is refused, never misread.
    if (!topics[i].definition.empty()) {
      if (Status same = wire::CompareRosDefinition(topics[i].type, topics[i].definition);
          !same.ok()) {
        return Status::FailedPrecondition(
            "topic " + topics[i].name + " (" + topics[i].type +
            ") is laid out otherwise than himm reads it: " + same.message());
      }
    }
    roles[i] = role;
  }
  for (const std::string* required :
       {&want.colour, &want.depth, &want.camera_info, &want.detections, &want.tf}) {
    if (required->empty()) continue;  // not configured
    if (std::ranges::none_of(topics, [&](const BagTopic& t) { return t.name == *required; })) {
      return Status::FailedPrecondition("the bag has no topic " + *required +
                                        " (set it in --config); it has:" + listed);
    }
  }
  return roles;
}

}  // namespace

Result<BagImportReport> ImportBag(const std::string& path, const FeedOptions& options,
                                  const std::function<Status(Observation)>& store,
                                  const std::function<void(uint64_t, uint64_t)>& progress) {
  HIMM_ASSIGN_OR_RETURN(auto bag, OpenBag(path));
  HIMM_ASSIGN_OR_RETURN(std::vector<FeedRole> roles, Roles(bag->topics(), options.topics));
  uint64_t camera_total = 0;
  for (size_t i = 0; i < roles.size(); ++i) {
    if (IsFrame(roles[i])) camera_total += bag->topics()[i].message_count;
  }
  BagImportReport report;
  // The whole recording's transforms first; a bag of an hour at 100 Hz holds 360,000 per frame.
  TransformBuffer tf({.history_ns = std::numeric_limits<int64_t>::max() / 2,
                      .max_extrapolation_ns = 0,
                      .max_frames = 4096,
                      .max_samples_per_frame = 10'000'000});
  // Every detection set waits for its frame: the whole bag's are kept.
  FeedOptions whole = options;
  whole.keyframes.max_detection_sets = std::numeric_limits<size_t>::max();
  CameraFeed feed(tf, whole);
  BagMessage m;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool more, bag->Next(&m));
    if (!more) break;
    const FeedRole role = roles[m.topic];
    const std::string& topic = bag->topics()[m.topic].name;
    if (role == FeedRole::kDetections) {
      if (Status st = feed.Take(role, topic, m.data); !st.ok()) feed.NoteProblem(st);
    } else if (role == FeedRole::kTf || role == FeedRole::kTfStatic) {
      if (Status st = feed.Take(role, topic, m.data); !st.ok()) {
        return Status(st.code(),
                      "the message at " + std::to_string(m.stamp_ns) + " ns on " + st.message());
      }
    }
  }
  // Then the camera, in a second pass over the same files.
  bag->Rewind();
  uint64_t done = 0;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool more, bag->Next(&m));
    if (!more) break;
    const FeedRole role = roles[m.topic];
    const BagTopic& topic = bag->topics()[m.topic];
    if (role == FeedRole::kCameraInfo || role == FeedRole::kDepthCameraInfo) {
      if (Status st = feed.Take(role, topic.name, m.data); !st.ok()) feed.NoteProblem(st);
      continue;
    }
    if (!IsFrame(role)) continue;
    ++report.frames;
    if (progress) progress(++done, camera_total);
    // Frames are checked and paired by their headers; only keyframes' pixels are decoded.
    Result<CameraImage> frame =
        DecodeFrame(role, topic.name, topic.type == kCompressed, m.data, options.images);
    if (!frame.ok()) {
      feed.CountUndecodable(frame.status());
      continue;
    }
    std::optional<Observation> obs = feed.AddFrame(std::move(*frame));
    if (!obs) continue;
    if (report.first_stamp_ns == 0) report.first_stamp_ns = obs->stamp_ns;
    report.last_stamp_ns = obs->stamp_ns;
    HIMM_RETURN_IF_ERROR(store(std::move(*obs)));
  }
  report.cut_short = bag->cut_short();
  report.transforms = feed.transforms();
  report.detections = feed.detections();
  report.observations = feed.pipeline().observations();
  for (size_t r = 0; r < report.dropped.size(); ++r) {
    report.dropped[r] = feed.pipeline().dropped(static_cast<DropReason>(r));
  }
  report.problems = feed.problems();
  return report;
}

}  // namespace himm::bridge
