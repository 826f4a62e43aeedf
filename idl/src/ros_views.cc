#include "himm/wire/ros_views.h"

#include <algorithm>
#include <cctype>

namespace himm::wire {
namespace {

std_msgs::msg::ColorRGBA Colour(float r, float g, float b, float a) {
  std_msgs::msg::ColorRGBA c;
  c.r(r);
  c.g(g);
  c.b(b);
  c.a(a);
  return c;
}

}  // namespace

std_msgs::msg::Header RosHeaderAt(int64_t stamp_ns, const std::string& frame) {
  std_msgs::msg::Header h;
  h.stamp().sec(static_cast<int32_t>(stamp_ns / 1'000'000'000));
  h.stamp().nanosec(static_cast<uint32_t>(stamp_ns % 1'000'000'000));
  h.frame_id(frame);
  return h;
}

geometry_msgs::msg::Pose RosPose(const Pose& p) {
  geometry_msgs::msg::Pose m;
  m.position().x(p.position.x());
  m.position().y(p.position.y());
  m.position().z(p.position.z());
  m.orientation().w(p.orientation.w());
  m.orientation().x(p.orientation.x());
  m.orientation().y(p.orientation.y());
  m.orientation().z(p.orientation.z());
  return m;
}

nav_msgs::msg::OccupancyGrid ToOccupancyGrid(const MapView& map, const std::string& frame,
                                             int64_t stamp_ns) {
  nav_msgs::msg::OccupancyGrid grid;
  grid.header(RosHeaderAt(stamp_ns, frame));
  grid.info().map_load_time(grid.header().stamp());
  grid.info().resolution(static_cast<float>(map.cell_size));
  grid.info().width(map.width);
  grid.info().height(map.height);
  grid.info().origin().position().x(map.origin.x());
  grid.info().origin().position().y(map.origin.y());
  grid.info().origin().orientation().w(1);
  std::vector<int8_t> data(map.cells.size());
  std::transform(map.cells.begin(), map.cells.end(), data.begin(), [](uint8_t c) -> int8_t {
    return c == 1 ? 0 : c == 2 ? 100 : -1;
  });
  grid.data(std::move(data));
  return grid;
}

visualization_msgs::msg::MarkerArray ToMarkerArray(const std::vector<ObjectReport>& objects,
                                                   const std::string& frame, int64_t stamp_ns) {
  constexpr int32_t kCube = 1, kText = 9;
  visualization_msgs::msg::MarkerArray array;
  for (const ObjectReport& r : objects) {
    const ObjectInstance& o = r.instance;
    visualization_msgs::msg::Marker box;
    box.header(RosHeaderAt(stamp_ns, frame));
    box.ns("himm_objects");
    box.id(static_cast<int32_t>(o.id));
    box.type(kCube);
    const Eigen::Vector3d size = (o.box.max - o.box.min).cwiseMax(0.05);
    box.pose(RosPose({o.box.centre(), Eigen::Quaterniond::Identity()}));
    box.scale().x(size.x());
    box.scale().y(size.y());
    box.scale().z(size.z());
    box.color(r.state == ObjectState::kPresent  ? Colour(0.1f, 0.8f, 0.2f, 0.5f)
              : r.state == ObjectState::kAbsent ? Colour(0.9f, 0.1f, 0.1f, 0.5f)
                                                : Colour(0.6f, 0.6f, 0.6f, 0.5f));
    visualization_msgs::msg::Marker label = box;
    label.ns("himm_labels");
    label.type(kText);
    label.pose().position().z(o.box.max.z() + 0.15);
    label.scale().x(0);
    label.scale().y(0);
    label.scale().z(0.15);
    label.color(Colour(1, 1, 1, 1));
    std::string text;
    for (const std::string& a : o.attributes) text += a + " ";
    label.text(text + o.label + " (" + std::string(ToString(r.state)) + ")");
    array.markers().push_back(std::move(box));
    array.markers().push_back(std::move(label));
  }
  return array;
}

std::string RosNameToken(std::string_view environment_id) {
  std::string out;
  for (const char c : environment_id) {
    if (std::isalnum(static_cast<unsigned char>(c)) != 0 && static_cast<unsigned char>(c) < 128) {
      out += c;
    } else if (!out.empty() && out.back() != '_') {
      out += '_';
    }
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  if (out.empty()) return "_";
  if (std::isdigit(static_cast<unsigned char>(out.front())) != 0) out = "env_" + out;
  return out;
}

}  // namespace himm::wire
