// himmd's live views as RViz reads them: a plain DDS subscriber of nav_msgs/OccupancyGrid and
// visualization_msgs/MarkerArray on /himm/views/<env>/..., RELIABLE and TRANSIENT_LOCAL as
// RViz's map display subscribes, appearing after the environment was stored: himmd starts
// publishing on seeing it, the views are what GetMap and ListObjects say, and a new episode
// in the environment brings a new map.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "../unit/test_util.h"
#include "harness.h"
#include "himm/wire/ros_views.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "ros2/visualization_msgsPubSubTypes.h"
#include "topic_reader.h"

namespace himm::testing {
namespace ros_views_test {
namespace {

using Grid = TopicReader<nav_msgs::msg::OccupancyGrid, nav_msgs::msg::OccupancyGridPubSubType>;
using Markers = TopicReader<visualization_msgs::msg::MarkerArray,
                            visualization_msgs::msg::MarkerArrayPubSubType>;

class RosViewsTest : public ServedTest {
 protected:
  void Ingest(const std::string& episode, int steps) {
    const std::string dir = tmp_.file(episode);
    MakeEpisode(dir,
                {"--steps", std::to_string(steps), "--episode-id", episode, "--env", "flat-3"});
    auto ingested = Ctl({"ingest", dir, "--no-progress"});
    ASSERT_EQ(ingested.exit_code, 0) << ingested.err;
  }

  // The map GetMap gives of `episode`, with its cells.
  MapView MapOf(const std::string& episode) {
    MapRequest r;
    r.include_grid = true;
    auto map = client_->GetMap(episode, r);
    EXPECT_TRUE(map.ok()) << map.status().ToString();
    return map.ok() ? *map : MapView{};
  }

  static void ExpectGridIs(const nav_msgs::msg::OccupancyGrid& grid, const MapView& map) {
    EXPECT_EQ(grid.header().frame_id(), "map");
    EXPECT_EQ(grid.info().width(), map.width);
    EXPECT_EQ(grid.info().height(), map.height);
    EXPECT_FLOAT_EQ(grid.info().resolution(), static_cast<float>(map.cell_size));
    EXPECT_DOUBLE_EQ(grid.info().origin().position().x(), map.origin.x());
    EXPECT_DOUBLE_EQ(grid.info().origin().position().y(), map.origin.y());
    ASSERT_EQ(grid.data().size(), map.cells.size());
    for (size_t i = 0; i < map.cells.size(); ++i) {
      const int8_t want = map.cells[i] == 1 ? 0 : map.cells[i] == 2 ? 100 : -1;
      ASSERT_EQ(grid.data()[i], want) << "cell " << i;
    }
  }
};

TEST_F(RosViewsTest, AReaderOfAnEnvironmentsViewsGetsItsMapAndObjectsAndTheirChanges) {
  Ingest("ep-first", 6);
  const MapView first = MapOf("ep-first");
  ASSERT_GT(first.width, 0u);
  EXPECT_EQ(wire::RosNameToken("flat-3"), "flat_3");

  const auto qos = wire::TopicReaderQos(1);  // RELIABLE, TRANSIENT_LOCAL, as RViz's map
  Grid grid(dds_, "rt/himm/views/flat_3/map", qos);
  Markers markers(dds_, "rt/himm/views/flat_3/objects", qos);
  auto grids = grid.WaitFor(1, 20000);
  ASSERT_GE(grids.size(), 1u) << TailLines(server_->Log(), 30);
  ExpectGridIs(grids[0], first);
  EXPECT_NE(server_->Log().find("event=view_published environment=flat-3"), std::string::npos);

  auto arrays = markers.WaitFor(1, 20000);
  ASSERT_GE(arrays.size(), 1u) << TailLines(server_->Log(), 30);
  ObjectFilter filter;
  filter.environment_id = "flat-3";
  auto objects = client_->ListObjects(filter);
  ASSERT_TRUE(objects.ok()) << objects.status().ToString();
  ASSERT_FALSE(objects->objects.empty()) << "the rendered room's objects";
  ASSERT_EQ(arrays[0].markers().size(), 2 * objects->objects.size()) << "a box and a label each";
  for (size_t i = 0; i < objects->objects.size(); ++i) {
    const ObjectReport& r = objects->objects[i];
    const visualization_msgs::msg::Marker& box = arrays[0].markers()[2 * i];
    EXPECT_EQ(box.ns(), "himm_objects");
    EXPECT_EQ(box.id(), static_cast<int32_t>(r.instance.id));
    EXPECT_NEAR(box.pose().position().x(), r.instance.box.centre().x(), 1e-9);
    const std::string& text = arrays[0].markers()[2 * i + 1].text();
    EXPECT_NE(text.find(r.instance.label), std::string::npos) << text;
  }

  // A later episode of the environment is its latest: its map comes next, and nothing is
  // sent again while nothing changes.
  Ingest("ep-second", 12);
  const MapView second = MapOf("ep-second");
  grids = grid.WaitFor(2, 20000);
  ASSERT_EQ(grids.size(), 2u) << TailLines(server_->Log(), 30);
  ExpectGridIs(grids[1], second);
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // two periods
  EXPECT_EQ(grid.WaitFor(3, 0).size(), 2u) << "an unchanged map is not sent again";
}

TEST_F(RosViewsTest, AReaderOfAnUnknownEnvironmentGetsNothingAndHimmdSaysWhy) {
  Ingest("ep-first", 3);
  Grid grid(dds_, "rt/himm/views/no_such_place/map", wire::TopicReaderQos(1));
  for (int i = 0; i < 100 && server_->Log().find("event=view_unknown") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_NE(server_->Log().find("event=view_unknown topic=rt/himm/views/no_such_place"),
            std::string::npos)
      << TailLines(server_->Log(), 30);
  EXPECT_TRUE(grid.WaitFor(1, 500).empty());
  // himmd goes on serving.
  EXPECT_TRUE(client_->GetEpisode("ep-first").ok());
}

}  // namespace
}  // namespace ros_views_test
}  // namespace himm::testing
