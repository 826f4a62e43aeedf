// The built-in reasoner's decisions on fixtures whose answers are known.

#include "himm/server/reasoner.h"

#include <gtest/gtest.h>

#include "himm/common/occupancy_grid.h"
#include "synthetic_room.h"

namespace himm::server {
namespace reasoner_test {
namespace {

const Intrinsics kCamera = testing::PinholeIntrinsics(96, 72, 90);

View ViewAt(double x, double y) {
  View v;
  v.pose.position = {x, y, 1.2};
  return v;
}

// A map of the synthetic room seen from (x, y) turning full circle.
OccupancyMap LookAround(double x, double y) {
  OccupancyMap map;
  for (int s = 0; s < 8; ++s) {
    const Pose pose = testing::LevelCamera({x, y, 1.2}, 2 * M_PI * s / 8);
    EXPECT_TRUE(map.grid().Integrate(pose, kCamera, testing::RenderRoom(pose, kCamera).depth).ok());
  }
  return map;
}

Frontier FrontierAt(uint32_t id, double x, double y) {
  Frontier f;
  f.id = id;
  f.point = {x, y};
  f.centroid = f.point;
  f.cells = 10;
  return f;
}

Evidence Target(float similarity, bool with_box) {
  Evidence e;
  e.tier = EvidenceTier::kTarget;
  e.query = "fridge";
  e.similarity = similarity;
  e.region.label = "refrigerator";
  e.region.step = 4;
  if (with_box) e.region.box_3d = Box3D{{5.2, 3.2, 0}, {6, 4, 1.8}};
  return e;
}

TEST(BuiltinReasonerTest, APlaceIsTheSameWhenTheViewsLookAlikeAndTheCamerasStandClose) {
  auto r = MakeBuiltinReasoner({});
  EXPECT_TRUE(r->VerifyPlace(ViewAt(1, 1), ViewAt(2, 2), 0.9f)->same_place);
  // Alike but 4.2 m apart: another place with the same look.
  auto far = r->VerifyPlace(ViewAt(1, 1), ViewAt(4, 4), 0.95f);
  EXPECT_FALSE(far->same_place);
  EXPECT_NE(far->reason.find("4.24 m apart > 2.50 m"), std::string::npos) << far->reason;
  // Close but unlike: facing another way, seeing something else.
  EXPECT_FALSE(r->VerifyPlace(ViewAt(1, 1), ViewAt(1, 1.5), 0.6f)->same_place);
  // Without a current pose the images decide alone.
  View unknown = ViewAt(0, 0);
  unknown.pose_known = false;
  EXPECT_TRUE(r->VerifyPlace(unknown, ViewAt(9, 9), 0.9f)->same_place);
}

TEST(BuiltinReasonerTest, ExplorationStopsOnlyWhenMemoryShowsTheTargetWithABox) {
  BuiltinReasonerOptions options;
  options.explore_min_sightings = 2;
  auto r = MakeBuiltinReasoner(options);
  ExploreInput in;
  in.decomposition.target_object = "fridge";
  EXPECT_TRUE(r->DecideExplore(in)->explore) << "nothing recalled";
  in.recalled_episode_id = "ep-1";
  in.evidence = {Target(0.6f, true)};
  EXPECT_TRUE(r->DecideExplore(in)->explore) << "too weak a match";
  in.evidence = {Target(0.95f, false)};
  EXPECT_TRUE(r->DecideExplore(in)->explore) << "no 3D box to go to";
  Evidence relative = Target(1.0f, true);
  relative.tier = EvidenceTier::kRelativeObject;
  in.evidence = {relative};
  EXPECT_TRUE(r->DecideExplore(in)->explore) << "only a relative object";
  // An instance seen in one view (a false detection, as like as not) is not gone to.
  Evidence once = Target(0.95f, true);
  once.object = ObjectReport{};
  once.object->instance.sightings = 1;
  once.object->state = ObjectState::kPresent;
  in.evidence = {once};
  auto unsure = r->DecideExplore(in);
  EXPECT_TRUE(unsure->explore);
  EXPECT_NE(unsure->reason.find("seen in 1 view(s), fewer than 2"), std::string::npos)
      << unsure->reason;
  once.object->instance.sightings = 2;
  in.evidence = {once};
  EXPECT_FALSE(r->DecideExplore(in)->explore);
  once.object->instance.sightings = 1;
  in.evidence = {relative, once, Target(0.9f, true)};
  auto d = r->DecideExplore(in);
  EXPECT_FALSE(d->explore);
  EXPECT_NE(d->reason.find("step 4"), std::string::npos) << d->reason;
}

TEST(BuiltinReasonerTest, WhileExploringFrontiersIntoRecalledSpaceArePruned) {
  // The current episode saw only the west half of the room; the recalled one stood in the
  // east half and saw it whole there.
  const OccupancyMap recalled = LookAround(4.5, 2);
  FrontierInput in;
  in.explore = true;
  in.recalled = &recalled;
  in.frontiers = {FrontierAt(1, 4.5, 2.0), FrontierAt(2, 9.0, 2.0)};  // inside, far outside
  auto r = MakeBuiltinReasoner({});
  auto c = r->ChooseFrontiers(in);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->keep, std::vector<uint32_t>{2});
  EXPECT_NE(c->reason.find("frontier 1"), std::string::npos) << c->reason;
  // All of them lead into recalled space: keep all rather than strand the robot.
  in.frontiers = {FrontierAt(1, 4.5, 2.0)};
  EXPECT_EQ(r->ChooseFrontiers(in)->keep, std::vector<uint32_t>{1});
  // No recalled map: every frontier leads to unexplored space.
  in.recalled = nullptr;
  in.frontiers = {FrontierAt(1, 4.5, 2.0), FrontierAt(2, 9.0, 2.0)};
  EXPECT_EQ(r->ChooseFrontiers(in)->keep, (std::vector<uint32_t>{1, 2}));
}

TEST(BuiltinReasonerTest, WithTheTargetRecalledTheDistanceRuleDecides) {
  FrontierInput in;
  in.explore = false;
  Pose seen;
  seen.position = {5, 3, 1.2};
  in.recalled_poses = {seen};
  in.frontiers = {FrontierAt(1, 5.5, 3.0), FrontierAt(2, 1.0, 1.0), FrontierAt(3, 6.4, 3.0)};
  EXPECT_NEAR(DistanceToPoses({5.5, 3.0}, in.recalled_poses), 0.5, 1e-9);
  BuiltinReasonerOptions beyond;  // as the paper writes it: d(f, T^r) > d_min
  beyond.d_min = 1.5;
  EXPECT_EQ(MakeBuiltinReasoner(beyond)->ChooseFrontiers(in)->keep, std::vector<uint32_t>{2});
  BuiltinReasonerOptions within = beyond;
  within.frontier_rule = "within";
  EXPECT_EQ(MakeBuiltinReasoner(within)->ChooseFrontiers(in)->keep, (std::vector<uint32_t>{1, 3}));
  in.recalled_poses.clear();  // nothing to be near: every frontier is beyond
  EXPECT_EQ(MakeBuiltinReasoner(beyond)->ChooseFrontiers(in)->keep,
            (std::vector<uint32_t>{1, 2, 3}));
}

TEST(BuiltinReasonerTest, DecomposesWithTheBuiltInParser) {
  auto d = MakeBuiltinReasoner({})->Decompose("Where is the red mug on the kitchen table?");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->target_object, "mug");
  EXPECT_EQ(d->attributes, std::vector<std::string>{"red"});
}

}  // namespace
}  // namespace reasoner_test
}  // namespace himm::server
