// An episode written as an MCAP bag of standard ROS 2 messages: its topics carry their ROS 2
// types with the IDL's definitions as schemas, the map, trajectory and object markers decode
// as those types, and importing the bag gives back the episode's steps (stamps, poses within
// 1e-6, the colour bytes, the depth readings).

#include "himm/bridge/episode_bag.h"

#include <fastdds/rtps/common/SerializedPayload.h>
#include <gtest/gtest.h>

#include <yaml-cpp/yaml.h>
#include <map>

#include "himm/bridge/bag.h"
#include "himm/bridge/bag_import.h"
#include "himm/common/image_codec.h"
#include "himm/wire/ros_definition.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "ros2/visualization_msgsPubSubTypes.h"
#include "test_util.h"

namespace himm::bridge {
namespace episode_bag_test {
namespace {

constexpr int64_t kMs = 1'000'000;

template <class PubSubType, class Msg>
bool Decode(const std::vector<uint8_t>& cdr, Msg* msg) {
  PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(cdr.size()));
  std::copy(cdr.begin(), cdr.end(), payload.data);
  payload.length = static_cast<uint32_t>(cdr.size());
  return type.deserialize(&payload, msg);
}

class EpisodeBagTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (uint32_t step = 0; step < 6; ++step) {
      Observation o = himm::testing::SampleObservation("ep", step);
      o.stamp_ns = 1'800'000'000'000'000'000 + step * 100 * kMs;
      steps_.push_back(std::move(o));
    }
    map_.cell_size = 0.1;
    map_.origin = {-1, -2};
    map_.width = 3;
    map_.height = 2;
    map_.cells = {0, 1, 2, 1, 1, 0};
    ObjectReport sofa;
    sofa.instance.id = 7;
    sofa.instance.label = "sofa";
    sofa.instance.attributes = {"red"};
    sofa.instance.box = {{1, 1, 0}, {3, 2, 0.8}};
    sofa.state = ObjectState::kPresent;
    objects_ = {sofa};
  }

  std::string Write(const EpisodeBagOptions& options = {}) {
    const std::string file = tmp_.file("episode.mcap");
    auto bag = EpisodeBagWriter::Create(file, options);
    EXPECT_TRUE(bag.ok()) << bag.status().ToString();
    for (const Observation& o : steps_) EXPECT_TRUE((*bag)->Add(o).ok());
    EXPECT_TRUE((*bag)->Finish(map_, objects_).ok());
    return file;
  }

  himm::testing::TempDir tmp_;
  std::vector<Observation> steps_;
  MapView map_;
  std::vector<ObjectReport> objects_;
};

TEST_F(EpisodeBagTest, EachTopicHasItsRosTypeAndDefinition) {
  auto bag = OpenBag(Write());
  ASSERT_TRUE(bag.ok()) << bag.status().ToString();
  std::map<std::string, std::pair<std::string, uint64_t>> topics;
  for (const BagTopic& t : (*bag)->topics()) topics[t.name] = {t.type, t.message_count};
  const FeedTopics defaults;
  using P = std::pair<std::string, uint64_t>;
  EXPECT_EQ(topics[defaults.colour], P(std::string(ros_type::kCompressedImage), 6));
  EXPECT_EQ(topics[defaults.depth], P(std::string(ros_type::kImage), 6));
  EXPECT_EQ(topics[defaults.camera_info], P(std::string(ros_type::kCameraInfo), 6));
  EXPECT_EQ(topics[defaults.tf], P(std::string(ros_type::kTfMessage), 6));
  EXPECT_EQ(topics["/map"], P(std::string(ros_type::kOccupancyGrid), 1));
  EXPECT_EQ(topics["/trajectory"], P(std::string(ros_type::kPath), 1));
  EXPECT_EQ(topics["/objects"], P(std::string(ros_type::kMarkerArray), 1));

  BagMessage m;
  std::map<std::string, std::vector<uint8_t>> last;
  while (*(*bag)->Next(&m)) last[(*bag)->topics()[m.topic].name] = m.data;
  nav_msgs::msg::OccupancyGrid grid;
  ASSERT_TRUE(Decode<nav_msgs::msg::OccupancyGridPubSubType>(last["/map"], &grid));
  EXPECT_EQ(grid.info().width(), 3u);
  EXPECT_FLOAT_EQ(grid.info().resolution(), 0.1f);
  EXPECT_EQ(grid.info().origin().position().y(), -2);
  EXPECT_EQ(grid.data(), (std::vector<int8_t>{-1, 0, 100, 0, 0, -1}));
  EXPECT_EQ(grid.header().frame_id(), "map");
  nav_msgs::msg::Path path;
  ASSERT_TRUE(Decode<nav_msgs::msg::PathPubSubType>(last["/trajectory"], &path));
  ASSERT_EQ(path.poses().size(), 6u);
  EXPECT_DOUBLE_EQ(path.poses()[5].pose().position().x(), steps_[5].pose.position.x());
  visualization_msgs::msg::MarkerArray markers;
  ASSERT_TRUE(Decode<visualization_msgs::msg::MarkerArrayPubSubType>(last["/objects"], &markers));
  ASSERT_EQ(markers.markers().size(), 2u);
  EXPECT_EQ(markers.markers()[0].id(), 7);
  EXPECT_DOUBLE_EQ(markers.markers()[0].pose().position().x(), 2);
  EXPECT_DOUBLE_EQ(markers.markers()[0].scale().z(), 0.8);
  EXPECT_EQ(markers.markers()[1].text(), "red sofa (present)");
}

TEST_F(EpisodeBagTest, ImportingTheBagGivesBackTheSteps) {
  const std::string file = Write({.mcap = {.compression = mcap::Compression::kLz4}});
  FeedOptions options;
  options.keyframes.min_interval_ns = 0;
  options.keyframes.min_translation_m = 0;
  options.keyframes.min_rotation_rad = 0;
  std::vector<Observation> imported;
  auto report = ImportBag(file, options, [&](Observation o) {
    imported.push_back(std::move(o));
    return Status::Ok();
  });
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  ASSERT_EQ(imported.size(), steps_.size()) << report->problems.size();
  for (size_t i = 0; i < steps_.size(); ++i) {
    const Observation &a = steps_[i], &b = imported[i];
    EXPECT_EQ(b.stamp_ns, a.stamp_ns);
    EXPECT_LT((b.pose.position - a.pose.position).norm(), 1e-6);
    EXPECT_LT(b.pose.orientation.angularDistance(a.pose.orientation), 1e-6);
    EXPECT_EQ(b.intrinsics, a.intrinsics);
    EXPECT_EQ(b.rgb, a.rgb) << "the stored JPEG, byte for byte";
    auto da = DecodeDepth(a.depth, 64, 48);
    auto db = DecodeDepth(b.depth, 64, 48);
    ASSERT_TRUE(da.ok() && db.ok());
    EXPECT_EQ(cv::norm(*da, *db, cv::NORM_INF), 0.0) << "step " << i;
  }
}

TEST_F(EpisodeBagTest, ABagDirectoryCarriesTheMetadataRosbag2Reads) {
  const std::string dir = tmp_.file("kitchen");
  auto bag = EpisodeBagWriter::Create(dir);
  ASSERT_TRUE(bag.ok()) << bag.status().ToString();
  for (const Observation& o : steps_) ASSERT_TRUE((*bag)->Add(o).ok());
  ASSERT_TRUE((*bag)->Finish(map_, objects_).ok());
  const YAML::Node info = YAML::LoadFile(dir + "/metadata.yaml")["rosbag2_bagfile_information"];
  EXPECT_EQ(info["version"].as<int>(), 5);
  EXPECT_EQ(info["storage_identifier"].as<std::string>(), "mcap");
  EXPECT_EQ(info["message_count"].as<uint64_t>(), 4u * 6 + 3);
  EXPECT_EQ(info["starting_time"]["nanoseconds_since_epoch"].as<int64_t>(), steps_[0].stamp_ns);
  EXPECT_EQ(info["duration"]["nanoseconds"].as<int64_t>(),
            steps_.back().stamp_ns - steps_.front().stamp_ns);
  EXPECT_EQ(info["relative_file_paths"][0].as<std::string>(), "kitchen_0.mcap");
  EXPECT_EQ(info["files"][0]["message_count"].as<uint64_t>(), 27u);
  EXPECT_EQ(info["compression_format"].as<std::string>(), "");
  std::map<std::string, uint64_t> counts;
  for (const auto& t : info["topics_with_message_count"]) {
    EXPECT_EQ(t["topic_metadata"]["serialization_format"].as<std::string>(), "cdr");
    EXPECT_EQ(t["topic_metadata"]["offered_qos_profiles"].as<std::string>(), "");
    counts[t["topic_metadata"]["name"].as<std::string>()] = t["message_count"].as<uint64_t>();
  }
  EXPECT_EQ(counts.size(), 7u);
  EXPECT_EQ(counts["/tf"], 6u);
  EXPECT_EQ(counts["/map"], 1u);
  // The directory reads back as a bag, through its metadata.
  FeedOptions every_frame;
  every_frame.keyframes.min_interval_ns = 0;
  every_frame.keyframes.min_translation_m = 0;
  every_frame.keyframes.min_rotation_rad = 0;
  size_t stored = 0;
  auto report = ImportBag(dir, every_frame, [&](Observation) {
    ++stored;
    return Status::Ok();
  });
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(stored, steps_.size());
  EXPECT_EQ(EpisodeBagWriter::Create(dir).status().code(), Code::kAlreadyExists);
}

TEST_F(EpisodeBagTest, ImagesThatAreNoStandardMessageAreRefused) {
  auto bag = EpisodeBagWriter::Create(tmp_.file("bad.mcap"));
  ASSERT_TRUE(bag.ok());
  Observation o = steps_[0];
  o.rgb.encoding = ImageEncoding::kPng16Mm;
  EXPECT_EQ((*bag)->Add(o).code(), Code::kInvalidArgument);
  o = steps_[0];
  o.depth.data.resize(10);
  const Status st = (*bag)->Add(o);
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_NE(st.message().find("step 0"), std::string::npos) << st.ToString();
}

}  // namespace
}  // namespace episode_bag_test
}  // namespace himm::bridge
