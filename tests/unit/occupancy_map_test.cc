#include "himm/common/occupancy_grid.h"

#include <gtest/gtest.h>

#include <algorithm>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "himm/common/image_cv.h"
#include "himm/common/occupancy_map.h"
#include "synthetic_room.h"

namespace himm {
namespace occupancy_map_test {
namespace {

using testing::LevelCamera;
using testing::PinholeIntrinsics;
using testing::RenderRoom;

const Intrinsics kCamera = PinholeIntrinsics(160, 120, 90);

// True when an obstacle lies within one cell of `xy` (surfaces on cell borders may fall on
// either side).
bool ObstacleNear(const OccupancyGrid& map, const Eigen::Vector2d& xy) {
  const double c = map.options().cell_size;
  for (double dx : {-c, 0.0, c}) {
    for (double dy : {-c, 0.0, c}) {
      if (map.At(xy + Eigen::Vector2d(dx, dy)) == CellState::kOccupied) return true;
    }
  }
  return false;
}

// Writes the map to $HIMM_TEST_ARTIFACTS/NAME.png when that is set, for a person to look at.
void SaveArtifact(const OccupancyGrid& map, const std::string& name, RenderOptions ro = {}) {
  if (const char* dir = std::getenv("HIMM_TEST_ARTIFACTS")) {
    cv::imwrite(std::string(dir) + "/" + name + ".png", map.Render(ro));
  }
}

// Looks around from `at` in `views` evenly spaced headings.
void LookAround(OccupancyGrid& map, const Eigen::Vector3d& at, int views) {
  for (int i = 0; i < views; ++i) {
    const Pose pose = LevelCamera(at, 2 * M_PI * i / views);
    ASSERT_TRUE(map.Integrate(pose, kCamera, RenderRoom(pose, kCamera).depth).ok());
  }
}

TEST(OccupancyMapTest, WallsAndFurnitureAreObstaclesAndTheRoomIsFree) {
  MapOptions o;
  o.max_depth = 8;  // see the whole room
  OccupancyGrid map(o);
  LookAround(map, {3, 2, 1.2}, 12);
  // Walls just inside the room's boundary are obstacles: sample each wall away from corners.
  for (double x = 0.5; x < 5.0; x += 0.5) {
    EXPECT_TRUE(ObstacleNear(map, {x, 4.0})) << "north wall at x=" << x;
    EXPECT_TRUE(ObstacleNear(map, {x + 0.3, 0.0})) << "south wall at x=" << x;
  }
  for (double y = 0.3; y < 3.8; y += 0.5) {
    if (y > 0.7 && y < 2.7) continue;  // behind the sofa
    EXPECT_TRUE(ObstacleNear(map, {0.0, y})) << "west wall at y=" << y;
  }
  for (double y = 0.3; y < 3.1; y += 0.5) {
    EXPECT_TRUE(ObstacleNear(map, {6.0, y})) << "east wall at y=" << y;
  }
  // The sofa (0..0.9 x 0.8..2.6, 0.8 m high) and the fridge's faces are obstacles.
  for (double y = 0.9; y < 2.6; y += 0.3) EXPECT_TRUE(ObstacleNear(map, {0.9, y})) << y;
  EXPECT_TRUE(ObstacleNear(map, {5.2, 3.5}));
  EXPECT_TRUE(ObstacleNear(map, {5.6, 3.2}));
  // The open floor is free and, near the camera, explored.
  for (Eigen::Vector2d p : {Eigen::Vector2d(3, 2), {2, 1}, {4.5, 2.5}, {1.5, 3.2}}) {
    EXPECT_EQ(map.At(p), CellState::kFree) << p.transpose();
  }
  EXPECT_TRUE(map.Explored({3.5, 2.5}));
  EXPECT_FALSE(map.Explored({0.5, 0.5})) << "2.9 m away is beyond the explored radius";
  // Outside the room nothing is known.
  EXPECT_EQ(map.At({7.5, 2}), CellState::kUnknown);
  SaveArtifact(map, "room_full_turn");
  // The room is closed: no reachable frontier inside it after a full turn.
  EXPECT_TRUE(map.frontiers().empty()) << map.frontiers().size() << " frontiers";
}

TEST(OccupancyMapTest, OneViewLeavesFrontiersThatLaterViewsClose) {
  OccupancyGrid map;  // 5 m max depth
  const Pose east = LevelCamera({3, 2, 1.2}, 0);
  ASSERT_TRUE(map.Integrate(east, kCamera, RenderRoom(east, kCamera).depth).ok());
  const size_t free_after_one = map.CountCells(CellState::kFree);
  ASSERT_FALSE(map.frontiers().empty()) << "a 90 degree view leaves unknown space beside it";
  for (const Frontier& f : map.frontiers()) {
    EXPECT_EQ(map.At(f.point), CellState::kFree) << "representative must be a free cell";
    EXPECT_GE(f.cells, 5u);
  }
  LookAround(map, {3, 2, 1.2}, 8);
  EXPECT_GT(map.CountCells(CellState::kFree), free_after_one);
  EXPECT_LT(map.frontiers().size(), 3u);
}

TEST(OccupancyMapTest, FrontierIdsSurviveUpdatesThatDoNotTouchThem) {
  OccupancyGrid map;
  const Pose east = LevelCamera({3, 2, 1.2}, 0);
  ASSERT_TRUE(map.Integrate(east, kCamera, RenderRoom(east, kCamera).depth).ok());
  const auto before = map.frontiers();
  ASSERT_FALSE(before.empty());
  ASSERT_TRUE(map.Integrate(east, kCamera, RenderRoom(east, kCamera).depth).ok());
  ASSERT_EQ(map.frontiers().size(), before.size());
  for (size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(map.frontiers()[i].id, before[i].id);
    EXPECT_LT((map.frontiers()[i].point - before[i].point).norm(), 1e-9);
  }
  // Looking the other way makes new frontiers with new ids; the old ones keep theirs.
  const Pose west = LevelCamera({3, 2, 1.2}, M_PI);
  ASSERT_TRUE(map.Integrate(west, kCamera, RenderRoom(west, kCamera).depth).ok());
  uint32_t max_before = 0;
  for (const auto& f : before) max_before = std::max(max_before, f.id);
  bool any_new = false;
  for (const auto& f : map.frontiers()) any_new |= f.id > max_before;
  EXPECT_TRUE(any_new);
}

TEST(OccupancyMapTest, FrontiersFoundOnceAfterABatchAreThoseOfStepByStepUpdates) {
  OccupancyGrid stepwise, batched;
  // Half a turn: frontiers remain on the unseen side.
  for (int i = 0; i < 4; ++i) {
    const Pose pose = LevelCamera({3, 2, 1.2}, M_PI * i / 4);
    const cv::Mat depth = RenderRoom(pose, kCamera).depth;
    ASSERT_TRUE(stepwise.Integrate(pose, kCamera, depth).ok());
    ASSERT_TRUE(batched.Integrate(pose, kCamera, depth, /*update_frontiers=*/false).ok());
  }
  EXPECT_TRUE(batched.frontiers().empty()) << "not looked for until asked";
  batched.UpdateFrontiers();
  ASSERT_FALSE(stepwise.frontiers().empty());
  EXPECT_EQ(cv::countNonZero(stepwise.cells() != batched.cells()), 0);
  // The same frontiers; their ids may differ (matched against different earlier sets).
  auto by_place = [](std::vector<Frontier> f) {
    std::sort(f.begin(), f.end(), [](const Frontier& a, const Frontier& b) {
      return std::make_pair(a.point.x(), a.point.y()) < std::make_pair(b.point.x(), b.point.y());
    });
    return f;
  };
  const auto a = by_place(batched.frontiers()), b = by_place(stepwise.frontiers());
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_LT((a[i].point - b[i].point).norm(), 1e-9);
    EXPECT_EQ(a[i].cells, b[i].cells);
  }
  // Before any observation there is nothing to look from.
  OccupancyGrid empty;
  empty.UpdateFrontiers();
  EXPECT_TRUE(empty.frontiers().empty());
}

TEST(OccupancyMapTest, GrowsWhenTheRobotGoesFar) {
  OccupancyGrid map;
  const Pose here = LevelCamera({3, 2, 1.2}, 0);
  ASSERT_TRUE(map.Integrate(here, kCamera, RenderRoom(here, kCamera).depth).ok());
  const int w = map.width(), h = map.height();
  const auto origin = map.origin();
  // A robot 40 m east (no readings in range: only its footprint is added).
  cv::Mat nothing(120, 160, CV_32FC1, cv::Scalar(0));
  ASSERT_TRUE(map.Integrate(LevelCamera({43, 2, 1.2}, 0), kCamera, nothing).ok());
  EXPECT_GT(map.width(), w);
  EXPECT_EQ(map.origin().x(), origin.x()) << "growing east keeps the origin";
  EXPECT_EQ(map.At({43, 2}), CellState::kFree);
  EXPECT_EQ(map.At({3.5, 2}), CellState::kFree) << "old cells keep their place";
  ASSERT_TRUE(map.Integrate(LevelCamera({3, -30, 1.2}, 0), kCamera, nothing).ok());
  EXPECT_LT(map.origin().y(), origin.y());
  EXPECT_GT(map.height(), h);
  EXPECT_EQ(map.At({3.5, 2}), CellState::kFree);
}

// A wide camera's readings at the edge of the image lie farther from it than their z-depth:
// with a 120-degree lens, a wall 4.9 m ahead is 9.8 m away at the image's sides. The grid
// must hold those points (it once reached max_depth only, and the write went past it).
TEST(OccupancyMapTest, HoldsReadingsFartherAwayThanTheirDepth) {
  const Intrinsics wide = PinholeIntrinsics(160, 120, 120);
  OccupancyGrid map;
  cv::Mat wall(120, 160, CV_32FC1, cv::Scalar(4.9f));
  ASSERT_TRUE(map.Integrate(LevelCamera({0, 0, 1.0}, M_PI), wide, wall).ok());
  // Looking west: the outermost columns see the wall 8.4 m to the north and south.
  const double side = (wide.cx - 0.5) / wide.fx * 4.9;
  ASSERT_GT(side, 8.3);
  EXPECT_TRUE(ObstacleNear(map, {-4.9, side}));
  EXPECT_TRUE(ObstacleNear(map, {-4.9, -side}));
  EXPECT_EQ(map.At({-3.0, -5.0}), CellState::kFree) << "the ray to that point crossed free floor";
}

TEST(OccupancyMapTest, SerializesLosslesslyAndKeepsGrowingTheSameWay) {
  OccupancyGrid a;
  LookAround(a, {3, 2, 1.2}, 3);
  auto b = OccupancyGrid::Deserialize(a.Serialize());
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  const Pose next = LevelCamera({2, 1.5, 1.2}, 2.5);
  const cv::Mat depth = RenderRoom(next, kCamera).depth;
  ASSERT_TRUE(a.Integrate(next, kCamera, depth).ok());
  ASSERT_TRUE(b->Integrate(next, kCamera, depth).ok());
  EXPECT_EQ(a.Serialize(), b->Serialize());
  EXPECT_EQ(a.frontiers().size(), b->frontiers().size());
  EXPECT_EQ(OccupancyGrid::Deserialize({1, 2, 3}).status().code(), Code::kDataLoss);
}

// The SDK's map takes himm's own depth images and holds exactly what the grid would, copies
// and moves included; a depth image of another format is refused and changes nothing.
TEST(OccupancyMapTest, ThePublicMapTakesRawImagesAndHoldsWhatTheGridHolds) {
  OccupancyGrid grid;
  OccupancyMap map;
  for (int i = 0; i < 3; ++i) {
    const Pose pose = LevelCamera({3, 2, 1.2}, i * 2 * M_PI / 3);
    const cv::Mat depth = RenderRoom(pose, kCamera).depth;
    ASSERT_TRUE(grid.Integrate(pose, kCamera, depth).ok());
    const RawImage raw = ImageOf(depth);
    ASSERT_EQ(raw.format, PixelFormat::kDepth32F);
    ASSERT_TRUE(map.Integrate(pose, kCamera, raw).ok());
  }
  EXPECT_EQ(map.Serialize(), grid.Serialize());
  EXPECT_EQ(map.frontiers().size(), grid.frontiers().size());
  const RawImage cells = map.Cells();
  ASSERT_EQ(cells.width, grid.width());
  ASSERT_EQ(cells.height, grid.height());
  EXPECT_EQ(cv::countNonZero(MatOf(cells) != grid.cells()), 0);
  EXPECT_EQ(map.CountExplored(), grid.CountExplored());
  const RawImage picture = map.Render();
  EXPECT_EQ(picture.format, PixelFormat::kBgr8);
  EXPECT_EQ(cv::countNonZero(MatOf(picture).reshape(1) != grid.Render().reshape(1)), 0);

  OccupancyMap copy = map;
  OccupancyMap moved = std::move(map);
  EXPECT_EQ(copy.Serialize(), grid.Serialize());
  EXPECT_EQ(moved.Serialize(), grid.Serialize());
  EXPECT_EQ(map.width(), 0);  // NOLINT(bugprone-use-after-move): a moved-from map is empty

  RawImage bgr(kCamera.width, kCamera.height, PixelFormat::kBgr8);
  EXPECT_EQ(copy.Integrate(LevelCamera({3, 2, 1.2}, 0), kCamera, bgr).code(),
            Code::kInvalidArgument);
  EXPECT_EQ(copy.Serialize(), grid.Serialize());
}

TEST(OccupancyMapTest, RejectsDepthOfTheWrongShape) {
  OccupancyGrid map;
  EXPECT_FALSE(map.Integrate(Pose{}, kCamera, cv::Mat(10, 10, CV_32FC1)).ok());
  EXPECT_FALSE(map.Integrate(Pose{}, kCamera, cv::Mat(120, 160, CV_16UC1)).ok());
}

TEST(OccupancyMapTest, RendersWhatWasSeenNorthUpWithALegend) {
  OccupancyGrid map;
  LookAround(map, {3, 2, 1.2}, 4);
  RenderOptions ro;
  ro.pixels_per_cell = 4;
  ro.highlighted = {LevelCamera({2, 3, 1.2}, 0)};
  ro.marks = {{{5.2, 3.3, 1.0}, "refrigerator"}};
  const cv::Mat img = map.Render(ro);
  ASSERT_EQ(img.type(), CV_8UC3);
  // Cropped to what was seen plus the 1 m margin, with the legend panel beside it.
  const cv::Rect window = map.RenderWindow(ro);
  EXPECT_LT(window.area(), map.width() * map.height()) << "the grid's empty chunks are cropped";
  EXPECT_EQ(img.cols, window.width * 4 + 190);
  EXPECT_GE(img.rows, window.height * 4);
  auto pixel_of = [&](int x, int y) {  // a cell's top-left pixel
    return cv::Point((x - window.x) * 4, (window.y + window.height - 1 - y) * 4);
  };
  // The content box: explored cells in the image where the map has them, 10 cells (1 m) in
  // from the crop's edges.
  int x0 = map.width(), y0 = map.height(), x1 = -1, y1 = -1;
  for (int y = 0; y < map.height(); ++y) {
    for (int x = 0; x < map.width(); ++x) {
      if (map.cells().at<uint8_t>(y, x) == static_cast<uint8_t>(CellState::kUnknown) &&
          map.explored().at<uint8_t>(y, x) == 0)
        continue;
      x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
    }
  }
  // (The poses and the mark lie inside what was seen: the known cells decide.)
  EXPECT_EQ(window, cv::Rect(x0 - 10, y0 - 10, x1 - x0 + 21, y1 - y0 + 21))
      << "what was seen, " << cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1) << ", and 1 m around";
  cv::Rect explored_pixels;
  for (int y = 0; y < map.height(); ++y) {
    for (int x = 0; x < map.width(); ++x) {
      if (map.explored().at<uint8_t>(y, x) == 0 ||
          map.cells().at<uint8_t>(y, x) != static_cast<uint8_t>(CellState::kFree))
        continue;
      const cv::Point p = pixel_of(x, y) + cv::Point(2, 2);  // the cell's middle
      explored_pixels |= cv::Rect(p, cv::Size(1, 1));
    }
  }
  cv::Mat tinted;
  cv::inRange(img(cv::Rect(0, 0, window.width * 4, window.height * 4)), cv::Scalar(200, 235, 200),
              cv::Scalar(200, 235, 200), tinted);
  const cv::Rect drawn = cv::boundingRect(tinted);
  EXPECT_NEAR(drawn.x, explored_pixels.x, 2);
  EXPECT_NEAR(drawn.y, explored_pixels.y, 2);
  EXPECT_NEAR(drawn.br().x, explored_pixels.br().x, 3);
  EXPECT_NEAR(drawn.br().y, explored_pixels.br().y, 3);
  // The north wall's obstacle cell is dark, at its place north up.
  Eigen::Vector2d wall(2.05, 3.95);
  if (map.At(wall) != CellState::kOccupied) wall.y() = 4.05;
  ASSERT_EQ(map.At(wall), CellState::kOccupied);
  const Eigen::Vector2d g = (wall - map.origin()) / map.options().cell_size;
  const cv::Vec3b at_wall = img.at<cv::Vec3b>(
      pixel_of(static_cast<int>(g.x()), static_cast<int>(g.y())) + cv::Point(2, 2));
  EXPECT_LT(at_wall[0] + at_wall[1] + at_wall[2], 200) << at_wall;
  // The legend panel is white paper with ink on it; the map's corner is the unknown margin.
  EXPECT_EQ(img.at<cv::Vec3b>(img.rows - 1, img.cols - 1), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(img.at<cv::Vec3b>(0, 0), cv::Vec3b(128, 128, 128));
  SaveArtifact(map, "room_four_views", ro);
}

// Pruned frontiers are drawn apart from kept ones, and the legend says which is which.
TEST(OccupancyMapTest, PrunedFrontiersLookDifferentFromKeptOnes) {
  OccupancyGrid map;
  const Pose east = LevelCamera({3, 2, 1.2}, 0);
  ASSERT_TRUE(map.Integrate(east, kCamera, RenderRoom(east, kCamera).depth).ok());
  ASSERT_GE(map.frontiers().size(), 1u);
  RenderOptions kept, pruned;
  pruned.pruned_frontiers = {map.frontiers().front().id};
  const cv::Mat a = map.Render(kept), b = map.Render(pruned);
  ASSERT_EQ(a.cols, b.cols);
  const cv::Rect window = map.RenderWindow(kept);
  const Eigen::Vector2d g =
      (map.frontiers().front().point - map.origin()) / map.options().cell_size;
  const cv::Point at(static_cast<int>((g.x() - window.x) * 4),
                     static_cast<int>((window.y + window.height - g.y()) * 4));
  // A kept frontier's disc is orange at its centre; a pruned one's ring leaves it grey-crossed.
  EXPECT_EQ(a.at<cv::Vec3b>(at), cv::Vec3b(0, 140, 255));
  EXPECT_NE(b.at<cv::Vec3b>(at), cv::Vec3b(0, 140, 255));
  SaveArtifact(map, "frontier_pruned", pruned);
}

}  // namespace
}  // namespace occupancy_map_test
}  // namespace himm
