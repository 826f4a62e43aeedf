// himmctl import-bag against a real himmd: a rosbag2 recording written by the test (a base
// moving at 0.5 m/s, its camera's JPEG colour and aligned depth, /tf and /tf_static) stored
// as one episode whose observations are posed by the recording's transforms; a dry run that
// stores nothing; a second import that stores nothing new.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../unit/test_util.h"
#include "bag_fixtures.h"
#include "harness.h"
#include "himm/common/image_codec.h"

namespace himm::testing {
namespace bag_import_test {
namespace {

using json = nlohmann::json;

class ImportBagTest : public ServedTest {
 protected:
  void SetUp() override {
    ServedTest::SetUp();
    bag_ = tmp_.file("recording.db3");
    WriteRecordingDb3(bag_);
  }
  static json Parse(const ProcessResult& r) { return ParseJsonOutput(r); }

  std::string bag_;
};

TEST_F(ImportBagTest, ABagBecomesAnEpisodePosedByItsTransformsOnceOnly) {
  auto dry = Ctl({"--json", "import-bag", bag_, "--dry-run"});
  ASSERT_EQ(dry.exit_code, 0) << dry.err << dry.out;
  const json d = Parse(dry);
  EXPECT_EQ(d["topics"].size(), 6u);
  EXPECT_EQ(d["frames"], 40);
  const int keyframes = d["observations"];
  EXPECT_GE(keyframes, 4);
  EXPECT_EQ(client_->ListEpisodes({})->episodes.size(), 0u) << "a dry run stores nothing";

  auto imported = Ctl(
      {"--json", "import-bag", bag_, "--environment", "lab", "--robot", "tb4", "--no-progress"});
  ASSERT_EQ(imported.exit_code, 0) << imported.err << imported.out;
  const json j = Parse(imported);
  EXPECT_EQ(j["episode_id"], "tb4-recording");
  EXPECT_EQ(j["stored"], keyframes);
  auto episode = client_->GetEpisode("tb4-recording");
  ASSERT_TRUE(episode.ok()) << episode.status().ToString();
  EXPECT_EQ(episode->robot_id, "tb4");
  EXPECT_EQ(episode->environment_id, "lab");
  EXPECT_TRUE(episode->ended());
  EXPECT_EQ(episode->observation_count, static_cast<uint32_t>(keyframes));
  for (uint32_t step = 0; step < static_cast<uint32_t>(keyframes); ++step) {
    auto stored = client_->GetObservation("tb4-recording", step, true);
    ASSERT_TRUE(stored.ok()) << stored.status().ToString();
    const Observation& o = stored->observation;
    const double x = 0.5 * static_cast<double>(o.stamp_ns - kRecordingStart) * 1e-9 + 0.1;
    EXPECT_NEAR(o.pose.position.x(), x, 1e-6) << "step " << step;
    EXPECT_NEAR(o.pose.position.z(), 1.0, 1e-6);
    EXPECT_EQ(o.intrinsics, (Intrinsics{64, 48, 50, 50, 32, 24}));
    auto depth = DecodeDepth(o.depth, 64, 48);
    ASSERT_TRUE(depth.ok()) << depth.status().ToString();
    EXPECT_FLOAT_EQ(depth->at<float>(10, 10), 0x0808 / 1000.0f);
  }

  auto again = Ctl({"--json", "import-bag", bag_, "--environment", "lab", "--robot", "tb4"});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(Parse(again)["stored"], 0);
  EXPECT_EQ(Parse(again)["duplicates"], keyframes);
}

TEST_F(ImportBagTest, BadSettingsAreRefusedBeforeAnythingIsStored) {
  EXPECT_EQ(Ctl({"import-bag", bag_}).exit_code, 5) << "no environment";
  const std::string config = tmp_.file("robot.yaml");
  std::ofstream(config) << "environment_id: lab\ntopics:\n  colour: /camera/color/image_raw\n"
                           "  colur: typo\n";
  auto typo = Ctl({"import-bag", bag_, "--config", config});
  EXPECT_EQ(typo.exit_code, 5);
  EXPECT_NE(typo.err.find("unknown key 'topics.colur'"), std::string::npos) << typo.err;
  auto missing = Ctl({"import-bag", bag_, "--environment", "lab", "--colour-topic", "/rgb"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("no topic /rgb"), std::string::npos) << missing.err;
  EXPECT_EQ(Ctl({"import-bag", tmp_.file("none.db3"), "--environment", "lab"}).exit_code, 4);
  EXPECT_EQ(client_->ListEpisodes({})->episodes.size(), 0u);
}

TEST_F(ImportBagTest, AnMcapBagCutShortByACrashImportsWhatItHoldsAndSaysWhere) {
  const std::string whole = tmp_.file("whole.mcap");
  WriteRecordingMcap(whole,
                     {.compression = bridge::mcap::Compression::kLz4, .chunk_bytes = 16u << 10});
  // The recorder was killed writing the middle chunk: no summary, that chunk cut off.
  std::vector<uint64_t> chunks;
  for (const auto& [op, at] : McapRecords(ReadBytes(whole))) {
    if (op == static_cast<uint8_t>(bridge::mcap::Op::kChunk)) chunks.push_back(at);
  }
  ASSERT_GE(chunks.size(), 4u);
  std::filesystem::copy_file(whole, tmp_.file("crashed.mcap"));
  const std::string crashed = tmp_.file("crashed.mcap");
  std::filesystem::resize_file(crashed, chunks[chunks.size() / 2] + 100);
  auto all = Parse(Ctl({"--json", "import-bag", whole, "--dry-run"}));
  auto imported = Ctl(
      {"--json", "import-bag", crashed, "--environment", "lab", "--robot", "tb4", "--no-progress"});
  ASSERT_EQ(imported.exit_code, 0) << imported.err << imported.out;
  const json j = Parse(imported);
  EXPECT_GT(j["stored"], 0);
  EXPECT_LT(j["stored"], all["observations"]);
  EXPECT_NE(j["cut_short"].get<std::string>().find("never finished"), std::string::npos) << j;
  EXPECT_EQ(all["cut_short"], "");
  EXPECT_EQ(client_->GetEpisode("tb4-crashed")->observation_count,
            static_cast<uint32_t>(j["stored"]));
}

}  // namespace
}  // namespace bag_import_test
}  // namespace himm::testing
