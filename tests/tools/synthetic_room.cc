#include "synthetic_room.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "himm/common/image_codec.h"

#include <cmath>
#include <optional>

namespace himm::testing {
namespace {

using Eigen::Vector3d;

// Slab intersection of the ray o + t d with an axis-aligned box; the entry t, if any.
std::optional<double> HitBox(const Vector3d& o, const Vector3d& d, const RoomObject& b) {
  double t0 = 1e-6, t1 = 1e9;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (o[i] < b.min[i] || o[i] > b.max[i]) return std::nullopt;
      continue;
    }
    double a = (b.min[i] - o[i]) / d[i], c = (b.max[i] - o[i]) / d[i];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
  }
  if (t0 > t1) return std::nullopt;
  return t0;
}

// Exit t of the ray from inside the room, and which face it leaves through (0..5).
std::pair<double, int> HitRoom(const Vector3d& o, const Vector3d& d) {
  double best = 1e9;
  int face = 0;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) continue;
    const double t = ((d[i] > 0 ? kRoomMax[i] : kRoomMin[i]) - o[i]) / d[i];
    if (t > 0 && t < best) {
      best = t;
      face = 2 * i + (d[i] > 0 ? 1 : 0);
    }
  }
  return {best, face};
}

cv::Vec3b WallColour(int face, const Vector3d& p) {
  static const cv::Vec3b kFaces[6] = {{60, 180, 60},  {200, 200, 60}, {60, 140, 220},
                                      {180, 60, 180}, {90, 90, 90},   {230, 230, 230}};
  const int checker =
      (static_cast<int>(std::floor(p.x() * 2)) + static_cast<int>(std::floor(p.y() * 2)) +
       static_cast<int>(std::floor(p.z() * 2))) &
      1;
  cv::Vec3b c = kFaces[face];
  if (checker) c = cv::Vec3b(c[0] * 3 / 4, c[1] * 3 / 4, c[2] * 3 / 4);
  return c;
}

}  // namespace

const std::vector<RoomObject>& RoomObjects() {
  static const std::vector<RoomObject> kObjects = {
      {{5.2, 3.2, 0.0}, {6.0, 4.0, 1.8}, {40, 40, 200}, "refrigerator"},
      {{0.0, 0.8, 0.0}, {0.9, 2.6, 0.8}, {170, 90, 40}, "sofa"},
  };
  return kObjects;
}

RoomView RenderRoom(const Pose& pose, const Intrinsics& k) {
  return RenderRoom(pose, k, RoomObjects());
}

RoomView RenderRoom(const Pose& pose, const Intrinsics& k, const std::vector<RoomObject>& objects) {
  const int w = static_cast<int>(k.width), h = static_cast<int>(k.height);
  const Eigen::Matrix3d r = pose.orientation.toRotationMatrix();
  const Vector3d& c = pose.position;
  RoomView view{cv::Mat(h, w, CV_8UC3), cv::Mat(h, w, CV_32FC1), {}};
  for (size_t i = 0; i < objects.size(); ++i)
    view.masks.emplace_back(cv::Mat::zeros(h, w, CV_8UC1));
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const Vector3d ray_cam((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1.0);
      const Vector3d d = r * ray_cam;
      auto [t, face] = HitRoom(c, d);
      cv::Vec3b colour = WallColour(face, c + t * d);
      int hit = -1;
      for (size_t i = 0; i < objects.size(); ++i) {
        if (auto tb = HitBox(c, d, objects[i]); tb && *tb < t) {
          t = *tb;
          colour = objects[i].colour;
          hit = static_cast<int>(i);
        }
      }
      if (hit >= 0) view.masks[static_cast<size_t>(hit)].at<uint8_t>(v, u) = 255;
      view.bgr.at<cv::Vec3b>(v, u) = colour;
      view.depth.at<float>(v, u) = static_cast<float>(t);  // ray_cam.z == 1: t is z-depth
    }
  }
  return view;
}

std::vector<Region> PerfectDetections(const RoomView& view, const std::vector<RoomObject>& objects,
                                      int min_box_area) {
  std::vector<Region> out;
  for (size_t i = 0; i < objects.size() && i < view.masks.size(); ++i) {
    const cv::Rect box = cv::boundingRect(view.masks[i]);
    if (box.area() < min_box_area) continue;
    Region region;
    region.label = objects[i].label;
    region.score = 0.9f;
    region.box = {static_cast<float>(box.x), static_cast<float>(box.y),
                  static_cast<float>(box.width), static_cast<float>(box.height)};
    cv::imencode(".png", view.masks[i], region.mask_png);
    out.push_back(std::move(region));
  }
  return out;
}

Observation RoomObservation(const std::string& episode_id, uint32_t step, int64_t stamp_ns,
                            const Pose& pose, const Intrinsics& k,
                            const std::vector<RoomObject>& objects, int min_box_area,
                            RoomView* view) {
  RoomView rendered = RenderRoom(pose, k, objects);
  Observation o;
  o.episode_id = episode_id;
  o.step = step;
  o.stamp_ns = stamp_ns;
  o.pose = pose;
  o.intrinsics = k;
  o.rgb = *EncodeRgb(rendered.bgr, ImageEncoding::kJpeg);
  o.depth = *EncodeDepth(rendered.depth, ImageEncoding::kPng16Mm);
  o.regions = PerfectDetections(rendered, objects, min_box_area);
  if (view != nullptr) *view = std::move(rendered);
  return o;
}

}  // namespace himm::testing
