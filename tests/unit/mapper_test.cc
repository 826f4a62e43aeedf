#include "himm/server/mapper.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "himm/common/image_codec.h"
#include "synthetic_room.h"
#include "test_util.h"

namespace himm::server {
namespace {

const Intrinsics kCamera = testing::PinholeIntrinsics(96, 72, 90);

// Step `s` of a look-around from the middle of the synthetic room.
Observation RoomStep(const std::string& episode, uint32_t s, uint32_t of) {
  const Pose pose = testing::LevelCamera({3, 2, 1.2}, 2 * M_PI * s / of);
  const auto view = testing::RenderRoom(pose, kCamera);
  Observation o;
  o.episode_id = episode;
  o.step = s;
  o.pose = pose;
  o.intrinsics = kCamera;
  o.rgb = *EncodeRgb(view.bgr, ImageEncoding::kJpeg);
  o.depth = *EncodeDepth(view.depth, ImageEncoding::kPng16Mm);
  return o;
}

class MapperTest : public ::testing::Test {
 protected:
  void SetUp() override { Open(); }
  void Open() {
    mapper_.reset();
    store_.reset();
    StoreOptions o;
    o.path = tmp_.file("himm.db");
    store_ = std::move(Store::Open(o)).value();
  }
  testing::TempDir tmp_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<Mapper> mapper_;
};

TEST_F(MapperTest, MapHoldsEveryStoredObservationAndSurvivesRestart) {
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

TEST_F(MapperTest, BackgroundThreadKeepsTheStoredMapCurrent) {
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

TEST_F(MapperTest, DepthDecodedAtIngestIsUsedOnceWithinItsBudgetAndLateOffersAreDropped) {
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
}  // namespace himm::server
