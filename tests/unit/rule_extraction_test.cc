// The built-in extractor's frontier rules name what another house shares: the kind of room
// the ground truth went into, and the room and objects the target stood with.

#include <gtest/gtest.h>

#include <algorithm>

#include "himm/server/decomposition.h"
#include "himm/server/semantic_memory.h"

namespace himm::server {
namespace rule_extraction_test {
namespace {

Region Seen(const std::string& label, const Eigen::Vector2d& at) {
  Region r;
  r.label = label;
  r.score = 0.8f;
  r.box = {10, 10, 40, 40};
  const Eigen::Vector3d c(at.x(), at.y(), 0.4);
  r.box_3d = Box3D{c - Eigen::Vector3d::Constant(0.3), c + Eigen::Vector3d::Constant(0.3)};
  return r;
}

Region Area(const std::string& room) {
  Region r;
  r.label = room;
  r.score = 0.8f;
  r.box = {0, 0, 160, 120};
  return r;
}

StoredObservation View(uint32_t step, const Eigen::Vector2d& at, std::vector<Region> regions) {
  StoredObservation s;
  s.observation.step = step;
  s.observation.pose.position = {at.x(), at.y(), 1.2};
  s.observation.regions = std::move(regions);
  return s;
}

// "Find the red stove": the robot started in a bedroom by a bookshelf, crossed a corridor
// and found the stove in the kitchen, by the sink; a false stove detection in the bedroom
// stood beside the bed.
ExtractionInput StoveEpisode() {
  ExtractionInput in;
  in.episode.instruction = "Find the red stove.";
  in.episode.ground_truth_trajectory = {{0, 0, 1.2}, {3, 0, 1.2}, {6, 0, 1.2}, {6, 3, 1.2}};
  in.decomposition = DecomposeInstruction(in.episode.instruction);
  in.steps = {
      View(0, {0, 0}, {Area("bedroom"), Seen("bookshelf", {-0.8, 0.5}), Seen("bed", {0.5, -1})}),
      View(1, {0.2, 0},
           {Area("bedroom"), Seen("bookshelf", {-0.8, 0.5}), Seen("red stove", {0.6, -0.9}),
            Seen("bed", {0.5, -1})}),
      View(2, {1.8, 0.9}, {Area("corridor")}),
      View(3, {3, 0.2}, {Area("corridor")}),
      View(4, {5.5, 2.0},
           {Area("kitchen"), Seen("red stove", {6.4, 3.2}), Seen("sink", {5.5, 3.6})}),
      View(5, {5.8, 2.2},
           {Area("kitchen"), Seen("stove", {6.3, 3.3}), Seen("sink", {5.6, 3.5}),
            Seen("plant", {7.5, 1.0})}),
  };
  in.h.assign(in.steps.size(), 0.0);
  in.deviations.deviations = {2};  // left the ground truth toward y = 0.9, on the corridor
  return in;
}

std::vector<std::string> FrontierSuggestions(const std::vector<RuleDraft>& rules) {
  std::vector<std::string> out;
  for (const RuleDraft& r : rules) {
    if (r.key != "select_frontier") continue;
    EXPECT_EQ(r.when, "looking for the stove, with frontiers leading different ways")
        << "the target's category alone, so other houses' episodes merge";
    out.push_back(r.then);
  }
  return out;
}

bool Has(const std::vector<std::string>& texts, const std::string& part) {
  return std::any_of(texts.begin(), texts.end(),
                     [&](const std::string& t) { return t.find(part) != std::string::npos; });
}

TEST(RuleExtractionTest, FrontierRulesNameRoomsAndTheTargetsCompanyNotThePathsFurniture) {
  const std::vector<std::string> s = FrontierSuggestions(BuiltinExtractRules(StoveEpisode()));
  EXPECT_TRUE(Has(s, "into the corridor: a successful path went into one next")) << s.size();
  EXPECT_TRUE(Has(s, "into the kitchen: the stove stood in one"));
  EXPECT_TRUE(Has(s, "toward the sink: the stove stood beside one"));
  // The bookshelf by the start, the bed beside a false stove far from where the ground truth
  // ended, and the plant seen once near the stove are no landmarks.
  EXPECT_FALSE(Has(s, "bookshelf"));
  EXPECT_FALSE(Has(s, "bed"));
  EXPECT_FALSE(Has(s, "plant"));
  EXPECT_FALSE(Has(s, "toward the stove"));
  EXPECT_EQ(s.size(), 3u);
}

TEST(RuleExtractionTest, NoTargetSeenWhereTheGroundTruthEndedNoCompanyRules) {
  ExtractionInput in = StoveEpisode();
  in.steps.resize(4);  // the kitchen views are gone
  in.deviations.deviations = {};
  EXPECT_TRUE(FrontierSuggestions(BuiltinExtractRules(in)).empty());
}

}  // namespace
}  // namespace rule_extraction_test
}  // namespace himm::server
