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

}  // namespace
}  // namespace himm::server
