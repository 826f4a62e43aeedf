// Memory in a changing world, across processes over DDS: a sofa one robot saw is taken out of
// the room before the next robot looks at its place; the robot after that recalls the room
// and is told the sofa was seen absent since, is not sent to where it stood, and finds it
// present again once a robot sees it back. A sofa moved and seen at its new place by a robot
// that never looked at the old one is taken for the same sofa moved: recall sends the next
// robot to the new place. A sofa detected once and then missed in near views of its place
// is no longer trusted. And a description ("the red sofa") matches the instance with those
// attributes, not any sofa.

#include <gtest/gtest.h>

#include "../unit/test_util.h"
#include "harness.h"
#include "synthetic_room.h"

namespace himm::testing {
namespace changing_world_test {
namespace {

constexpr char kEnvironment[] = "flat";
const Intrinsics kCamera = PinholeIntrinsics(160, 120, 90);
// By the room's middle, facing the west wall and the sofa by it.
const Pose kFacingSofa = LevelCamera({3.0, 1.7, 1.2}, M_PI);

std::vector<RoomObject> Without(const std::string& label) {
  std::vector<RoomObject> out;
  for (const RoomObject& o : RoomObjects()) {
    if (o.label != label) out.push_back(o);
  }
  return out;
}

class ChangingWorldTest : public ServedTest {
 protected:
  // A robot's episode of a view from each of `poses` (one a second from `stamp`) in the room
  // furnished with `objects`, taken by the map builder (and so by the object tracker) before
  // this returns.
  void Visit(const std::string& id, int64_t stamp, const std::vector<RoomObject>& objects,
             const std::vector<Pose>& poses = {kFacingSofa}, bool detect = true) {
    Episode e = SampleEpisode(id, kEnvironment, "robot-" + id);
    e.start_ns = stamp;
    ASSERT_TRUE(client_->BeginEpisode(e).ok());
    for (size_t i = 0; i < poses.size(); ++i) {
      const int64_t at = stamp + static_cast<int64_t>(i) * 1000000000;
      Observation o =
          RoomObservation(id, static_cast<uint32_t>(i), at, poses[i], kCamera, objects, 30);
      if (!detect) o.regions.clear();  // the detector found nothing in this view
      auto stored = client_->Ingest(o);
      ASSERT_TRUE(stored.ok()) << stored.status().ToString();
    }
    ASSERT_TRUE(client_->GetMap(id).ok());
  }

  // Recall for a robot of episode `id` standing at kFacingSofa in the room as `objects`.
  Result<RecallResult> RecallSofa(const std::string& id, const std::vector<RoomObject>& objects) {
    RecallQuery q;
    q.environment_id = kEnvironment;
    q.episode_id = id;
    q.rgb = RoomObservation(id, 0, 0, kFacingSofa, kCamera, objects).rgb;
    q.pose = kFacingSofa;
    q.instruction = "Go to the sofa.";
    return client_->Recall(q);
  }

  // The goal query for the sofa in the flat.
  Result<GoalQueryResult> QuerySofa() {
    GoalQuery g;
    g.text = "the sofa";
    g.environment_id = kEnvironment;
    return client_->QueryRegions(g);
  }
};

TEST_F(ChangingWorldTest, ASofaTakenAwayIsRecalledAbsentIsNotDrivenToAndIsPresentOnceSeenBack) {
  const int64_t hour = 3600LL * 1000000000, now = SystemClock().NowNs();
  const int64_t first = now - 3 * hour, second = now - 2 * hour;
  Visit("first", first, RoomObjects());
  Visit("second", second, Without("sofa"));

  // The third robot, which sees the sofa's place empty too, recalls the room: the earlier
  // views verified, the first one's sofa distrusted with the reason, nothing to drive to.
  Visit("third", now - hour, Without("sofa"));
  auto r = RecallSofa("third", Without("sofa"));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  for (const Evidence& e : r->evidence) {
    EXPECT_NE(e.region.label, "sofa") << "evidence of the sofa that is gone: " << e.stale_reason;
  }
  ASSERT_FALSE(r->stale.empty()) << r->explore_reason;
  const Evidence& gone = r->stale.front();
  EXPECT_EQ(gone.region.episode_id, "first");
  EXPECT_NE(gone.stale_reason.find("seen absent 2 times"), std::string::npos) << gone.stale_reason;
  ASSERT_TRUE(gone.object.has_value());
  EXPECT_EQ(gone.object->state, ObjectState::kAbsent);
  EXPECT_FALSE(r->target.has_value()) << "sent to where the sofa stood";
  EXPECT_TRUE(r->explore) << r->explore_reason;
  EXPECT_NE(r->explore_reason.find("no longer there"), std::string::npos) << r->explore_reason;
  ASSERT_TRUE(r->target_object.has_value());
  EXPECT_EQ(r->target_object->state, ObjectState::kAbsent);
  EXPECT_EQ(r->target_object->instance.last_seen_ns, first) << "when it was last seen";
  EXPECT_EQ(r->target_object->instance.last_absent_ns, now - hour) << "seen absent since";

  // A robot still holding the old target (from a recall before the sofa went) is not sent
  // there by pruning either: it explores, and is told why.
  ASSERT_TRUE(gone.region.box_3d.has_value());
  PruneQuery p;
  p.episode_id = "third";
  p.instruction = "Go to the sofa.";
  p.explore = false;
  p.recalled_episode_id = "first";
  p.target = gone.region.box_3d->centre();
  auto pruned = client_->PruneFrontiers(p);
  ASSERT_TRUE(pruned.ok()) << pruned.status().ToString();
  EXPECT_FALSE(pruned->goal.has_value());
  EXPECT_NE(pruned->reason.find("was seen absent"), std::string::npos) << pruned->reason;

  // The goal query says the same.
  auto found = QuerySofa();
  ASSERT_TRUE(found.ok()) << found.status().ToString();
  for (const Evidence& e : found->evidence) EXPECT_NE(e.region.label, "sofa");
  ASSERT_FALSE(found->stale.empty());
  EXPECT_EQ(found->stale.front().object->instance.id, gone.object->instance.id);

  // The sofa is put back, and a fourth robot sees it: the same instance, present again, and
  // recall sends the next robot to it.
  Visit("fourth", now - hour / 2, RoomObjects());
  auto sofas = client_->ListObjects({kEnvironment, "sofa", std::nullopt});
  ASSERT_TRUE(sofas.ok()) << sofas.status().ToString();
  ASSERT_EQ(sofas->objects.size(), 1u);
  EXPECT_EQ(sofas->objects[0].instance.id, gone.object->instance.id);
  EXPECT_EQ(sofas->objects[0].state, ObjectState::kPresent);
  EXPECT_EQ(sofas->objects[0].instance.sightings, 2u);
  auto back = RecallSofa("fifth", RoomObjects());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(back->stale.empty()) << back->stale.front().stale_reason;
  ASSERT_TRUE(back->target.has_value()) << back->explore_reason;
  EXPECT_LT(back->target->x(), 1.2) << "by the west wall, where the sofa stands";
  EXPECT_FALSE(back->explore) << back->explore_reason;
  ASSERT_TRUE(back->target_object.has_value());
  EXPECT_EQ(back->target_object->state, ObjectState::kPresent);
}

// A sofa one robot detected once, which the next robot's near views show as it was without
// detecting it (a false detection leaves its place so): misses, and memory no longer trusts
// it once they outnumber its sightings.
TEST_F(ChangingWorldTest, ADetectionMissedInMoreNearViewsThanItWasSeenIsNoLongerTrusted) {
  const int64_t hour = 3600LL * 1000000000, now = SystemClock().NowNs();
  const Pose near = LevelCamera({2.0, 1.7, 0.8}, M_PI);
  Visit("first", now - 2 * hour, RoomObjects(), {near});
  Visit("second", now - hour, RoomObjects(), {near, near}, false);
  auto found = QuerySofa();
  ASSERT_TRUE(found.ok()) << found.status().ToString();
  for (const Evidence& e : found->evidence) EXPECT_NE(e.region.label, "sofa");
  ASSERT_FALSE(found->stale.empty());
  const Evidence& doubted = found->stale.front();
  EXPECT_EQ(doubted.region.episode_id, "first");
  EXPECT_NE(doubted.stale_reason.find("was not detected in 2 views of its place"),
            std::string::npos)
      << doubted.stale_reason;
  ASSERT_TRUE(doubted.object.has_value());
  EXPECT_EQ(doubted.object->state, ObjectState::kUncertain);
  EXPECT_EQ(doubted.object->instance.absences, 0u) << "the place was never seen empty";
}

TEST_F(ChangingWorldTest, ASofaSeenElsewhereByARobotThatNeverLookedAtItsOldPlaceIsFollowed) {
  const int64_t hour = 3600LL * 1000000000, now = SystemClock().NowNs();
  Visit("first", now - 3 * hour, RoomObjects(),
        {kFacingSofa, LevelCamera({3.0, 1.4, 1.2}, M_PI), LevelCamera({3.0, 2.0, 1.2}, M_PI)});
  // The sofa is carried to the south wall's east end; the second robot looks south from two
  // places, never west: nothing saw the old place empty.
  std::vector<RoomObject> moved = RoomObjects();
  moved[1].min = {3.4, 0.0, 0.0};
  moved[1].max = {5.2, 0.9, 0.8};
  Visit("second", now - 2 * hour, moved,
        {LevelCamera({4.0, 3.0, 1.2}, -M_PI / 2), LevelCamera({4.6, 3.0, 1.2}, -M_PI / 2)});
  auto sofas = client_->ListObjects({kEnvironment, "sofa", std::nullopt});
  ASSERT_TRUE(sofas.ok()) << sofas.status().ToString();
  ASSERT_EQ(sofas->objects.size(), 2u) << "where it stood and where it stands";
  for (const ObjectReport& o : sofas->objects) EXPECT_EQ(o.state, ObjectState::kPresent);

  // The third robot stands where the first did and recalls the first episode (three views of
  // the sofa to the second's two); its sofa is taken for the one seen since by the south
  // wall, and the robot is sent there.
  auto r = RecallSofa("third", RoomObjects());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->selected_episode_id, "first");
  ASSERT_TRUE(r->target.has_value()) << r->explore_reason;
  EXPECT_GT(r->target->x(), 3.0) << "by the south wall's east end";
  EXPECT_LT(r->target->y(), 1.2) << "by the south wall's east end";
  EXPECT_FALSE(r->explore) << r->explore_reason;
  ASSERT_FALSE(r->stale.empty());
  const Evidence& old = r->stale.front();
  EXPECT_EQ(old.region.episode_id, "first");
  EXPECT_NE(old.stale_reason.find("is taken for it moved"), std::string::npos) << old.stale_reason;
  ASSERT_TRUE(r->target_object.has_value());
  EXPECT_EQ(r->target_object->instance.first_seen_ns, now - 2 * hour);
  EXPECT_EQ(r->target_object->instance.sightings, 2u);
  bool followed = false;
  for (const Evidence& e : r->evidence) {
    followed |= e.tier == EvidenceTier::kTarget && e.region.episode_id == "second";
  }
  EXPECT_TRUE(followed) << "the new place's sighting is the evidence";

  // The goal query follows it too.
  GoalQuery g;
  g.text = "the sofa";
  g.environment_id = kEnvironment;
  auto found = client_->QueryRegions(g);
  ASSERT_TRUE(found.ok()) << found.status().ToString();
  ASSERT_FALSE(found->evidence.empty());
  EXPECT_EQ(found->evidence.front().region.episode_id, "second");
  ASSERT_FALSE(found->stale.empty());
  EXPECT_EQ(found->stale.front().region.episode_id, "first");
}

TEST_F(ChangingWorldTest, ADescriptionMatchesTheInstanceWithItsAttributesNotAnyOfItsKind) {
  std::vector<RoomObject> room = RoomObjects();
  for (RoomObject& o : room) {
    if (o.label == "sofa") o.label = "blue sofa";  // what a detector with colours reports
  }
  Visit("first", SystemClock().NowNs(), room);

  GoalQuery g;
  g.environment_id = kEnvironment;
  g.text = "the red sofa";
  auto red = client_->QueryRegions(g);
  ASSERT_TRUE(red.ok()) << red.status().ToString();
  for (const Evidence& e : red->evidence) {
    EXPECT_NE(e.tier == EvidenceTier::kTarget && e.region.label == "blue sofa", true)
        << "the blue sofa taken for the red one";
  }
  ASSERT_FALSE(red->stale.empty());
  EXPECT_NE(red->stale.front().stale_reason.find("a blue sofa, not the red one"), std::string::npos)
      << red->stale.front().stale_reason;

  g.text = "the blue sofa";
  auto blue = client_->QueryRegions(g);
  ASSERT_TRUE(blue.ok()) << blue.status().ToString();
  ASSERT_FALSE(blue->evidence.empty());
  const Evidence& e = blue->evidence.front();
  EXPECT_EQ(e.region.label, "blue sofa");
  ASSERT_TRUE(e.object.has_value());
  EXPECT_EQ(e.object->instance.attributes, std::vector<std::string>{"blue"});
  EXPECT_EQ(e.object->state, ObjectState::kPresent);
  EXPECT_TRUE(blue->stale.empty());
}

}  // namespace
}  // namespace changing_world_test
}  // namespace himm::testing
