// Regions for a robot without a detector, against a real himmd and a local server speaking the
// OpenAI chat-completions protocol (fake_chat.h): with regions.propose remote, an observation
// ingested without regions is answered at once, and the regions the "model" proposes for its
// image follow, marked as himmd's, boxed in 3D from the depth and found by the goal query;
// an answer with a box outside the image stores nothing and says why; a robot cannot pass its
// own regions off as himmd's.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <thread>

#include "../unit/test_util.h"
#include "fake_chat.h"
#include "harness.h"
#include "synthetic_room.h"

namespace himm::testing {
namespace region_proposal_test {
namespace {

using nlohmann::json;

const Intrinsics kCamera = PinholeIntrinsics(160, 120, 90);
// By the room's middle, facing the west wall and the sofa by it.
const Pose kFacingSofa = LevelCamera({3.0, 1.7, 1.2}, M_PI);

class RegionProposalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dds_ = IsolatedDds();
    server_ = std::make_unique<Himmd>(
        tmp_.file("himm.db"), dds_,
        std::vector<std::string>{"--set", "regions.propose=remote", "--set",
                                 "reasoner.base_url=" + chat_.base_url(), "--set",
                                 "reasoner.model=qwen-vl", "--set", "reasoner.max_attempts=2"});
    server_->Start();
    client_ = ConnectClient(dds_);
    ASSERT_TRUE(client_);
    Episode e = SampleEpisode("ep", "flat", "robot-1");
    ASSERT_TRUE(client_->BeginEpisode(e).ok());
  }

  // The room's view from kFacingSofa, as a robot without a detector sends it; the regions a
  // perfect detector would have found go to `truth`.
  Observation ViewWithoutRegions(uint32_t step, std::vector<Region>* truth) {
    Observation o =
        RoomObservation("ep", step, SystemClock().NowNs(), kFacingSofa, kCamera, RoomObjects(), 30);
    if (truth != nullptr) *truth = o.regions;
    o.regions.clear();
    return o;
  }

  // The stored regions of step `step` once there are some (or after 20 s).
  std::vector<Region> WaitForRegions(uint32_t step) {
    for (int i = 0; i < 200; ++i) {
      auto stored = client_->GetObservation("ep", step, false);
      if (stored.ok() && !stored->observation.regions.empty()) return stored->observation.regions;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return {};
  }

  static std::string Answer(const std::vector<Region>& regions) {
    json list = json::array();
    for (const Region& r : regions) {
      list.push_back({{"label", r.label},
                      {"confidence", 80},
                      {"box",
                       {{"x", static_cast<int>(r.box.x)},
                        {"y", static_cast<int>(r.box.y)},
                        {"width", static_cast<int>(r.box.width)},
                        {"height", static_cast<int>(r.box.height)}}}});
    }
    return json{{"regions", list}}.dump();
  }

  FakeChat chat_;
  TempDir tmp_;
  wire::DdsOptions dds_;
  std::unique_ptr<Himmd> server_;
  std::unique_ptr<client::Client> client_;
};

TEST_F(RegionProposalTest, AnObservationWithoutRegionsGetsTheModelsMarkedAsHimmds) {
  std::vector<Region> truth;
  Observation o = ViewWithoutRegions(0, &truth);
  ASSERT_FALSE(truth.empty());
  chat_.Answer("propose_regions", {Answer(truth)});
  ASSERT_TRUE(client_->Ingest(o).ok());

  const std::vector<Region> stored = WaitForRegions(0);
  ASSERT_EQ(stored.size(), truth.size()) << TailLines(server_->Log(), 30);
  for (size_t i = 0; i < stored.size(); ++i) {
    EXPECT_EQ(stored[i].source, "himmd:qwen-vl");
    EXPECT_EQ(stored[i].label, truth[i].label);
    EXPECT_FLOAT_EQ(stored[i].score, 0.8f);
    EXPECT_FLOAT_EQ(stored[i].box.x, std::floor(truth[i].box.x));
    EXPECT_TRUE(stored[i].box_3d.has_value()) << "boxed from the depth";
  }
  // The request held the observation's image, under the strict schema.
  const auto seen = chat_.seen();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].model, "qwen-vl");
  EXPECT_EQ(seen[0].images, 1);
  EXPECT_EQ(seen[0].decodable_images, 1);
  EXPECT_TRUE(seen[0].strict);
  EXPECT_NE(seen[0].text.find("160 x 120"), std::string::npos) << seen[0].text;

  // Recall by object finds the proposed sofa.
  GoalQuery g;
  g.text = "the sofa";
  g.environment_id = "flat";
  bool found = false;
  for (int i = 0; i < 100 && !found; ++i) {
    auto r = client_->QueryRegions(g);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    for (const Evidence& e : r->evidence) {
      found = found || (e.region.label == "sofa" && e.region.episode_id == "ep");
    }
    if (!found) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(found) << "the goal query finds the proposed sofa";
  EXPECT_NE(server_->Log().find("event=regions_proposed episode=ep step=0"), std::string::npos);
}

TEST_F(RegionProposalTest, AnAnswerWithABoxOutsideTheImageStoresNothingAndSaysWhy) {
  chat_.Answer("propose_regions", {R"({"regions": [{"label": "sofa", "confidence": 90,
                    "box": {"x": 150, "y": 10, "width": 40, "height": 20}}]})"});
  ASSERT_TRUE(client_->Ingest(ViewWithoutRegions(0, nullptr)).ok());
  for (int i = 0; i < 200 && server_->Log().find("event=regions_not_proposed") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const std::string log = server_->Log();
  EXPECT_NE(log.find("event=regions_not_proposed episode=ep step=0"), std::string::npos) << log;
  EXPECT_NE(log.find("is not inside the 160x120 image"), std::string::npos) << log;
  EXPECT_EQ(chat_.seen().size(), 2u) << "asked again once (max_attempts 2)";
  auto stored = client_->GetObservation("ep", 0, false);
  ASSERT_TRUE(stored.ok());
  EXPECT_TRUE(stored->observation.regions.empty());
  auto status = client_->ServerStatus();
  ASSERT_TRUE(status.ok());
  bool listed = false;
  for (const auto& q : status->queues) listed = listed || q.name == "region_proposals";
  EXPECT_TRUE(listed) << "the proposals' queue is in the server status";
}

TEST_F(RegionProposalTest, ARobotCannotMarkItsOwnRegionsAsHimmds) {
  Observation o =
      RoomObservation("ep", 0, SystemClock().NowNs(), kFacingSofa, kCamera, RoomObjects(), 30);
  ASSERT_FALSE(o.regions.empty());
  o.regions[0].source = "himmd:qwen-vl";
  auto r = client_->Ingest(o);
  ASSERT_EQ(r.status().code(), Code::kInvalidArgument);
  EXPECT_NE(r.status().message().find("regions[0].source"), std::string::npos)
      << r.status().message();
  o.regions[0].source.clear();
  EXPECT_TRUE(client_->Ingest(o).ok()) << "its regions are its own: nothing is proposed";
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_TRUE(chat_.seen().empty());
}

}  // namespace
}  // namespace region_proposal_test
}  // namespace himm::testing
