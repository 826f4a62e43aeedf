// The simulator: houses, rendering, the noise models, motion, ground truth and scoring.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>

#include "himm/common/child_process.h"
#include "himm/server/embedders.h"
#include "himm/sim/episode_runner.h"
#include "himm/sim/fleet.h"
#include "himm/sim/tasks.h"
#include "himm/sim/world.h"

namespace himm::sim {
namespace sim_test {
namespace {

using Eigen::Vector2d;

House TestHouse(int index = 0) {
  return GenerateHouse(HouseId(Split::kTest, index), HouseSeed(7, Split::kTest, index));
}

double Cosine(const std::vector<float>& a, const std::vector<float>& b) {
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ab += a[i] * b[i];
    aa += a[i] * a[i];
    bb += b[i] * b[i];
  }
  return ab / std::sqrt(aa * bb);
}

Vector2d Centre(const Room& r) { return 0.5 * (r.min + r.max); }

// A free point of the room, near its centre.
Vector2d FreeIn(const House& h, const Room& r) {
  for (double d = 0; d < 2.0; d += 0.1) {
    for (double a = 0; a < 2 * M_PI; a += 0.5) {
      const Vector2d p = Centre(r) + d * Vector2d(std::cos(a), std::sin(a));
      if (h.RoomAt(p) == r.index && h.Free(p)) return p;
    }
  }
  ADD_FAILURE() << "room " << r.index << " has no free floor near its centre";
  return Centre(r);
}

TEST(SimHouseTest, OneSeedOneHouseAndEveryRoomReachable) {
  const House a = TestHouse(), b = TestHouse();
  ASSERT_EQ(a.rooms.size(), b.rooms.size());
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t i = 0; i < a.objects.size(); ++i) {
    EXPECT_EQ(a.objects[i].category, b.objects[i].category);
    EXPECT_EQ(a.objects[i].min, b.objects[i].min);
  }
  const House other = GenerateHouse("train-00", HouseSeed(7, Split::kTrain, 0));
  EXPECT_TRUE(other.width != a.width || other.objects.size() != a.objects.size() ||
              other.objects[0].min != a.objects[0].min)
      << "training and test houses differ";

  for (int index = 0; index < 6; ++index) {
    const House h = TestHouse(index);
    EXPECT_GE(h.rooms.size(), 5u);
    std::set<RoomType> types;
    for (const Room& r : h.rooms) types.insert(r.type);
    for (RoomType t :
         {RoomType::kKitchen, RoomType::kBedroom, RoomType::kBathroom, RoomType::kLivingRoom}) {
      EXPECT_TRUE(types.contains(t)) << h.id << " lacks a " << ToString(t);
    }
    // From the first room, every other room's floor is reachable without collision.
    const Room& first = h.rooms.front();
    const Geodesic geo(h, {{first.min, first.max}}, 0.0);
    for (const Room& r : h.rooms) {
      const Vector2d p = FreeIn(h, r);
      EXPECT_TRUE(std::isfinite(geo.DistanceFrom(p))) << h.id << " room " << r.index;
      EXPECT_GE(geo.DistanceFrom(p) + 1e-6, 0.0);
    }
    for (const Object& o : h.objects) {
      const Category* c = FindCategory(o.category);
      ASSERT_NE(c, nullptr);
      EXPECT_GT(c->prior[static_cast<int>(h.rooms[static_cast<size_t>(o.room)].type)], 0.0f)
          << o.category << " stands in a room its priors rule out";
    }
  }
}

TEST(SimHouseTest, MovingObjectsMovesOnlyMovableOnesAndKeepsTheHouseConnected) {
  House h = TestHouse(1);
  const House before = h;
  const std::vector<std::string> moved = MoveObjects(h, 99, 1.0);
  EXPECT_FALSE(moved.empty());
  for (size_t i = 0; i < h.objects.size(); ++i) {
    const bool changed = (h.objects[i].min - before.objects[i].min).norm() > 1e-9;
    if (changed) {
      EXPECT_TRUE(FindCategory(h.objects[i].category)->movable) << h.objects[i].category;
    }
  }
  const Geodesic geo(h, {{h.rooms[0].min, h.rooms[0].max}}, 0.0);
  for (const Room& r : h.rooms) EXPECT_TRUE(std::isfinite(geo.DistanceFrom(FreeIn(h, r))));
  EXPECT_EQ(HouseAt(h.id, HouseSeed(7, Split::kTest, 1), 0).objects[0].min, before.objects[0].min)
      << "episode 0 is the house as generated";
}

TEST(SimRenderTest, DepthIsTheDistanceToWhatTheCameraFaces) {
  const House h = TestHouse();
  const CameraSpec spec;
  const Intrinsics k = CameraIntrinsics(spec);
  int checked = 0;
  for (const Room& r : h.rooms) {
    const Vector2d at = FreeIn(h, r);
    // Facing east: the nearest wall cell along the centre row, ray-marched in small steps.
    double wall = 0;
    while (!h.WallAt(at + Vector2d(wall, 0))) wall += 0.005;
    const RenderedView v = RenderView(h, at, 0.0, spec);
    const int u = spec.width / 2, row = spec.height / 2;  // the horizon, straight ahead
    if (v.object_id.at<int16_t>(row, u) >= 0 || v.object_id.at<int16_t>(row, u - 1) >= 0) continue;
    // Pixel centres sit half a pixel off the optical axis: both sides bracket the wall.
    const double d = 0.5 * (v.depth_m.at<float>(row, u) + v.depth_m.at<float>(row, u - 1));
    if (wall > spec.max_range) continue;
    EXPECT_NEAR(d, wall, 0.03) << "room " << r.index;
    // The bottom row sees the floor at z-depth h / tan(angle below the horizon).
    const double below = (spec.height - 0.5 - k.cy) / k.fy;
    if (v.object_id.at<int16_t>(spec.height - 1, u) < 0 && spec.mount_height / below < wall) {
      EXPECT_NEAR(v.depth_m.at<float>(spec.height - 1, u), spec.mount_height / below, 0.01);
    }
    ++checked;
  }
  EXPECT_GE(checked, 3);
}

// Views of one place look alike to the built-in image embedder; views of different rooms
// do not (the simulator's images depend on the place).
TEST(SimRenderTest, ViewsOfOnePlaceLookMoreAlikeThanViewsOfDifferentRooms) {
  const House h = TestHouse(2);
  std::vector<std::vector<float>> room_views;
  double same = 0, different = 0;
  int n_same = 0, n_diff = 0;
  for (const Room& r : h.rooms) {
    const Vector2d at = FreeIn(h, r);
    const auto a = server::EmbedImage(RenderView(h, at, 0.3, {}).bgr);
    const auto b = server::EmbedImage(RenderView(h, at + Vector2d(0.2, 0.1), 0.45, {}).bgr);
    ASSERT_TRUE(a.ok() && b.ok());
    same += Cosine(a->values, b->values);
    ++n_same;
    room_views.push_back(a->values);
  }
  for (size_t i = 0; i < room_views.size(); ++i) {
    for (size_t j = i + 1; j < room_views.size(); ++j) {
      different += Cosine(room_views[i], room_views[j]);
      ++n_diff;
    }
  }
  EXPECT_GT(same / n_same, different / n_diff + 0.05)
      << "same place " << same / n_same << ", different rooms " << different / n_diff;
}

// The detector's colour errors follow the documented model: more with distance.
TEST(SimNoiseTest, ColourErrorsGrowWithDistanceAsTheModelSays) {
  House h = TestHouse(3);
  const NoiseModel noise;
  // A large object and free floor in front of it.
  for (const Object& o : h.objects) {
    const Category* c = FindCategory(o.category);
    if (c->width < 1.0 || c->height < 0.7) continue;
    const Vector2d centre = o.centre();
    const Room& r = h.rooms[static_cast<size_t>(o.room)];
    const Vector2d inward = (Centre(r) - centre).normalized();
    std::vector<double> error_rate;
    for (double d : {1.0, 3.0}) {
      const Vector2d at = centre + (d + 0.5 * c->depth) * inward;
      if (!h.Free(at) || h.RoomAt(at) != r.index) break;
      const Vector2d to = centre - at;
      SimRobot robot(h, at, std::atan2(to.y(), to.x()), 5);
      int seen = 0, wrong = 0;
      for (int i = 0; i < 400; ++i) {
        for (const agent::Detection& det : robot.Sense().detections) {
          if (det.category != o.category) continue;
          ++seen;
          wrong += det.colour != o.colour;
        }
      }
      if (seen < 100) break;
      error_rate.push_back(static_cast<double>(wrong) / seen);
      const double expected = noise.colour_error_base + noise.colour_error_per_m * d;
      EXPECT_NEAR(error_rate.back(), expected, 0.08) << o.category << " at " << d << " m";
    }
    if (error_rate.size() == 2) {
      EXPECT_GT(error_rate[1], error_rate[0]);
      return;
    }
  }
  FAIL() << "no object to test against";
}

TEST(SimMotionTest, TheRobotNeverEntersAnObstacleAndTheBumperSaysSo) {
  const House h = TestHouse(4);
  SimRobot robot(h, FreeIn(h, h.rooms[0]), 0.0, 11);
  std::mt19937_64 rng(3);
  int bumps = 0;
  for (int i = 0; i < 400; ++i) {
    const double turn = std::uniform_real_distribution<double>(-1.5, 1.5)(rng);
    const agent::MotionResult m = robot.Move(turn, 0.5);
    bumps += m.bumped;
    ASSERT_TRUE(h.Free(robot.true_position())) << "step " << i;
    EXPECT_LE(m.moved, 0.5 * 1.2);
  }
  EXPECT_GT(bumps, 0) << "a random walk meets walls";
  EXPECT_GT(robot.path_length(), 50.0);
}

TEST(SimGroundTruthTest, GeodesicsAreAtLeastStraightLinesAndFollowFreeFloor) {
  const House h = TestHouse(5);
  const Object& target = h.objects.front();
  const Geodesic geo(h, {{target.min.head<2>(), target.max.head<2>()}}, kSuccessDistance);
  for (const Room& r : h.rooms) {
    const Vector2d from = FreeIn(h, r);
    const double d = geo.DistanceFrom(from);
    ASSERT_TRUE(std::isfinite(d));
    const Vector2d nearest = from.cwiseMax(target.min.head<2>()).cwiseMin(target.max.head<2>());
    EXPECT_GE(d + 0.1, (nearest - from).norm() - kSuccessDistance);
    const auto path = geo.PathFrom(from);
    ASSERT_GE(path.size(), 1u);
    double length = 0;
    for (size_t i = 1; i < path.size(); ++i) {
      length += (path[i] - path[i - 1]).head<2>().norm();
      EXPECT_TRUE(h.Free(path[i].head<2>()));
    }
    EXPECT_NEAR(length, d, 0.1 + 0.1 * d);
  }
}

TEST(SimTaskTest, TasksCarryTheirGroundTruth) {
  const House h = TestHouse(0);
  std::mt19937_64 rng(1);
  for (int i = 0; i < 20; ++i) {
    const SimTask eqa = MakeEqaTask(h, rng);
    ASSERT_EQ(eqa.target_ids.size(), 1u);
    const Object* o = nullptr;
    for (const Object& x : h.objects) {
      if (x.id == eqa.target_ids[0]) o = &x;
    }
    ASSERT_NE(o, nullptr);
    EXPECT_NE(eqa.instruction.find(o->category), std::string::npos);
    if (eqa.category == "attribute recognition") {
      EXPECT_EQ(eqa.answer, o->colour);
    } else {
      EXPECT_EQ(eqa.answer, ToString(h.rooms[static_cast<size_t>(o->room)].type));
    }
  }
  for (const SimTask& t : MakeGoatTasks(h, rng, 3)) {
    ASSERT_FALSE(t.target_ids.empty()) << t.instruction;
    if (t.category == "goat description") {
      EXPECT_EQ(t.target_ids.size(), 1u) << t.instruction;
    }
  }
}

TEST(SimScoreTest, SuccessAndSplByHand) {
  House h = TestHouse(0);
  SimTask goat;
  goat.kind = TaskKind::kGoat;
  goat.target_ids = {h.objects[0].id};
  const Object& o = h.objects[0];
  const Vector2d beside = o.max.head<2>() + Vector2d(0.5, 0);  // 0.5 m from its footprint
  TaskScore s = Score(h, goat, 4.0, 8.0, beside, true, "");
  EXPECT_TRUE(s.success);
  EXPECT_DOUBLE_EQ(s.spl, 0.5);  // 4 / max(4, 8)
  s = Score(h, goat, 4.0, 3.0, beside, true, "");
  EXPECT_DOUBLE_EQ(s.spl, 1.0) << "a path shorter than l_gt (the robot started inside) caps at 1";
  s = Score(h, goat, 4.0, 8.0, beside, false, "");
  EXPECT_FALSE(s.success) << "not stopped";
  EXPECT_EQ(s.spl, 0.0);
  s = Score(h, goat, 4.0, 8.0, o.max.head<2>() + Vector2d(1.5, 0), true, "");
  EXPECT_FALSE(s.success) << "1.5 m off";

  SimTask eqa = goat;
  eqa.kind = TaskKind::kEqa;
  eqa.answer = "red";
  s = Score(h, eqa, 5.0, 10.0, beside, true, " Red ");
  EXPECT_TRUE(s.correct);
  EXPECT_DOUBLE_EQ(s.answer_spl, 0.5);
  s = Score(h, eqa, 5.0, 10.0, beside, true, "blue");
  EXPECT_FALSE(s.correct);
  EXPECT_DOUBLE_EQ(s.spl, 0.5);
  EXPECT_EQ(s.answer_spl, 0.0);
  s = Score(h, eqa, 5.0, 10.0, beside, false, "");
  EXPECT_FALSE(s.answered);
  EXPECT_EQ(s.spl, 0.0) << "an unanswered question scores SPL 0";
  s = Score(h, goat, 0.0, 0.0, beside, true, "");
  EXPECT_DOUBLE_EQ(s.spl, 1.0) << "started at the goal and stayed";
}

TEST(SimFleetTest, RobotsTakeTurnsInEachHouse) {
  FleetOptions o;
  o.robots = 2;
  o.test_houses = 3;
  o.episodes_per_house = 3;
  const auto rounds = Schedule(o, Split::kTest);
  ASSERT_EQ(rounds.size(), 3u);
  for (int house = 0; house < 3; ++house) {
    std::set<std::string> robots;
    for (const RoundPlan& r : rounds) {
      for (const auto& plans : r.per_robot) {
        for (const EpisodePlan& p : plans) {
          if (p.house_id == HouseId(Split::kTest, house)) robots.insert(p.robot_id);
        }
      }
    }
    EXPECT_EQ(robots.size(), 2u) << "house " << house << " is visited by both robots";
  }
  // A house's history is in time order whichever robot runs which episode: each episode's
  // clock starts an hour after the one before, and the plan file keeps it.
  o.clock_epoch_ns = 1797500000LL * 1000000000;
  for (const RoundPlan& r : Schedule(o, Split::kTest)) {
    for (const auto& plans : r.per_robot) {
      for (const EpisodePlan& p : plans) {
        EXPECT_EQ(p.start_ns, o.clock_epoch_ns + p.episode * kEpisodeSpacingNs) << p.house_id;
        auto back = PlanFromJson(ToJson(p));
        ASSERT_TRUE(back.ok()) << back.status().ToString();
        EXPECT_EQ(back->start_ns, p.start_ns);
      }
    }
  }
  const sim::Estimate e = MeanCi({0.5, 0.7, 0.6, 0.4, 0.8});
  EXPECT_NEAR(e.mean, 0.6, 1e-12);
  EXPECT_NEAR(e.half_width, 2.776 * std::sqrt(0.025) / std::sqrt(5.0), 1e-3);
}

// A subtask's record keeps, beside what stood at each goal memory recalled, where that goal
// was, so that a stale recall can be traced to the instance it came from.
TEST(SimReportTest, ARecordKeepsItsRecalledGoalsAndWhatStoodThere) {
  SubtaskReport r;
  r.plan.house_id = "test-00";
  r.episode_id = "test-00-e1-goat";
  r.task.instruction = "Find the sofa.";
  r.score.shortest = std::numeric_limits<double>::infinity();
  r.recall_truth = {"there", "nothing"};
  r.recall_goals = {{1.25, -3.5}, {4.0, 0.75}};
  auto back = ReportFromJson(ToJson(r));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->recall_truth, r.recall_truth);
  EXPECT_EQ(back->recall_goals, r.recall_goals);
  EXPECT_TRUE(std::isinf(back->score.shortest));
  // Records written before goals were kept still read, without them.
  nlohmann::json old = ToJson(r);
  old.erase("recall_goals");
  back = ReportFromJson(old);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(back->recall_goals.empty());
}

// A robot's or himmd's failure is quoted from the end of its log: the last lines, or all of
// a shorter log (which an earlier version returned empty).
TEST(TailLinesTest, TheLastLinesOrAllOfAShorterText) {
  EXPECT_EQ(TailLines("a\nb\nc\n", 2), "b\nc\n");
  EXPECT_EQ(TailLines("a\nb\nc", 2), "b\nc");
  EXPECT_EQ(TailLines("himm-sim: waiting for himmd: UNAVAILABLE\n", 12),
            "himm-sim: waiting for himmd: UNAVAILABLE\n");
  EXPECT_EQ(TailLines("one\ntwo\n", 12), "one\ntwo\n");
  EXPECT_EQ(TailLines("", 3), "");
  EXPECT_EQ(TailLines("a\nb\n", 0), "");
}

}  // namespace
}  // namespace sim_test
}  // namespace himm::sim
