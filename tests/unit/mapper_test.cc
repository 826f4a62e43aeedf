#include "himm/server/mapper.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "himm/common/image_codec.h"
#include "himm/server/embedders.h"
#include "store_backend.h"
#include "synthetic_room.h"
#include "test_util.h"

namespace himm::server {
namespace mapper_test {
namespace {

const Intrinsics kCamera = testing::PinholeIntrinsics(96, 72, 90);

// Step `s` of a look-around from the middle of the synthetic room (no regions).
Observation RoomStep(const std::string& episode, uint32_t s, uint32_t of) {
  Observation o =
      testing::RoomObservation(episode, s, 0, testing::LevelCamera({3, 2, 1.2}, 2 * M_PI * s / of),
                               kCamera, testing::RoomObjects());
  o.regions.clear();
  return o;
}

// Maps and object instances on both store backends (store_backend.h).
class MapperTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(backend_.Start());
    Open();
  }
  void Open() {
    mapper_.reset();
    store_.reset();
    auto opened = Store::Open(backend_.Options());
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    store_ = std::move(opened).value();
  }
  // Begins the flat's episodes "monday" and "tuesday"; returns the episode store.
  EpisodeStore& BeginMondayAndTuesday() {
    EpisodeStore& episodes = store_->episodes();
    for (const char* day : {"monday", "tuesday"}) {
      EXPECT_TRUE(episodes.BeginEpisode(testing::SampleEpisode(day, "flat")).ok()) << day;
    }
    return episodes;
  }
  testing::StoreBackend backend_{GetParam()};
  std::unique_ptr<Store> store_;
  std::unique_ptr<Mapper> mapper_;
};

INSTANTIATE_TEST_SUITE_P(Backends, MapperTest, testing::StoreBackends(), testing::StoreBackendName);

TEST_P(MapperTest, MapHoldsEveryStoredObservationAndSurvivesRestart) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(testing::SampleEpisode("ep-map")).ok());
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  for (uint32_t s = 0; s < 4; ++s) {
    ASSERT_TRUE(store_->episodes().PutObservation(RoomStep("ep-map", s, 8)).ok());
    mapper_->Notify("ep-map");
  }
  auto snap = mapper_->Get("ep-map");
  ASSERT_TRUE(snap.ok()) << snap.status().ToString();
  EXPECT_EQ(snap->observations, 4u);
  EXPECT_EQ(snap->map.trajectory().size(), 4u);
  EXPECT_EQ(snap->map.At({3, 2}), CellState::kFree);
  const size_t free_after_four = snap->map.CountCells(CellState::kFree);

  // Stored observations the map has not seen when himmd stops are caught up at the next
  // start, and nothing is integrated twice.
  mapper_->Stop();
  for (uint32_t s = 4; s < 8; ++s)
    ASSERT_TRUE(store_->episodes().PutObservation(RoomStep("ep-map", s, 8)).ok());
  Open();
  EXPECT_EQ(*store_->maps().EpisodesWithStaleMaps(), std::vector<std::string>{"ep-map"});
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  auto after = mapper_->Get("ep-map");
  ASSERT_TRUE(after.ok());
  EXPECT_EQ(after->observations, 8u);
  EXPECT_EQ(after->map.trajectory().size(), 8u) << "an observation was integrated twice";
  EXPECT_GT(after->map.CountCells(CellState::kFree), free_after_four);
  EXPECT_TRUE(store_->maps().EpisodesWithStaleMaps()->empty());
  auto stored = store_->maps().GetMap("ep-map");
  ASSERT_TRUE(stored.ok() && stored->has_value());
  EXPECT_EQ((*stored)->observations, 8u);
  EXPECT_EQ(mapper_->Get("nope").status().code(), Code::kNotFound);
}

TEST_P(MapperTest, BackgroundThreadKeepsTheStoredMapCurrent) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(testing::SampleEpisode("ep-bg")).ok());
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  for (uint32_t s = 0; s < 3; ++s) {
    ASSERT_TRUE(store_->episodes().PutObservation(RoomStep("ep-bg", s, 3)).ok());
    mapper_->Notify("ep-bg");
  }
  for (int i = 0; i < 200 && !store_->maps().EpisodesWithStaleMaps()->empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  auto stored = store_->maps().GetMap("ep-bg");
  ASSERT_TRUE(stored.ok() && stored->has_value()) << "the mapper never wrote the map";
  EXPECT_EQ((*stored)->observations, 3u);
  auto map = OccupancyMap::Deserialize((*stored)->state);
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->trajectory().size(), 3u);
  // Deleting the episode deletes its map.
  ASSERT_TRUE(store_->episodes().DeleteEpisode("ep-bg").ok());
  EXPECT_EQ(store_->maps().GetMap("ep-bg").status().code(), Code::kNotFound);
}

TEST_P(MapperTest, DepthDecodedAtIngestIsUsedOnceWithinItsBudgetAndLateOffersAreDropped) {
  const Observation first = RoomStep("ep-a", 0, 8);
  const cv::Mat one = *DecodeDepth(first.depth, first.intrinsics.width, first.intrinsics.height);
  MapperOptions options;
  options.decoded_depth_bytes = one.total() * one.elemSize();   // room for one image
  mapper_ = std::make_unique<Mapper>(store_->maps(), options);  // not started: Get catches up
  auto put = [&](const std::string& episode, uint32_t step, bool offer) {
    const Observation o = RoomStep(episode, step, 8);
    auto r = store_->episodes().PutObservation(o);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    if (offer) {
      mapper_->OfferDepth(episode, r->observation_id,
                          *DecodeDepth(o.depth, o.intrinsics.width, o.intrinsics.height));
    }
  };
  for (const char* e : {"ep-a", "ep-b"}) {
    ASSERT_TRUE(store_->episodes().BeginEpisode(testing::SampleEpisode(e)).ok());
  }
  // The same four views in two episodes: offered in one, decoded from the rows in the other.
  for (uint32_t s = 0; s < 4; ++s) {
    put("ep-a", s, true);
    ASSERT_TRUE(mapper_->Get("ep-a").ok());
    put("ep-b", s, false);
  }
  auto a = mapper_->Get("ep-a"), b = mapper_->Get("ep-b");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(mapper_->stats().depth_reused, 4u);
  EXPECT_EQ(mapper_->stats().depth_decoded, 4u);
  for (CellState c : {CellState::kFree, CellState::kOccupied}) {
    EXPECT_EQ(a->map.CountCells(c), b->map.CountCells(c)) << "the offered depth is the row's";
  }
  // An offer that comes after its row was integrated is dropped at the next catch-up: it
  // does not keep the budget from the next one.
  const int64_t before = static_cast<int64_t>(mapper_->stats().depth_decoded);
  put("ep-a", 4, false);
  ASSERT_TRUE(mapper_->Get("ep-a").ok());
  auto late = store_->episodes().GetObservation("ep-a", 4, false, false);
  ASSERT_TRUE(late.ok());
  mapper_->OfferDepth("ep-a", late->observation_id, one);
  ASSERT_TRUE(mapper_->Get("ep-a").ok());
  put("ep-a", 5, true);
  ASSERT_TRUE(mapper_->Get("ep-a").ok());
  EXPECT_EQ(mapper_->stats().depth_reused, 5u) << "the late offer held the budget";
  EXPECT_EQ(static_cast<int64_t>(mapper_->stats().depth_decoded), before + 1);
  // Past the budget an offer is not kept, and its row is decoded as before.
  put("ep-a", 6, true);
  put("ep-a", 7, true);
  auto all = mapper_->Get("ep-a");
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->observations, 8u);
  EXPECT_EQ(mapper_->stats().depth_reused, 6u);
  EXPECT_EQ(static_cast<int64_t>(mapper_->stats().depth_decoded), before + 2);
}

}  // namespace
}  // namespace mapper_test
}  // namespace himm::server

namespace himm::server {
namespace mapper_test {
namespace {

// A view of the synthetic room furnished with `objects` from `pose`, its regions' 3D boxes
// measured from the depth inside their masks, as himmd's ingest does.
Observation FurnishedView(const std::string& episode, uint32_t step, int64_t stamp_ns,
                          const Pose& pose, const std::vector<testing::RoomObject>& objects) {
  testing::RoomView view;
  Observation o =
      testing::RoomObservation(episode, step, stamp_ns, pose, kCamera, objects, 30, &view);
  std::vector<Region> measured;
  for (Region& r : o.regions) {
    const cv::Mat mask = cv::imdecode(r.mask_png, cv::IMREAD_GRAYSCALE);
    r.box_3d = RegionBox3D(view.depth, kCamera, pose, r.box, mask);
    if (r.box_3d) measured.push_back(std::move(r));
  }
  o.regions = std::move(measured);
  return o;
}

TEST_P(MapperTest, ObjectInstancesAreKeptWithTheMapsAndAMovedSofaIsSeenAbsent) {
  constexpr int64_t kDay = 86400LL * 1000000000;
  const int64_t t0 = 1765600000LL * 1000000000;
  const Pose facing_sofa = testing::LevelCamera({3.0, 1.7, 1.2}, M_PI);
  std::vector<testing::RoomObject> moved = testing::RoomObjects();
  moved[1].min = {2.0, 0.0, 0.0};  // the sofa now stands by the south wall
  moved[1].max = {3.8, 0.9, 0.8};
  EpisodeStore& episodes = BeginMondayAndTuesday();
  ASSERT_TRUE(
      episodes.PutObservation(FurnishedView("monday", 0, t0, facing_sofa, testing::RoomObjects()))
          .ok());
  ASSERT_TRUE(
      episodes.PutObservation(FurnishedView("tuesday", 0, t0 + kDay, facing_sofa, moved)).ok());
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  ASSERT_TRUE(mapper_->Get("monday").ok());
  ASSERT_TRUE(mapper_->Get("tuesday").ok());

  // Monday saw the fridge and the sofa; Tuesday's view of the west wall shows the sofa's
  // place empty (and the fridge's is out of that view).
  auto expect_sofa_absent = [&](const char* when) {
    auto objects = store_->maps().Objects("flat", "");
    ASSERT_TRUE(objects.ok()) << objects.status().ToString();
    const ObjectInstance* sofa = nullptr;
    // (Tuesday may also see the sofa's new place at the edge of its view: another instance.)
    for (const auto& o : *objects) sofa = o.label == "sofa" && o.first_seen_ns == t0 ? &o : sofa;
    ASSERT_NE(sofa, nullptr) << when;
    EXPECT_EQ(sofa->sightings, 1u) << when;
    EXPECT_EQ(sofa->absences, 1u) << when;
    EXPECT_EQ(sofa->last_seen_ns, t0) << when;
    EXPECT_EQ(sofa->last_absent_ns, t0 + kDay) << when;
    EXPECT_EQ(Assess(*sofa, t0 + kDay, ObjectOptions{}).state, ObjectState::kAbsent) << when;
  };
  expect_sofa_absent("after the map builder ran");

  // Durable, and not counted twice when a restarted builder finds nothing new.
  mapper_.reset();
  Open();
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  ASSERT_TRUE(mapper_->Get("tuesday").ok());
  expect_sofa_absent("after a restart");

  // The evidence goes with its episode: without Monday nothing saw the fridge or the sofa
  // where they stood; what is left was first seen on Tuesday.
  mapper_.reset();
  ASSERT_TRUE(store_->episodes().DeleteEpisode("monday").ok());
  auto left = store_->maps().Objects("flat", "");
  ASSERT_TRUE(left.ok());
  for (const ObjectInstance& o : *left) {
    EXPECT_EQ(o.first_seen_ns, t0 + kDay) << o.label << " " << o.id;
    EXPECT_EQ(o.absences, 0u) << o.label << " " << o.id;
  }
  EXPECT_EQ(static_cast<size_t>(backend_.Count("SELECT COUNT(*) FROM objects")), left->size())
      << "an instance without sightings";
}

// Views that show the sofa's place as it was and detect nothing there are stored as misses:
// summed with the instance after a restart, left out of its history, gone with their episode.
TEST_P(MapperTest, MissesAreStoredWithTheInstanceAndGoWithTheirEpisode) {
  const int64_t t0 = 1765600000LL * 1000000000, second = 1000000000;
  const Pose near_sofa = testing::LevelCamera({2.0, 1.7, 0.8}, M_PI);
  EpisodeStore& episodes = BeginMondayAndTuesday();
  ASSERT_TRUE(
      episodes.PutObservation(FurnishedView("monday", 0, t0, near_sofa, testing::RoomObjects()))
          .ok());
  for (uint32_t step = 0; step < 2; ++step) {
    Observation undetected =
        FurnishedView("tuesday", step, t0 + (1 + step) * second, near_sofa, testing::RoomObjects());
    undetected.regions.clear();
    ASSERT_TRUE(episodes.PutObservation(undetected).ok());
  }
  auto expect_missed = [&](uint32_t misses, const char* when) {
    auto sofas = store_->maps().Objects("flat", "sofa");
    ASSERT_TRUE(sofas.ok()) << sofas.status().ToString();
    ASSERT_EQ(sofas->size(), 1u) << when;
    const ObjectInstance& sofa = (*sofas)[0];
    EXPECT_EQ(sofa.sightings, 1u) << when;
    EXPECT_EQ(sofa.misses, misses) << when;
    EXPECT_EQ(sofa.absences, 0u) << when;
    EXPECT_EQ(sofa.last_missed_ns, misses > 0 ? t0 + 2 * second : 0) << when;
    EXPECT_EQ(MissedMoreThanSeen(sofa), misses > 1) << when;
    auto history = store_->maps().ObjectHistory(sofa.id);
    ASSERT_TRUE(history.ok());
    EXPECT_EQ(history->second.size(), 1u) << "misses are not in the history: " << when;
  };
  for (int run = 0; run < 2; ++run) {
    mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
    ASSERT_TRUE(mapper_->Start().ok());
    ASSERT_TRUE(mapper_->Get("monday").ok());
    ASSERT_TRUE(mapper_->Get("tuesday").ok());
    mapper_.reset();
    expect_missed(2, run == 0 ? "after the map builder ran" : "after a restart, counted once");
    Open();
  }
  ASSERT_TRUE(store_->episodes().DeleteEpisode("tuesday").ok());
  expect_missed(0, "after the views that missed it were deleted");
}

TEST_P(MapperTest, AnInstancesAttributesAreWhatMostOfItsStoredSightingsRead) {
  const int64_t t0 = 1765600000LL * 1000000000, second = 1000000000;
  const Pose facing_sofa = testing::LevelCamera({3.0, 1.7, 1.2}, M_PI);
  auto sofa_read = [](const std::string& label) {
    std::vector<testing::RoomObject> room = testing::RoomObjects();
    room[1].label = label;
    return room;
  };
  EpisodeStore& episodes = BeginMondayAndTuesday();
  ASSERT_TRUE(
      episodes.PutObservation(FurnishedView("monday", 0, t0, facing_sofa, sofa_read("blue sofa")))
          .ok());
  ASSERT_TRUE(episodes
                  .PutObservation(
                      FurnishedView("monday", 1, t0 + second, facing_sofa, sofa_read("red sofa")))
                  .ok());
  ASSERT_TRUE(episodes
                  .PutObservation(FurnishedView("tuesday", 0, t0 + 2 * second, facing_sofa,
                                                sofa_read("red sofa")))
                  .ok());
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  ASSERT_TRUE(mapper_->Get("monday").ok());
  ASSERT_TRUE(mapper_->Get("tuesday").ok());
  mapper_.reset();

  auto sofas = store_->maps().Objects("flat", "sofa");
  ASSERT_TRUE(sofas.ok()) << sofas.status().ToString();
  ASSERT_EQ(sofas->size(), 1u) << "one sofa, its colour read two ways";
  EXPECT_EQ((*sofas)[0].sightings, 3u);
  EXPECT_EQ((*sofas)[0].attributes, std::vector<std::string>{"red"});
  EXPECT_EQ((*sofas)[0].attribute_votes, (AttributeVotes{{{"blue"}, 1u}, {{"red"}, 2u}}));
  // (The fridge is out of these views.)
  auto fridges = store_->maps().Objects("flat", "refrigerator");
  ASSERT_TRUE(fridges.ok());
  EXPECT_TRUE(fridges->empty()) << "only the category asked for";
  auto all = store_->maps().Objects("flat", "");
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->size(), 1u);

  // Sightings deleted with their episode no longer vote: one each, the earlier reading kept.
  ASSERT_TRUE(store_->episodes().DeleteEpisode("tuesday").ok());
  sofas = store_->maps().Objects("flat", "sofa");
  ASSERT_TRUE(sofas.ok());
  ASSERT_EQ(sofas->size(), 1u);
  EXPECT_EQ((*sofas)[0].attributes, std::vector<std::string>{"blue"});
}

}  // namespace
}  // namespace mapper_test
}  // namespace himm::server

namespace himm::server {
namespace mapper_test {
namespace {

// Step `s` of a walk around a circle of radius 1 m about (3, 2), facing along the walk, with
// its regions' boxes measured: the map, its trajectory and the objects all depend on the
// steps' order.
Observation CircleStep(const std::string& episode, uint32_t s) {
  const double phase = 2 * M_PI * s / 24;
  const Pose pose =
      testing::LevelCamera({3 + std::cos(phase), 2 + std::sin(phase), 1.2}, phase + M_PI / 2);
  return FurnishedView(episode, s, 1765600000LL * 1000000000 + s * 500000000LL, pose,
                       testing::RoomObjects());
}

// The order a windowed ingest of 8 in flight may store steps 0..23 in.
const std::vector<uint32_t> kShuffled = {1,  0,  3,  2,  5,  7,  4,  6,  9,  8,  12, 10,
                                         11, 15, 13, 14, 17, 16, 19, 18, 23, 20, 22, 21};

// Maps, frontiers, renders and object instances follow step order, whatever order the
// observations were stored in: the same walk stored in order and shuffled within the ingest
// window gives byte-identical maps, read while it is stored (a reader forces the steps after a
// gap in, and the late step makes the map rebuild) and after a restart.
TEST_P(MapperTest, ObservationsStoredOutOfOrderGiveTheMapOfStepOrder) {
  EpisodeStore& episodes = store_->episodes();
  ASSERT_TRUE(episodes.BeginEpisode(testing::SampleEpisode("in-order", "flat-a")).ok());
  ASSERT_TRUE(episodes.BeginEpisode(testing::SampleEpisode("shuffled", "flat-b")).ok());
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  for (uint32_t s = 0; s < kShuffled.size(); ++s) {
    ASSERT_TRUE(episodes.PutObservation(CircleStep("in-order", s)).ok());
    mapper_->Notify("in-order");
    ASSERT_TRUE(episodes.PutObservation(CircleStep("shuffled", kShuffled[s])).ok());
    mapper_->Notify("shuffled");
    if (s == 5) {
      ASSERT_TRUE(mapper_->Get("shuffled").ok());  // steps 0..3, 5 and 7 so far
    }
  }
  EXPECT_GE(mapper_->rebuilds(), 1u) << "step 4 came after the reader forced step 5 in";

  auto expect_same = [&](const char* when) {
    auto a = mapper_->Get("in-order");
    auto b = mapper_->Get("shuffled");
    ASSERT_TRUE(a.ok() && b.ok()) << when;
    EXPECT_EQ(a->observations, 24u) << when;
    EXPECT_EQ(b->observations, 24u) << when;
    EXPECT_EQ(a->map.Serialize(), b->map.Serialize()) << when;
    EXPECT_EQ(a->map.frontiers(), b->map.frontiers()) << when;
    EXPECT_EQ(a->map.RenderPng({}), b->map.RenderPng({})) << when;
    ASSERT_EQ(b->map.trajectory().size(), 24u) << when;
    for (uint32_t s = 0; s < 24; ++s) {
      EXPECT_EQ(b->map.trajectory()[s], CircleStep("shuffled", s).pose) << when << " step " << s;
    }
    // Each view's detections are taken once, rebuild or not: no region is a sighting of two
    // instances (which instance a sighting joins may differ: a reader forced steps past the
    // gap in before step 4 arrived).
    EXPECT_EQ(backend_.Count("SELECT COUNT(*) FROM (SELECT region_id FROM object_sightings "
                             "GROUP BY region_id HAVING COUNT(*) > 1) AS twice"),
              0)
        << when << ": a region taken as a sighting twice";
    EXPECT_GE(backend_.Count("SELECT COUNT(*) FROM object_sightings"), 24) << when;
  };
  expect_same("while stored");

  // Persisted in step order; a map stored before maps followed step order (schema 7) is
  // rebuilt once when loaded, its object evidence kept once.
  mapper_.reset();
  Open();
  ASSERT_NO_FATAL_FAILURE(backend_.Exec("UPDATE maps SET step_ordered = 0"));
  EXPECT_EQ(store_->maps().EpisodesWithStaleMaps()->size(), 2u);
  mapper_ = std::make_unique<Mapper>(store_->maps(), MapperOptions{});
  ASSERT_TRUE(mapper_->Start().ok());
  expect_same("after a restart");
  EXPECT_EQ(mapper_->rebuilds(), 2u);
  EXPECT_TRUE(store_->maps().EpisodesWithStaleMaps()->empty());

  // A replay's map: the episode as it was at step 9, as a reader had it then.
  auto at9 = mapper_->GetAt("shuffled", 9, 0);
  ASSERT_TRUE(at9.ok()) << at9.status().ToString();
  EXPECT_EQ(at9->map.trajectory().size(), 10u);
  EpisodeStore& fresh = store_->episodes();
  ASSERT_TRUE(fresh.BeginEpisode(testing::SampleEpisode("ten", "flat-c")).ok());
  for (uint32_t s = 0; s < 10; ++s) ASSERT_TRUE(fresh.PutObservation(CircleStep("ten", s)).ok());
  auto ten = mapper_->Get("ten");
  ASSERT_TRUE(ten.ok());
  EXPECT_EQ(at9->map.Serialize(), ten->map.Serialize());
  EXPECT_EQ(mapper_->GetAt("nope", 3, 0).status().code(), Code::kNotFound);
}

}  // namespace
}  // namespace mapper_test
}  // namespace himm::server
