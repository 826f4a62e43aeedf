#include "himm/server/object_tracker.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "himm/common/text.h"
#include "himm/server/embedders.h"
#include "synthetic_room.h"

namespace himm::server {
namespace object_tracker_test {
namespace {

using himm::testing::RenderRoom;
using himm::testing::RoomObject;
using himm::testing::RoomObjects;
using himm::testing::RoomView;

const Intrinsics kCamera = PinholeIntrinsics(160, 120, 90);
constexpr int64_t kSecond = 1000000000;
constexpr int64_t kT0 = 1765600000 * kSecond;

// The region a perfect detector reports for object `index` of `objects` in `view`: its mask's
// bounding box, the 3D box measured from the depth as himmd does at ingest.
std::optional<StoredRegion> Detect(const RoomView& view, size_t index, const Pose& pose,
                                   const std::string& label, int64_t region_id) {
  const cv::Mat& mask = view.masks[index];
  if (cv::countNonZero(mask) < 30) return std::nullopt;
  const cv::Rect r = cv::boundingRect(mask);
  auto box = RegionBox3D(view.depth, kCamera, pose,
                         {static_cast<float>(r.x), static_cast<float>(r.y),
                          static_cast<float>(r.width), static_cast<float>(r.height)},
                         mask);
  if (!box) return std::nullopt;
  StoredRegion region;
  region.region_id = region_id;
  region.label = label;
  region.box = *box;
  return region;
}

// A stored view and its depth, as the map builder hands them to the tracker.
struct TestView {
  MapInput in;
  cv::Mat depth;
};

// A view of the room furnished with `objects` from `pose` at `stamp_ns`; the detector reports
// the objects named in `detect` (by index into `objects`) under `labels`.
TestView View(const std::vector<RoomObject>& objects, const Pose& pose, int64_t stamp_ns,
              const std::vector<std::pair<size_t, std::string>>& detect, int64_t id) {
  const RoomView rendered = RenderRoom(pose, kCamera, objects);
  TestView v;
  v.in.observation_id = id;
  v.in.environment_id = "room";
  v.in.stamp_ns = stamp_ns;
  v.in.pose = pose;
  v.in.intrinsics = kCamera;
  v.depth = rendered.depth;
  for (const auto& [index, label] : detect) {
    if (auto r = Detect(rendered, index, pose, label, id * 10 + static_cast<int64_t>(index))) {
      v.in.regions.push_back(*r);
    }
  }
  return v;
}

ViewOutcome Observe(const TestView& v, std::vector<ObjectInstance>& objects,
                    const ObjectOptions& o) {
  return ObserveView(v.in, v.depth, objects, o);
}

// The room's sofa (index 1) seen from the middle of the room, looking west.
const Pose kFacingSofa = LevelCamera({3.0, 1.7, 1.2}, M_PI);

TEST(ObjectTrackerTest, TheSameSofaSeenInTwoEpisodesIsOneInstanceWithTwoSightings) {
  std::vector<ObjectInstance> objects;
  const ObjectOptions o;
  auto first = Observe(View(RoomObjects(), kFacingSofa, kT0, {{1, "sofa"}}, 1), objects, o);
  ASSERT_EQ(first.sightings.size(), 1u);
  EXPECT_TRUE(first.sightings[0].created);
  // Another robot, another day, from a little to the side.
  const Pose aside = LevelCamera({3.2, 2.3, 1.2}, M_PI + 0.2);
  auto second =
      Observe(View(RoomObjects(), aside, kT0 + 86400 * kSecond, {{1, "sofa"}}, 2), objects, o);
  ASSERT_EQ(second.sightings.size(), 1u);
  EXPECT_FALSE(second.sightings[0].created);
  ASSERT_EQ(objects.size(), 1u);
  EXPECT_EQ(objects[0].label, "sofa");
  EXPECT_EQ(objects[0].sightings, 2u);
  EXPECT_EQ(objects[0].first_seen_ns, kT0);
  EXPECT_EQ(objects[0].last_seen_ns, kT0 + 86400 * kSecond);
  // Its box is the sofa's (0..0.9 x 0.8..2.6), measured from the depth.
  EXPECT_NEAR(objects[0].box.max.x(), 0.9, 0.15);
  EXPECT_LT(objects[0].box.min.y(), 1.3);
  EXPECT_GT(objects[0].box.max.y(), 2.1);
  EXPECT_TRUE(second.absent.empty());
}

TEST(ObjectTrackerTest, AViewShowingTheOldPlaceEmptyIsAnAbsenceAndASightingThereBringsItBack) {
  std::vector<ObjectInstance> objects;
  const ObjectOptions o;
  Observe(View(RoomObjects(), kFacingSofa, kT0, {{1, "sofa"}}, 1), objects, o);
  ASSERT_EQ(objects.size(), 1u);
  EXPECT_EQ(Assess(objects[0], kT0 + kSecond, o).state, ObjectState::kPresent);

  // The sofa moved to the south wall between the episodes: the next view of the west wall
  // shows the wall where it stood.
  std::vector<RoomObject> moved = RoomObjects();
  moved[1].min = {2.0, 0.0, 0.0};
  moved[1].max = {3.8, 0.9, 0.8};
  const int64_t t1 = kT0 + 3600 * kSecond;
  auto away = Observe(View(moved, kFacingSofa, t1, {}, 2), objects, o);
  ASSERT_EQ(away.absent.size(), 1u);
  EXPECT_EQ(away.absent[0], 0u);
  const ObjectAssessment gone = Assess(objects[0], t1 + kSecond, o);
  EXPECT_EQ(gone.state, ObjectState::kAbsent);
  EXPECT_EQ(gone.since_ns, t1);
  EXPECT_GT(gone.confidence, 0.5);

  // Seen at its new place it is another instance (nothing says it is the same sofa); the old
  // one stays absent.
  const Pose facing_south = LevelCamera({2.9, 2.8, 1.2}, -M_PI / 2);
  auto there = Observe(View(moved, facing_south, t1 + 60 * kSecond, {{1, "sofa"}}, 3), objects, o);
  ASSERT_EQ(there.sightings.size(), 1u);
  EXPECT_TRUE(there.sightings[0].created);
  EXPECT_EQ(Assess(objects[0], t1 + 120 * kSecond, o).state, ObjectState::kAbsent);

  // Moved back, and seen where it was: present again, its absences forgotten.
  const int64_t t2 = t1 + 7200 * kSecond;
  auto back = Observe(View(RoomObjects(), kFacingSofa, t2, {{1, "sofa"}}, 4), objects, o);
  ASSERT_EQ(back.sightings.size(), 1u);
  EXPECT_EQ(back.sightings[0].instance, 0u);
  EXPECT_FALSE(back.sightings[0].created);
  EXPECT_EQ(objects[0].absences, 0u);
  EXPECT_EQ(Assess(objects[0], t2 + kSecond, o).state, ObjectState::kPresent);
}

TEST(ObjectTrackerTest, APlaceOutOfViewOutOfRangeOrBehindSomethingIsNotJudgedAbsent) {
  std::vector<ObjectInstance> objects;
  const ObjectOptions o;
  Observe(View(RoomObjects(), kFacingSofa, kT0, {{1, "sofa"}}, 1), objects, o);
  ASSERT_EQ(objects.size(), 1u);
  std::vector<RoomObject> gone = {RoomObjects()[0]};  // the sofa is not there any more
  // Looking east: the sofa's place is behind the camera.
  EXPECT_TRUE(Observe(View(gone, LevelCamera({3, 1.7, 1.2}, 0), kT0 + kSecond, {}, 2), objects, o)
                  .absent.empty());
  // From the east wall, 5 m away: beyond absence_range_m (4 m).
  EXPECT_TRUE(
      Observe(View(gone, LevelCamera({5.6, 1.7, 1.2}, M_PI), kT0 + 2 * kSecond, {}, 3), objects, o)
          .absent.empty());
  // A cabinet stands between the camera and where the sofa was.
  std::vector<RoomObject> blocked = gone;
  blocked.push_back({{1.8, 1.0, 0.0}, {2.2, 2.4, 1.6}, {90, 90, 90}, "cabinet"});
  EXPECT_TRUE(
      Observe(View(blocked, kFacingSofa, kT0 + 3 * kSecond, {}, 4), objects, o).absent.empty());
  // Without depth nothing can be judged.
  TestView blind = View(gone, kFacingSofa, kT0 + 4 * kSecond, {}, 5);
  blind.depth.release();
  EXPECT_TRUE(Observe(blind, objects, o).absent.empty());
  EXPECT_EQ(objects[0].absences, 0u);
  EXPECT_EQ(Assess(objects[0], kT0 + 5 * kSecond, o).state, ObjectState::kPresent);
}

TEST(ObjectTrackerTest, AnotherObjectDetectedWhereItStoodIsAnAbsenceAMissedDetectionIsNot) {
  std::vector<ObjectInstance> objects;
  const ObjectOptions o;
  Observe(View(RoomObjects(), kFacingSofa, kT0, {{1, "sofa"}}, 1), objects, o);
  ASSERT_EQ(objects.size(), 1u);
  // A cabinet now stands where the sofa stood: the depth reads at the sofa's box.
  std::vector<RoomObject> taken = {RoomObjects()[0]};
  taken.push_back({objects[0].box.min - Eigen::Vector3d(0.05, 0, 0),
                   objects[0].box.max + Eigen::Vector3d(0.05, 0, 0.4),
                   {90, 90, 90},
                   "cabinet"});
  // Undetected, it may be the sofa the detector missed: no verdict.
  EXPECT_TRUE(Observe(View(taken, kFacingSofa, kT0 + kSecond, {}, 2), objects, o).absent.empty());
  // Detected as a cabinet, it took the sofa's place.
  auto seen = Observe(View(taken, kFacingSofa, kT0 + 2 * kSecond, {{1, "cabinet"}}, 3), objects, o);
  ASSERT_EQ(seen.absent.size(), 1u);
  EXPECT_EQ(seen.absent[0], 0u);
  // A place classifier's room label over the whole view is no object.
  TestView room = View(RoomObjects(), kFacingSofa, kT0 + 3 * kSecond, {{1, "living room"}}, 4);
  EXPECT_TRUE(Observe(room, objects, o).sightings.empty());
  EXPECT_EQ(objects.size(), 2u) << "the sofa and the cabinet";
}

// A false detection leaves its place as it was: near views that show the place and detect
// nothing there are misses, which lower the confidence until memory no longer trusts a
// one-off; a sighting restores it. Far views and views without depth are no misses.
TEST(ObjectTrackerTest, ANearViewThatShowsThePlaceAndDetectsNothingIsAMiss) {
  std::vector<ObjectInstance> objects;
  ObjectOptions o;
  const Pose near = LevelCamera({2.0, 1.7, 0.8}, M_PI);  // 1.5 m from the sofa's box
  Observe(View(RoomObjects(), near, kT0, {{1, "sofa"}}, 1), objects, o);
  ASSERT_EQ(objects.size(), 1u);
  // From 2.5 m (beyond miss_range_m) the undetected sofa is no verdict.
  auto far = Observe(View(RoomObjects(), kFacingSofa, kT0 + kSecond, {}, 2), objects, o);
  EXPECT_TRUE(far.missed.empty());
  EXPECT_TRUE(far.absent.empty());
  TestView blind = View(RoomObjects(), near, kT0 + 2 * kSecond, {}, 3);
  blind.depth.release();
  EXPECT_TRUE(Observe(blind, objects, o).missed.empty());
  EXPECT_EQ(objects[0].misses, 0u);

  auto first = Observe(View(RoomObjects(), near, kT0 + 3 * kSecond, {}, 4), objects, o);
  ASSERT_EQ(first.missed, std::vector<size_t>{0});
  EXPECT_TRUE(first.absent.empty()) << "the depth reads at the box: nothing says it left";
  EXPECT_EQ(objects[0].misses, 1u);
  EXPECT_EQ(objects[0].last_missed_ns, kT0 + 3 * kSecond);
  ObjectAssessment a = Assess(objects[0], kT0, o);  // no decay: the misses alone
  EXPECT_EQ(a.state, ObjectState::kPresent);
  EXPECT_NEAR(a.confidence, 0.5, 1e-9);
  EXPECT_FALSE(MissedMoreThanSeen(objects[0]));

  Observe(View(RoomObjects(), near, kT0 + 4 * kSecond, {}, 5), objects, o);
  EXPECT_EQ(objects[0].misses, 2u);
  a = Assess(objects[0], kT0, o);
  EXPECT_EQ(a.state, ObjectState::kUncertain);
  EXPECT_NEAR(a.confidence, 1.0 / 3, 1e-9);
  EXPECT_TRUE(MissedMoreThanSeen(objects[0]));

  // Seen again: present, its misses forgotten.
  Observe(View(RoomObjects(), near, kT0 + 5 * kSecond, {{1, "sofa"}}, 6), objects, o);
  EXPECT_EQ(objects[0].misses, 0u);
  EXPECT_FALSE(MissedMoreThanSeen(objects[0]));
  EXPECT_EQ(Assess(objects[0], kT0 + 5 * kSecond, o).state, ObjectState::kPresent);
  // Gone, the place reads empty: an absence, not a miss.
  std::vector<RoomObject> gone = {RoomObjects()[0]};
  auto left = Observe(View(gone, near, kT0 + 6 * kSecond, {}, 7), objects, o);
  EXPECT_EQ(left.absent, std::vector<size_t>{0});
  EXPECT_TRUE(left.missed.empty());
  // miss_range_m 0: misses are no evidence.
  o.miss_range_m = 0;
  std::vector<ObjectInstance> other;
  Observe(View(RoomObjects(), near, kT0, {{1, "sofa"}}, 8), other, o);
  EXPECT_TRUE(Observe(View(RoomObjects(), near, kT0 + kSecond, {}, 9), other, o).missed.empty());
}

// A region of the instance's own kind near its place, taken for another instance, says the
// detector saw that kind there: no miss.
TEST(ObjectTrackerTest, AnotherInstanceOfItsKindDetectedThereIsNoMiss) {
  std::vector<ObjectInstance> objects;
  ObjectOptions o;
  o.attribute_mismatch_cost = -1;  // colours trusted: a blue sofa is not the red one
  const Pose near = LevelCamera({2.0, 1.7, 0.8}, M_PI);
  Observe(View(RoomObjects(), near, kT0, {{1, "red sofa"}}, 1), objects, o);
  auto blue = Observe(View(RoomObjects(), near, kT0 + kSecond, {{1, "blue sofa"}}, 2), objects, o);
  ASSERT_EQ(objects.size(), 2u);
  EXPECT_TRUE(blue.missed.empty());
  EXPECT_EQ(objects[0].misses, 0u);
}

TEST(ObjectTrackerTest, AMisreadColourIsAVoteAndTheColourMostViewsReadIsTheInstances) {
  std::vector<ObjectInstance> objects;
  const ObjectOptions o;
  Observe(View(RoomObjects(), kFacingSofa, kT0, {{1, "Blue sofa"}}, 1), objects, o);
  ASSERT_EQ(objects.size(), 1u);
  EXPECT_EQ(objects[0].label, "sofa");
  EXPECT_EQ(objects[0].attributes, std::vector<std::string>{"blue"});
  // A red sofa where the blue one stood is the same sofa, its colour misread: one vote each,
  // and the tie keeps the earlier reading ...
  auto red =
      Observe(View(RoomObjects(), kFacingSofa, kT0 + kSecond, {{1, "red sofa"}}, 2), objects, o);
  ASSERT_EQ(red.sightings.size(), 1u);
  EXPECT_FALSE(red.sightings[0].created);
  ASSERT_EQ(objects.size(), 1u);
  EXPECT_EQ(objects[0].attributes, std::vector<std::string>{"blue"});
  // ... a sofa without a colour does not vote ...
  Observe(View(RoomObjects(), kFacingSofa, kT0 + 2 * kSecond, {{1, "sofa"}}, 3), objects, o);
  EXPECT_EQ(objects[0].attributes, std::vector<std::string>{"blue"});
  // ... and once most views read red, it is a red sofa.
  Observe(View(RoomObjects(), kFacingSofa, kT0 + 3 * kSecond, {{1, "red sofa"}}, 4), objects, o);
  ASSERT_EQ(objects.size(), 1u);
  EXPECT_EQ(objects[0].sightings, 4u);
  EXPECT_EQ(objects[0].attributes, std::vector<std::string>{"red"});
  EXPECT_EQ(objects[0].attribute_votes, (AttributeVotes{{{"blue"}, 1u}, {{"red"}, 2u}}));
  // The region embeddings, when both have one, must agree.
  TestView other = View(RoomObjects(), kFacingSofa, kT0 + 4 * kSecond, {{1, "sofa"}}, 5);
  objects[0].embedding = EmbedText("a red sofa");
  other.in.regions[0].embedding = EmbedText("a green armchair with a lamp");
  auto mismatched = Observe(other, objects, o);
  ASSERT_EQ(mismatched.sightings.size(), 1u);
  EXPECT_TRUE(mismatched.sightings[0].created);
}

TEST(ObjectTrackerTest, TwoColoursSideBySideStayTwoInstancesAndTrustedColoursNeverMatch) {
  // Two sofas by the west wall, 0.5 m apart: a blue and a red one, both seen in every view.
  std::vector<RoomObject> two = {RoomObjects()[1], RoomObjects()[1]};
  two[0].max.y() = 1.6;
  two[1].min.y() = 2.1;
  two[1].max.y() = 3.0;
  std::vector<ObjectInstance> objects;
  const ObjectOptions o;
  Observe(View(two, kFacingSofa, kT0, {{0, "blue sofa"}, {1, "red sofa"}}, 1), objects, o);
  ASSERT_EQ(objects.size(), 2u);
  Observe(View(two, kFacingSofa, kT0 + kSecond, {{0, "blue sofa"}, {1, "red sofa"}}, 2), objects,
          o);
  ASSERT_EQ(objects.size(), 2u);
  for (const ObjectInstance& i : objects) EXPECT_EQ(i.sightings, 2u) << JoinWords(i.attributes);
  EXPECT_EQ(objects[0].attributes, std::vector<std::string>{"blue"});
  EXPECT_EQ(objects[1].attributes, std::vector<std::string>{"red"});

  // A detector whose colours are to be trusted: a red sofa where the blue one stood is another.
  ObjectOptions trusted;
  trusted.attribute_mismatch_cost = -1;
  std::vector<ObjectInstance> strict;
  Observe(View(RoomObjects(), kFacingSofa, kT0, {{1, "blue sofa"}}, 1), strict, trusted);
  auto red = Observe(View(RoomObjects(), kFacingSofa, kT0 + kSecond, {{1, "red sofa"}}, 2), strict,
                     trusted);
  ASSERT_EQ(red.sightings.size(), 1u);
  EXPECT_TRUE(red.sightings[0].created);
}

// An instance of `label` with `attributes` at `centre`, seen `sightings` times from `first` to
// `last`.
ObjectInstance Seen(int64_t id, const std::string& label, std::vector<std::string> attributes,
                    Eigen::Vector3d centre, int64_t first, int64_t last, uint32_t sightings) {
  ObjectInstance i;
  i.id = id;
  i.label = label;
  i.attributes = std::move(attributes);
  i.box = {centre - Eigen::Vector3d::Constant(0.3), centre + Eigen::Vector3d::Constant(0.3)};
  i.first_seen_ns = first;
  i.last_seen_ns = last;
  i.sightings = sightings;
  return i;
}

TEST(ObjectTrackerTest, AnInstanceOfItsKindFirstSeenElsewhereAfterItIsTakenForItMoved) {
  const ObjectOptions o;
  const int64_t hour = 3600 * kSecond;
  const ObjectInstance sofa = Seen(1, "sofa", {"blue"}, {0.5, 1.7, 0.4}, kT0, kT0 + hour, 5);
  std::vector<ObjectInstance> kind = {sofa};
  const int64_t now = kT0 + 4 * hour;
  EXPECT_EQ(MovedTo(sofa, kind, now, o), nullptr) << "nothing else of its kind";
  // A blue sofa by the south wall, first seen after this one was last seen: it moved there.
  kind.push_back(Seen(2, "sofa", {"blue"}, {4.4, 0.5, 0.4}, kT0 + 2 * hour, kT0 + 3 * hour, 3));
  const ObjectInstance* to = MovedTo(sofa, kind, now, o);
  ASSERT_NE(to, nullptr);
  EXPECT_EQ(to->id, 2);
  // Of two, the one seen last.
  kind.push_back(Seen(3, "sofa", {}, {3.0, 3.5, 0.4}, kT0 + 2 * hour, kT0 + 3 * hour + 1, 2));
  ASSERT_NE(MovedTo(sofa, kind, now, o), nullptr);
  EXPECT_EQ(MovedTo(sofa, kind, now, o)->id, 3) << "no colour read agrees with any";
  kind.pop_back();

  // Not: one view (it may be a false detection), another colour, another category, where it
  // stood (a fragment of itself), seen before this one was last seen (two sofas), or seen
  // absent since.
  auto other = [&](auto change) {
    std::vector<ObjectInstance> k = {sofa, kind[1]};
    change(k[1]);
    return MovedTo(sofa, k, now, o);
  };
  EXPECT_EQ(other([](ObjectInstance& i) { i.sightings = 1; }), nullptr);
  EXPECT_EQ(other([](ObjectInstance& i) { i.attributes = {"red"}; }), nullptr);
  EXPECT_EQ(other([](ObjectInstance& i) { i.label = "armchair"; }), nullptr);
  EXPECT_EQ(other([&](ObjectInstance& i) { i.box = sofa.box; }), nullptr);
  EXPECT_EQ(other([&](ObjectInstance& i) { i.first_seen_ns = kT0 + hour / 2; }), nullptr);
  EXPECT_EQ(other([&](ObjectInstance& i) {
              i.last_absent_ns = kT0 + 3 * hour + 1;
              i.absences = 2;
            }),
            nullptr);
  ObjectOptions never = o;
  never.moved_min_sightings = 0;
  EXPECT_EQ(MovedTo(sofa, kind, now, never), nullptr);
}

TEST(ObjectTrackerTest, SplitLabelSeparatesColoursAndMaterialsFromTheCategory) {
  EXPECT_EQ(SplitLabel("Red Armchair"),
            (std::pair<std::string, std::vector<std::string>>{"armchair", {"red"}}));
  EXPECT_EQ(SplitLabel("wooden dining table"),
            (std::pair<std::string, std::vector<std::string>>{"dining table", {"wooden"}}));
  EXPECT_EQ(SplitLabel("white leather sofa"),
            (std::pair<std::string, std::vector<std::string>>{"sofa", {"leather", "white"}}));
  EXPECT_EQ(SplitLabel("orange"), (std::pair<std::string, std::vector<std::string>>{"orange", {}}));
  EXPECT_EQ(SplitLabel("  "), (std::pair<std::string, std::vector<std::string>>{"", {}}));
}

TEST(ObjectTrackerTest, ConfidenceInASightingHalvesEveryHalfLifeUntilItIsUncertain) {
  ObjectOptions o;
  o.confidence_half_life_s = 3600;
  ObjectInstance sofa;
  sofa.label = "sofa";
  sofa.last_seen_ns = kT0;
  sofa.sightings = 1;
  EXPECT_NEAR(Assess(sofa, kT0, o).confidence, 1.0, 1e-9);
  const ObjectAssessment hour = Assess(sofa, kT0 + 3600 * kSecond, o);
  EXPECT_NEAR(hour.confidence, 0.5, 1e-9);
  EXPECT_EQ(hour.state, ObjectState::kPresent);
  const ObjectAssessment later = Assess(sofa, kT0 + 3 * 3600 * kSecond, o);
  EXPECT_NEAR(later.confidence, 0.125, 1e-9);
  EXPECT_EQ(later.state, ObjectState::kUncertain);
  EXPECT_EQ(later.since_ns, kT0);
  // Two absences since are surer than one.
  sofa.last_absent_ns = kT0 + kSecond;
  sofa.absences = 1;
  const double one = Assess(sofa, kT0 + kSecond, o).confidence;
  sofa.absences = 2;
  EXPECT_GT(Assess(sofa, kT0 + kSecond, o).confidence, one);
  EXPECT_EQ(Assess(sofa, kT0 + kSecond, o).state, ObjectState::kAbsent);
  // Misses since the last sighting leave S / (S + M) of a present instance's confidence.
  ObjectInstance chair;
  chair.label = "armchair";
  chair.last_seen_ns = kT0;
  chair.sightings = 3;
  chair.misses = 1;
  chair.last_missed_ns = kT0 + kSecond;
  EXPECT_NEAR(Assess(chair, kT0, o).confidence, 0.75, 1e-9);
  EXPECT_FALSE(MissedMoreThanSeen(chair));
  chair.misses = 4;
  EXPECT_TRUE(MissedMoreThanSeen(chair));
}

}  // namespace
}  // namespace object_tracker_test
}  // namespace himm::server
