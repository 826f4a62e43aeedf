// himmctl export --format mcap against a real himmd: a rendered episode ingested from its
// directory, exported as an MCAP bag, read by readers that are not himm's (the format's own
// TypeScript implementation and a ROS 2 CDR deserializer, tests/interop/mcap), and imported
// back with himmctl import-bag as another robot's episode: the same steps, poses within
// 1e-6, the same map.

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "../unit/test_util.h"
#include "harness.h"

namespace himm::testing {
namespace mcap_export_test {
namespace {

using json = nlohmann::json;

class McapExportTest : public ServedTest {
 protected:
  void SetUp() override {
    ServedTest::SetUp();
    MakeEpisode(tmp_.file("recorded"), {"--steps", "8", "--episode-id", "ep-rendered"});
    auto ingested = Ctl({"ingest", tmp_.file("recorded"), "--no-progress"});
    ASSERT_EQ(ingested.exit_code, 0) << ingested.err;
  }
};

TEST_F(McapExportTest, TheExportReadsElsewhereAndImportsBackAsTheSameSteps) {
  const std::string bag = tmp_.file("ep-rendered.mcap");
  auto exported =
      Ctl({"--json", "export", "ep-rendered", bag, "--format", "mcap", "--no-progress"});
  ASSERT_EQ(exported.exit_code, 0) << exported.err << TailLines(server_->Log(), 30);
  EXPECT_EQ(ParseJsonOutput(exported)["observations"], 8);

  // The format's own reader and a ROS 2 deserializer.
  auto read =
      himm::Run(HIMM_NODE_BIN, {HIMM_SOURCE_DIR "/tests/interop/mcap/read_mcap.mjs", bag}, 60000);
  ASSERT_EQ(read.exit_code, 0)
      << read.err << "\n(tests/interop/mcap needs its packages: deploy/install-deps.sh)";
  const json j = ParseJsonOutput(read);
  EXPECT_EQ(j["profile"], "ros2");
  EXPECT_EQ(j["opcodes"].front(), "Header");
  EXPECT_EQ(j["opcodes"].back(), "Footer");
  const json& topics = j["topics"];
  const std::map<std::string, std::pair<std::string, int>> expected = {
      {"/camera/color/image_raw", {"sensor_msgs/msg/CompressedImage", 8}},
      {"/camera/aligned_depth_to_color/image_raw", {"sensor_msgs/msg/Image", 8}},
      {"/camera/color/camera_info", {"sensor_msgs/msg/CameraInfo", 8}},
      {"/tf", {"tf2_msgs/msg/TFMessage", 8}},
      {"/map", {"nav_msgs/msg/OccupancyGrid", 1}},
      {"/trajectory", {"nav_msgs/msg/Path", 1}},
      {"/objects", {"visualization_msgs/msg/MarkerArray", 1}}};
  ASSERT_EQ(topics.size(), expected.size()) << topics.dump();
  for (const auto& [topic, type_count] : expected) {
    ASSERT_TRUE(topics.contains(topic)) << topic;
    EXPECT_EQ(topics[topic]["type"], type_count.first) << topic;
    EXPECT_EQ(topics[topic]["count"], type_count.second) << topic;
    EXPECT_EQ(topics[topic]["schema_encoding"], "ros2msg");
    EXPECT_EQ(topics[topic]["message_encoding"], "cdr");
  }
  auto first = client_->GetObservation("ep-rendered", 0, false);
  ASSERT_TRUE(first.ok());
  const Observation& o = first->observation;
  const json& info = topics["/camera/color/camera_info"]["first"]["message"];
  EXPECT_EQ(info["width"], o.intrinsics.width);
  EXPECT_DOUBLE_EQ(info["k"][0].get<double>(), o.intrinsics.fx);
  EXPECT_DOUBLE_EQ(info["k"][5].get<double>(), o.intrinsics.cy);
  const json& tf = topics["/tf"]["first"]["message"]["transforms"][0];
  EXPECT_EQ(tf["header"]["frame_id"], "map");
  EXPECT_DOUBLE_EQ(tf["transform"]["translation"]["x"].get<double>(), o.pose.position.x());
  EXPECT_DOUBLE_EQ(tf["transform"]["rotation"]["w"].get<double>(), o.pose.orientation.w());
  EXPECT_EQ(topics["/tf"]["first"]["log_time"], o.stamp_ns);
  const json& depth = topics["/camera/aligned_depth_to_color/image_raw"]["first"]["message"];
  EXPECT_EQ(depth["encoding"], "16UC1");
  EXPECT_EQ(depth["data_length"], 2 * o.intrinsics.width * o.intrinsics.height);
  auto map = client_->GetMap("ep-rendered", [] {
    MapRequest r;
    r.include_grid = true;
    return r;
  }());
  ASSERT_TRUE(map.ok());
  const json& grid = topics["/map"]["first"]["message"];
  EXPECT_EQ(grid["info"]["width"], map->width);
  EXPECT_EQ(grid["data_length"], map->cells.size());
  EXPECT_EQ(topics["/trajectory"]["first"]["message"]["poses"].size(), 8u);

  // Back in as another robot's episode, every frame a keyframe.
  const std::string config = tmp_.file("every-frame.yaml");
  std::ofstream(config) << "environment_id: " << client_->GetEpisode("ep-rendered")->environment_id
                        << "\nkeyframes:\n  min_interval_s: 0\n  min_translation_m: 0\n"
                           "  min_rotation_deg: 0\n";
  auto imported = Ctl({"--json", "import-bag", bag, "--config", config, "--robot", "r2",
                       "--episode-id", "ep-reimported", "--no-progress"});
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  EXPECT_EQ(ParseJsonOutput(imported)["stored"], 8);
  for (uint32_t step = 0; step < 8; ++step) {
    auto a = client_->GetObservation("ep-rendered", step, true);
    auto b = client_->GetObservation("ep-reimported", step, true);
    ASSERT_TRUE(a.ok() && b.ok()) << step;
    EXPECT_EQ(b->observation.stamp_ns, a->observation.stamp_ns);
    EXPECT_LT((b->observation.pose.position - a->observation.pose.position).norm(), 1e-6);
    EXPECT_LT(b->observation.pose.orientation.angularDistance(a->observation.pose.orientation),
              1e-6);
    EXPECT_EQ(b->observation.rgb, a->observation.rgb);
  }
  auto again = client_->GetMap("ep-reimported", [] {
    MapRequest r;
    r.include_grid = true;
    return r;
  }());
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->cells, map->cells) << "the same map";
  EXPECT_EQ(again->origin, map->origin);
}

}  // namespace
}  // namespace mcap_export_test
}  // namespace himm::testing
