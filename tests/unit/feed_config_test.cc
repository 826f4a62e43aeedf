// The feed's YAML, shared by himm-recorder and himmctl import-bag: every section read into
// its options, the defaults kept where a key is absent, and a mistake refused by name.

#include "himm/bridge/feed_config.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "test_util.h"

namespace himm::bridge {
namespace feed_config_test {
namespace {

class FeedConfigTest : public ::testing::Test {
 protected:
  Status Read(const std::string& yaml, FeedConfig* c) {
    const std::string path = tmp_.file("feed.yaml");
    std::ofstream(path) << yaml;
    return ReadFeedConfig(path, c);
  }
  testing::TempDir tmp_;
};

TEST_F(FeedConfigTest, EverySectionIsRead) {
  FeedConfig c;
  const Status st = Read(
      "robot_id: tb4-02\nenvironment_id: flat-3\nmap_frame: world\n"
      "topics:\n  colour: /cam/rgb/compressed\n  depth: /cam/depth\n  camera_info: /cam/info\n"
      "  depth_camera_info: /cam/depth_info\n  detections: /yolo\n  tf: /ns/tf\n"
      "  tf_static: /ns/tf_static\n"
      "keyframes:\n  max_skew_ms: 15\n  min_interval_s: 0.5\n  max_interval_s: 4\n"
      "  min_translation_m: 0.4\n  min_rotation_deg: 30\n"
      "recorder:\n  episode_id: run-1\n  idle_timeout_s: 12\n  hold_ms: 150\n  queue: 16\n"
      "  window: 4\n  diagnostics_period_s: 0\n"
      "ros:\n  domain: 7\n  interfaces: [127.0.0.1]\n"
      "himm:\n  domain: 42\n  partition: fleet\n  transport: tcp\n  initial_peers: "
      "[10.0.0.2:7400]\n"
      "  security:\n    enable: true\n    enclave: /himm/robots/tb4-02\n",
      &c);
  ASSERT_TRUE(st.ok()) << st.ToString();
  EXPECT_EQ(c.robot_id, "tb4-02");
  EXPECT_EQ(c.environment_id, "flat-3");
  EXPECT_EQ(c.feed.topics.map_frame, "world");
  EXPECT_EQ(c.feed.topics.colour, "/cam/rgb/compressed");
  EXPECT_EQ(c.feed.topics.depth_camera_info, "/cam/depth_info");
  EXPECT_EQ(c.feed.topics.detections, "/yolo");
  EXPECT_EQ(c.feed.topics.tf_static, "/ns/tf_static");
  EXPECT_EQ(c.feed.keyframes.max_skew_ns, 15'000'000);
  EXPECT_EQ(c.feed.keyframes.min_interval_ns, 500'000'000);
  EXPECT_EQ(c.feed.keyframes.max_interval_ns, 4'000'000'000);
  EXPECT_DOUBLE_EQ(c.feed.keyframes.min_translation_m, 0.4);
  EXPECT_NEAR(c.feed.keyframes.min_rotation_rad, M_PI / 6, 1e-12);
  EXPECT_EQ(c.recorder.episode_id, "run-1");
  EXPECT_DOUBLE_EQ(c.recorder.idle_timeout_s, 12);
  EXPECT_EQ(c.recorder.hold_ms, 150);
  EXPECT_EQ(c.recorder.queue, 16u);
  EXPECT_EQ(c.recorder.window, 4u);
  EXPECT_DOUBLE_EQ(c.recorder.diagnostics_period_s, 0);
  EXPECT_EQ(c.ros.domain, 7);
  EXPECT_EQ(c.ros.interfaces, std::vector<std::string>{"127.0.0.1"});
  EXPECT_EQ(c.himm.domain, 42);
  EXPECT_EQ(c.himm.partition, "fleet");
  EXPECT_EQ(c.himm.transport, "tcp");
  EXPECT_EQ(c.himm.initial_peers, std::vector<std::string>{"10.0.0.2:7400"});
  EXPECT_TRUE(c.himm.security.enable);
  EXPECT_EQ(c.himm.security.enclave, "/himm/robots/tb4-02");
}

TEST_F(FeedConfigTest, AbsentKeysKeepTheirDefaultsAndAnEmptyFileIsAllDefaults) {
  FeedConfig c;
  ASSERT_TRUE(Read("environment_id: lab\n", &c).ok());
  const FeedConfig defaults;
  EXPECT_EQ(c.robot_id, defaults.robot_id);
  EXPECT_EQ(c.feed.topics.colour, defaults.feed.topics.colour);
  EXPECT_EQ(c.feed.keyframes.min_interval_ns, defaults.feed.keyframes.min_interval_ns);
  EXPECT_EQ(c.recorder.window, defaults.recorder.window);
  FeedConfig empty;
  EXPECT_TRUE(Read("", &empty).ok());
}

// The example the recorder's package installs is a configuration it reads.
TEST_F(FeedConfigTest, TheShippedExampleIsRead) {
  FeedConfig c;
  const Status st = ReadFeedConfig(HIMM_SOURCE_DIR "/deploy/himm-recorder.example.yaml", &c);
  ASSERT_TRUE(st.ok()) << st.ToString();
  EXPECT_EQ(c.environment_id, "flat-3");
  EXPECT_EQ(c.himm.initial_peers, std::vector<std::string>{"192.168.1.10"});
  EXPECT_EQ(c.himm.security.enclave, "/himm/robots/tb4-02");
}

TEST_F(FeedConfigTest, EpisodesBeginAtStartOrByService) {
  FeedConfig c;
  EXPECT_EQ(c.recorder.begin, "start");
  EXPECT_EQ(c.recorder.services, "/himm_recorder");
  ASSERT_TRUE(Read("recorder:\n  begin: service\n  services: /tb4_02/recorder\n", &c).ok());
  EXPECT_EQ(c.recorder.begin, "service");
  EXPECT_EQ(c.recorder.services, "/tb4_02/recorder");
  FeedConfig none;
  ASSERT_TRUE(Read("recorder:\n  services: \"\"\n", &none).ok());  // no services
  EXPECT_TRUE(none.recorder.services.empty());
}

TEST_F(FeedConfigTest, MistakesAreRefusedByName) {
  const struct {
    const char* yaml;
    const char* says;
  } cases[] = {
      {"topics:\n  color: /x\n", "unknown key 'topics.color'"},
      {"himm:\n  security:\n    enabled: true\n", "unknown key 'himm.security.enabled'"},
      {"robots: 2\n", "unknown key 'robots'"},
      {"topics: /camera\n", "topics must be a map"},
      {"recorder:\n  begin: on_boot\n", "recorder.begin is 'on_boot'"},
      {"recorder:\n  begin: service\n  services: \"\"\n", "nothing could begin an episode"},
      {"recorder:\n  services: himm_recorder\n", "recorder.services 'himm_recorder' is no"},
      {"recorder:\n  services: /a//b\n", "recorder.services '/a//b' is no"},
      {"recorder:\n  services: /robot/2nd\n", "recorder.services '/robot/2nd' is no"},
      {"recorder:\n  services: /rec-1\n", "recorder.services '/rec-1' is no"},
      {"recorder:\n  window: 0\n", "window 1..64"},
      {"ros:\n  domain: 300\n", "ros.domain 300 is outside 0..232"},
      {"keyframes:\n  min_interval_s: 3\n  max_interval_s: 1\n", "max_interval_s at least"},
      {"keyframes:\n  min_translation_m: fast\n", "bad conversion"},
      {"- a\n- b\n", "the file must be a map"},
  };
  for (const auto& c : cases) {
    FeedConfig config;
    const Status st = Read(c.yaml, &config);
    EXPECT_EQ(st.code(), Code::kInvalidArgument) << c.yaml;
    EXPECT_NE(st.message().find(c.says), std::string::npos) << c.yaml << " -> " << st.message();
    EXPECT_NE(st.message().find("feed.yaml"), std::string::npos) << "names the file";
  }
}

}  // namespace
}  // namespace feed_config_test
}  // namespace himm::bridge
