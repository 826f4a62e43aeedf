// Where the agent looks at a recalled target from: on the line memory saw it along, so a
// target standing against a wall is approached from its own room.

#include "planner.h"

#include <gtest/gtest.h>

#include "himm/common/occupancy_grid.h"
#include "synthetic_room.h"

namespace himm::agent {
namespace planner_test {
namespace {

using Eigen::Vector2d;
using testing::LevelCamera;
using testing::PinholeIntrinsics;
using testing::RenderRoom;

const Intrinsics kCamera = PinholeIntrinsics(160, 120, 90);

TEST(ApproachPointTest, OnTheLineTheTargetWasSeenAlongAtTheStandoff) {
  // A desk against a wall at y = 4 seen from the south: the place to look from is south of
  // it, whichever side the robot comes from.
  const Vector2d desk(10, 3.6), seen_from(10, 1);
  const Vector2d p = ApproachPoint(desk, seen_from, 1.35);
  EXPECT_NEAR(p.x(), 10, 1e-9);
  EXPECT_NEAR(p.y(), 3.6 - 1.35, 1e-9);
  // A view from nearer than the standoff is itself the place.
  const Vector2d close(10.3, 3.0);
  EXPECT_EQ(ApproachPoint(desk, close, 1.35), close);
}

TEST(ApproachPointTest, TheRefrigeratorIsLookedAtFromOpenFloorInItsRoom) {
  MapOptions o;
  o.max_depth = 8;
  OccupancyMap map(o);
  for (int i = 0; i < 12; ++i) {
    const Pose pose = LevelCamera({3, 2, 1.2}, 2 * M_PI * i / 12);
    ASSERT_TRUE(map.grid().Integrate(pose, kCamera, RenderRoom(pose, kCamera).depth).ok());
  }
  const auto& fridge = testing::RoomObjects().front();  // the north-east corner
  const Vector2d centre = 0.5 * (fridge.min + fridge.max).head<2>();
  const double half = 0.5 * (fridge.max - fridge.min).head<2>().maxCoeff();
  const Vector2d p = ApproachPoint(centre, {3, 2}, 1.0 + half);
  EXPECT_EQ(map.At(p), CellState::kFree) << p.transpose();
  EXPECT_LT(p.x(), 6.0);
  EXPECT_LT(p.y(), 4.0);
  // The planner reaches it from the room's middle.
  const NavigationOptions nav;
  Planner plan(map, {3, 2}, {p}, {}, nav);
  const Planner::Step s = plan.Toward({3, 2}, 0, p, 0.4, 0.5);
  EXPECT_TRUE(s.ok);
  EXPECT_LT(s.distance, (p - Vector2d(3, 2)).norm() * 1.5);
}

}  // namespace
}  // namespace planner_test
}  // namespace himm::agent
