#include "himm/sim/world.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "himm/common/camera.h"
#include "himm/common/grid_path.h"
#include "himm/common/image_cv.h"

namespace himm::sim {
namespace {

using Eigen::Vector2d;

constexpr double kInf = std::numeric_limits<double>::infinity();

// Horizontal distance along the unit direction `dir` from `o` to the first wall cell.
double CastWall(const House& h, const Vector2d& o, const Vector2d& dir, double max_s) {
  const double cell = h.options.grid_cell;
  cv::Point c = h.CellOf(o);
  const int step_x = dir.x() > 0 ? 1 : -1, step_y = dir.y() > 0 ? 1 : -1;
  const double next_x = (c.x + (step_x > 0 ? 1 : 0)) * cell,
               next_y = (c.y + (step_y > 0 ? 1 : 0)) * cell;
  double t_max_x = std::abs(dir.x()) < 1e-12 ? kInf : (next_x - o.x()) / dir.x();
  double t_max_y = std::abs(dir.y()) < 1e-12 ? kInf : (next_y - o.y()) / dir.y();
  const double dt_x = std::abs(dir.x()) < 1e-12 ? kInf : cell / std::abs(dir.x());
  const double dt_y = std::abs(dir.y()) < 1e-12 ? kInf : cell / std::abs(dir.y());
  double s = 0;
  const cv::Mat& walls = h.walls();
  while (s < max_s) {
    if (c.x < 0 || c.y < 0 || c.x >= walls.cols || c.y >= walls.rows) return s;
    if (walls.at<uint8_t>(c)) return s;
    if (t_max_x < t_max_y) {
      s = t_max_x;
      t_max_x += dt_x;
      c.x += step_x;
    } else {
      s = t_max_y;
      t_max_y += dt_y;
      c.y += step_y;
    }
  }
  return max_s;
}

// Entry and exit distances of a 2D ray through an axis-aligned rectangle.
bool Slab2D(const Vector2d& o, const Vector2d& d, const Vector2d& lo, const Vector2d& hi,
            double* s_in, double* s_out) {
  double t0 = 0, t1 = kInf;
  for (int i = 0; i < 2; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (o[i] < lo[i] || o[i] > hi[i]) return false;
      continue;
    }
    double a = (lo[i] - o[i]) / d[i], b = (hi[i] - o[i]) / d[i];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  *s_in = t0;
  *s_out = t1;
  return t0 <= t1;
}

cv::Vec3b Scale(cv::Vec3b c, double f) {
  return {cv::saturate_cast<uint8_t>(c[0] * f), cv::saturate_cast<uint8_t>(c[1] * f),
          cv::saturate_cast<uint8_t>(c[2] * f)};
}

cv::Vec3b ColourOf(const std::string& name) {
  for (const ColourName& c : Colours()) {
    if (c.name == name) return c.bgr;
  }
  return {128, 128, 128};
}

// Look-alike categories a detector confuses.
std::string LookAlike(const std::string& category, std::mt19937_64& rng) {
  static const std::pair<std::string_view, std::string_view> kPairs[] = {
      {"sofa", "armchair"},      {"armchair", "office chair"},
      {"desk", "dining table"},  {"dining table", "coffee table"},
      {"wardrobe", "bookshelf"}, {"nightstand", "laundry basket"},
      {"sink", "toilet"},        {"bathtub", "bed"},
      {"tv", "bookshelf"},       {"stove", "dining table"},
      {"towel", "backpack"},     {"plant", "backpack"},
  };
  std::vector<std::string_view> options;
  for (const auto& [a, b] : kPairs) {
    if (a == category) options.push_back(b);
    if (b == category) options.push_back(a);
  }
  if (options.empty()) {
    const auto& cats = Categories();
    return std::string(cats[std::uniform_int_distribution<size_t>(0, cats.size() - 1)(rng)].name);
  }
  return std::string(options[std::uniform_int_distribution<size_t>(0, options.size() - 1)(rng)]);
}

std::string OtherColour(const std::string& colour, std::mt19937_64& rng) {
  const auto& all = Colours();
  for (;;) {
    const auto& c = all[std::uniform_int_distribution<size_t>(0, all.size() - 1)(rng)];
    if (c.name != colour) return std::string(c.name);
  }
}

double Gauss(std::mt19937_64& rng, double sigma) {
  return sigma <= 0 ? 0.0 : std::normal_distribution<double>(0, sigma)(rng);
}
double Uniform01(std::mt19937_64& rng) { return std::uniform_real_distribution<double>(0, 1)(rng); }

}  // namespace

Pose CameraPose(const Vector2d& xy, double yaw, double mount_height) {
  return LevelCamera(Eigen::Vector3d(xy.x(), xy.y(), mount_height), yaw);
}

Intrinsics CameraIntrinsics(const CameraSpec& spec) {
  return PinholeIntrinsics(spec.width, spec.height, spec.hfov_deg);
}

namespace {

// An object whose footprint the ray of one image column crosses before the wall, between
// ranges s_in and s_out along the floor.
struct Crossing {
  int index;
  double s_in, s_out;
};

enum class Surface { kWall, kFloor, kCeiling, kObjectSide, kObjectTop };

// What the pixel of one image row sees along its column's ray.
struct Sight {
  double t;      // z-depth (m)
  int hit = -1;  // the object seen, or -1
  Surface surface = Surface::kWall;
};

// The nearest of wall, floor, ceiling and the crossed objects for the row of slope `yr`
// (height z = cz - yr t), where the wall is at floor range `s_wall` and `norm` turns floor
// ranges into z-depths; `z_wall` is the height at which the ray meets the wall.
Sight NearestSurface(const House& house, const std::vector<Crossing>& crossings, double yr,
                     double cz, double s_wall, double norm, double z_wall) {
  Sight sight{s_wall / norm};
  if (z_wall < 0) {
    sight = {cz / yr, -1, Surface::kFloor};
  } else if (z_wall > house.wall_height) {
    sight = {(house.wall_height - cz) / -yr, -1, Surface::kCeiling};
  }
  for (const Crossing& c : crossings) {
    const double height = house.objects[static_cast<size_t>(c.index)].max.z();
    double lo = c.s_in / norm, hi = c.s_out / norm;
    if (std::abs(yr) < 1e-9) {
      if (cz > height) continue;
    } else if (yr > 0) {
      lo = std::max(lo, (cz - height) / yr);
      hi = std::min(hi, cz / yr);
    } else {
      hi = std::min(hi, (height - cz) / -yr);
    }
    if (lo <= hi && lo < sight.t) {
      sight = {lo, c.index, lo > c.s_in / norm + 1e-9 ? Surface::kObjectTop : Surface::kObjectSide};
    }
  }
  return sight;
}

// The colour of what `sight` sees at floor point `p`: walls striped by their room, floors
// tiled, object sides shaded by the way they face.
cv::Vec3b SurfaceColour(const House& house, const Sight& sight, const Vector2d& p,
                        const std::optional<int>& wall_room, const Vector2d& wall_point,
                        double z_wall) {
  cv::Vec3b colour;
  switch (sight.surface) {
    case Surface::kWall: {
      const Room* r = wall_room ? &house.rooms[static_cast<size_t>(*wall_room)] : nullptr;
      colour = r ? r->wall_bgr : cv::Vec3b(190, 190, 190);
      const double period = r ? r->stripe_period : 0.5;
      const double along = wall_point.x() + wall_point.y();
      if (std::fmod(along + 100.0, period) < period / 2) colour = Scale(colour, 0.82);
      if (z_wall < 0.9) colour = Scale(colour, 0.7);
      break;
    }
    case Surface::kFloor: {
      const auto room = house.RoomAt(p);
      const Room* r = room ? &house.rooms[static_cast<size_t>(*room)] : nullptr;
      colour = r ? r->floor_bgr : cv::Vec3b(120, 120, 120);
      const double tile = r ? r->tile : 0.4;
      const int checker = (static_cast<int>(std::floor(p.x() / tile)) +
                           static_cast<int>(std::floor(p.y() / tile))) &
                          1;
      if (checker) colour = Scale(colour, 0.85);
      break;
    }
    case Surface::kCeiling:
      colour = cv::Vec3b(225, 225, 225);
      break;
    case Surface::kObjectSide:
    case Surface::kObjectTop: {
      const Object& o = house.objects[static_cast<size_t>(sight.hit)];
      colour = ColourOf(o.colour);
      if (sight.surface == Surface::kObjectTop) {
        colour = Scale(colour, 1.15);
      } else {
        // Faces facing x look darker than faces facing y.
        const bool x_face = std::min(std::abs(p.x() - o.min.x()), std::abs(p.x() - o.max.x())) <
                            std::min(std::abs(p.y() - o.min.y()), std::abs(p.y() - o.max.y()));
        colour = Scale(colour, x_face ? 0.78 : 0.95);
      }
      break;
    }
  }
  return Scale(colour, std::max(0.7, 1.0 - 0.03 * sight.t));  // light falls off with range
}

}  // namespace

RenderedView RenderView(const House& house, const Vector2d& xy, double yaw,
                        const CameraSpec& spec) {
  const Intrinsics k = CameraIntrinsics(spec);
  const int w = spec.width, h = spec.height;
  RenderedView view{cv::Mat(h, w, CV_8UC3), cv::Mat::zeros(h, w, CV_32FC1),
                    cv::Mat(h, w, CV_16SC1, cv::Scalar(-1))};
  const Vector2d fwd(std::cos(yaw), std::sin(yaw)), right(std::sin(yaw), -std::cos(yaw));
  const double cz = spec.mount_height;
  std::vector<Crossing> crossings;
  for (int u = 0; u < w; ++u) {
    const double xr = (u + 0.5 - k.cx) / k.fx;
    const Vector2d dh = fwd + xr * right;
    const double norm = dh.norm();
    const Vector2d dir = dh / norm;
    const double s_wall = CastWall(house, xy, dir, 30.0);
    const Vector2d wall_point = xy + s_wall * dir;
    const auto wall_room = house.RoomAt(xy + std::max(0.0, s_wall - 0.03) * dir);
    crossings.clear();
    for (size_t i = 0; i < house.objects.size(); ++i) {
      const Object& o = house.objects[i];
      double s_in = 0, s_out = 0;
      if (Slab2D(xy, dir, o.min.head<2>(), o.max.head<2>(), &s_in, &s_out) && s_in < s_wall) {
        crossings.push_back({static_cast<int>(i), s_in, s_out});
      }
    }
    for (int v = 0; v < h; ++v) {
      const double yr = (v + 0.5 - k.cy) / k.fy;
      const double z_wall = cz - yr * (s_wall / norm);
      const Sight sight = NearestSurface(house, crossings, yr, cz, s_wall, norm, z_wall);
      const Vector2d p = xy + sight.t * dh;
      view.bgr.at<cv::Vec3b>(v, u) = SurfaceColour(house, sight, p, wall_room, wall_point, z_wall);
      view.depth_m.at<float>(v, u) = sight.t <= spec.max_range ? static_cast<float>(sight.t) : 0.0f;
      view.object_id.at<int16_t>(v, u) = static_cast<int16_t>(sight.hit);
    }
  }
  return view;
}

Geodesic::Geodesic(const House& house, const std::vector<std::pair<Vector2d, Vector2d>>& boxes,
                   double radius)
    : house_(house) {
  const cv::Mat& inflated = house.inflated();
  cv::Mat cost(inflated.size(), CV_32FC1);
  std::vector<cv::Point> sources;
  for (int y = 0; y < cost.rows; ++y) {
    for (int x = 0; x < cost.cols; ++x) {
      const bool free = inflated.at<uint8_t>(y, x) == 0;
      cost.at<float>(y, x) = free ? 1.0f : std::numeric_limits<float>::infinity();
      if (!free) continue;
      const Vector2d c = house.CentreOf({x, y});
      for (const auto& [lo, hi] : boxes) {
        if ((c.cwiseMax(lo).cwiseMin(hi) - c).norm() <= radius) {
          sources.push_back({x, y});
          break;
        }
      }
    }
  }
  field_ = DistanceField(cost, sources);
}

std::pair<cv::Point, double> Geodesic::Entry(const Vector2d& xy) const {
  // A robot's cell may lie just inside the clearance its centre keeps (localisation, or a
  // point given by hand): then the best reachable cell within two cells, plus the step to it.
  const cv::Point c = house_.CellOf(xy);
  cv::Point best = c;
  double best_d = kInf;
  for (int dy = -2; dy <= 2; ++dy) {
    for (int dx = -2; dx <= 2; ++dx) {
      const cv::Point n(c.x + dx, c.y + dy);
      if (!OnGrid(field_, n)) continue;
      const double d = field_.at<float>(n) + std::hypot(dx, dy);
      if (d < best_d) {
        best_d = d;
        best = n;
      }
    }
  }
  if (OnGrid(field_, c) && std::isfinite(field_.at<float>(c))) return {c, field_.at<float>(c)};
  return {best, best_d};
}

double Geodesic::DistanceFrom(const Vector2d& xy) const {
  return Entry(xy).second * house_.options.grid_cell;
}

std::vector<Eigen::Vector3d> Geodesic::PathFrom(const Vector2d& xy) const {
  std::vector<Eigen::Vector3d> out;
  out.emplace_back(xy.x(), xy.y(), 0);
  for (const cv::Point& c : DescendField(field_, Entry(xy).first)) {
    const Vector2d p = house_.CentreOf(c);
    out.emplace_back(p.x(), p.y(), 0);
  }
  return out;
}

SimRobot::SimRobot(const House& house, Vector2d xy, double yaw, uint64_t seed, CameraSpec camera,
                   NoiseModel noise)
    : house_(house), xy_(xy), yaw_(yaw), rng_(seed), camera_(camera), noise_(noise) {
  trajectory_.push_back(xy_);
}

agent::Frame SimRobot::Sense() {
  clock_ns_ += 500'000'000;  // a frame every half second of simulated time
  const RenderedView view = RenderView(house_, xy_, yaw_, camera_);
  agent::Frame f;
  f.stamp_ns = clock_ns_;
  f.intrinsics = CameraIntrinsics(camera_);

  // In this order, which fixes the random sequence: noise, detections, false detections,
  // the place classifier.
  AddSensorNoise(view, f);
  DetectObjects(view, f);
  AddFalseDetections(f);
  ClassifyRoom(f);
  return f;
}

// Localisation drift (AR(1)), depth noise growing with range, colour noise.
void SimRobot::AddSensorNoise(const RenderedView& view, agent::Frame& f) {
  const double a = noise_.localisation_ar;
  // y drawn before x, in statements of their own (as RandomStart in tasks.cc: the same seed
  // must give the same run whichever compiler built it).
  const double drift_y = Gauss(rng_, noise_.position_sigma);
  const double drift_x = Gauss(rng_, noise_.position_sigma);
  position_error_ = a * position_error_ + Vector2d(drift_x, drift_y);
  heading_error_ = a * heading_error_ + Gauss(rng_, noise_.heading_sigma);
  f.pose = CameraPose(xy_ + position_error_, yaw_ + heading_error_, camera_.mount_height);

  f.depth_m = ImageOf(view.depth_m);
  cv::Mat depth = MatOf(f.depth_m);
  for (auto it = depth.begin<float>(); it != depth.end<float>(); ++it) {
    if (*it <= 0) continue;
    const double d = *it;
    const double sigma =
        noise_.depth_sigma_base + noise_.depth_sigma_quadratic * (d - 0.4) * (d - 0.4);
    *it = static_cast<float>(std::max(0.05, d + Gauss(rng_, sigma)));
  }
  cv::Mat noise(view.bgr.size(), CV_16SC3);
  cv::randn(noise, 0, noise_.rgb_sigma);
  cv::Mat bgr16, bgr;
  view.bgr.convertTo(bgr16, CV_16SC3);
  bgr16 += noise;
  bgr16.convertTo(bgr, CV_8UC3);
  f.bgr = ImageOf(bgr);
}

// Detections of the visible objects: more likely near and large, sometimes mislabelled or
// with the wrong colour, boxes jittered.
void SimRobot::DetectObjects(const RenderedView& view, agent::Frame& f) {
  struct Seen {
    int pixels = 0;
    int x0 = 1 << 20, y0 = 1 << 20, x1 = -1, y1 = -1;
    std::vector<float> depths;
  };
  std::vector<Seen> seen(house_.objects.size());
  for (int v = 0; v < view.object_id.rows; ++v) {
    for (int u = 0; u < view.object_id.cols; ++u) {
      const int id = view.object_id.at<int16_t>(v, u);
      if (id < 0) continue;
      Seen& s = seen[static_cast<size_t>(id)];
      ++s.pixels;
      s.x0 = std::min(s.x0, u);
      s.y0 = std::min(s.y0, v);
      s.x1 = std::max(s.x1, u);
      s.y1 = std::max(s.y1, v);
      s.depths.push_back(view.depth_m.at<float>(v, u));
    }
  }
  for (size_t i = 0; i < seen.size(); ++i) {
    Seen& s = seen[i];
    if (s.pixels < noise_.min_pixels) continue;
    std::nth_element(s.depths.begin(), s.depths.begin() + s.depths.size() / 2, s.depths.end());
    const double d = s.depths[s.depths.size() / 2];
    if (d <= 0) continue;
    const double p = noise_.detect_max *
                     std::clamp((noise_.detect_range - d) / (noise_.detect_range - 1), 0.0, 1.0) *
                     std::min(1.0, static_cast<double>(s.pixels) / noise_.full_pixels);
    if (Uniform01(rng_) >= p) continue;
    const Object& o = house_.objects[i];
    agent::Detection det;
    det.category = Uniform01(rng_) < noise_.label_error ? LookAlike(o.category, rng_) : o.category;
    const double colour_error =
        std::min(noise_.colour_error_max, noise_.colour_error_base + noise_.colour_error_per_m * d);
    det.colour = Uniform01(rng_) < colour_error ? OtherColour(o.colour, rng_) : o.colour;
    det.score = static_cast<float>(std::clamp(
        noise_.score_base - noise_.score_per_m * d + Gauss(rng_, noise_.score_sigma), 0.05, 0.99));
    const double bw = s.x1 - s.x0 + 1, bh = s.y1 - s.y0 + 1;
    const double x0 = std::clamp(s.x0 + Gauss(rng_, 0.05 * bw), 0.0, camera_.width - 2.0);
    const double y0 = std::clamp(s.y0 + Gauss(rng_, 0.05 * bh), 0.0, camera_.height - 2.0);
    const double x1 = std::clamp(s.x1 + 1 + Gauss(rng_, 0.05 * bw), x0 + 1, camera_.width * 1.0);
    const double y1 = std::clamp(s.y1 + 1 + Gauss(rng_, 0.05 * bh), y0 + 1, camera_.height * 1.0);
    det.box = {static_cast<float>(x0), static_cast<float>(y0), static_cast<float>(x1 - x0),
               static_cast<float>(y1 - y0)};
    f.detections.push_back(det);
  }
}

void SimRobot::AddFalseDetections(agent::Frame& f) {
  const int false_count = std::poisson_distribution<int>(noise_.false_detections)(rng_);
  for (int n = 0; n < false_count; ++n) {
    const auto& cats = Categories();
    agent::Detection det;
    det.category =
        std::string(cats[std::uniform_int_distribution<size_t>(0, cats.size() - 1)(rng_)].name);
    det.colour = OtherColour("", rng_);
    det.score = static_cast<float>(0.25 + 0.35 * Uniform01(rng_));
    const float bw = static_cast<float>(20 + 40 * Uniform01(rng_));
    const float bh = static_cast<float>(20 + 40 * Uniform01(rng_));
    det.box = {static_cast<float>((camera_.width - bw) * Uniform01(rng_)),
               static_cast<float>((camera_.height - bh) * Uniform01(rng_)), bw, bh};
    f.detections.push_back(det);
  }
}

// The place classifier: the room's type, or another with a lower score.
void SimRobot::ClassifyRoom(agent::Frame& f) {
  const auto room = house_.RoomAt(xy_);
  const RoomType truth = room ? house_.rooms[static_cast<size_t>(*room)].type : RoomType::kCorridor;
  if (Uniform01(rng_) < noise_.room_accuracy) {
    f.room = std::string(ToString(truth));
    f.room_score = static_cast<float>(0.6 + 0.35 * Uniform01(rng_));
  } else {
    RoomType other = truth;
    while (other == truth) other = kRoomTypes[std::uniform_int_distribution<int>(0, 5)(rng_)];
    f.room = std::string(ToString(other));
    f.room_score = static_cast<float>(0.4 + 0.3 * Uniform01(rng_));
  }
}

agent::MotionResult SimRobot::Move(double turn, double forward) {
  agent::MotionResult r;
  yaw_ += turn * (1 + Gauss(rng_, noise_.turn_scale)) +
          (turn != 0 ? Gauss(rng_, noise_.turn_sigma) : 0);
  yaw_ = std::remainder(yaw_, 2 * M_PI);
  const double distance = std::max(0.0, forward * (1 + Gauss(rng_, noise_.drive_scale)));
  const Vector2d dir(std::cos(yaw_), std::sin(yaw_));
  constexpr double kSubstep = 0.02;
  double moved = 0;
  while (moved < distance) {
    const double step = std::min(kSubstep, distance - moved);
    const Vector2d next = xy_ + step * dir;
    if (!house_.Free(next)) {
      r.bumped = true;
      break;
    }
    xy_ = next;
    moved += step;
  }
  path_length_ += moved;
  r.moved = moved;
  trajectory_.push_back(xy_);
  return r;
}

}  // namespace himm::sim
