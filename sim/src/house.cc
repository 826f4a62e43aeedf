#include "himm/sim/house.h"

#include "himm/common/digest.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>

namespace himm::sim {
namespace {

using Eigen::Vector2d;

// Room-type order of Category::prior: kitchen, bedroom, bathroom, living room, office,
// corridor.
const std::vector<Category> kCategories = {
    {"refrigerator", 0.8, 0.7, 1.8, {1, 0, 0, 0.02f, 0, 0}, false},
    {"stove", 0.7, 0.6, 0.9, {1, 0, 0, 0, 0, 0}, false},
    {"sink", 0.6, 0.5, 0.9, {0.8f, 0, 0.9f, 0, 0, 0}, false},
    {"dining table", 1.4, 0.9, 0.75, {0.6f, 0, 0, 0.4f, 0, 0}, false},
    {"bed", 1.6, 2.0, 0.6, {0, 1, 0, 0, 0, 0}, false},
    {"wardrobe", 1.2, 0.6, 2.0, {0, 0.8f, 0, 0, 0.1f, 0.1f}, false},
    {"nightstand", 0.5, 0.4, 0.55, {0, 0.9f, 0, 0, 0, 0}, true},
    {"toilet", 0.45, 0.7, 0.8, {0, 0, 1, 0, 0, 0}, false},
    {"bathtub", 0.8, 1.7, 0.6, {0, 0, 0.7f, 0, 0, 0}, false},
    {"towel", 0.5, 0.15, 1.0, {0, 0, 0.8f, 0, 0, 0}, true},
    {"sofa", 2.0, 0.9, 0.85, {0, 0, 0, 1, 0.05f, 0}, false},
    {"armchair", 0.9, 0.9, 0.9, {0, 0.1f, 0, 0.8f, 0.2f, 0}, true},
    {"tv", 1.2, 0.3, 1.1, {0, 0.2f, 0, 0.9f, 0, 0}, false},
    {"coffee table", 1.0, 0.6, 0.45, {0, 0, 0, 0.7f, 0, 0}, true},
    {"desk", 1.4, 0.7, 0.75, {0, 0.2f, 0, 0, 1, 0}, false},
    {"office chair", 0.6, 0.6, 1.0, {0, 0, 0, 0, 0.9f, 0}, true},
    {"bookshelf", 1.0, 0.4, 1.9, {0, 0.2f, 0, 0.4f, 0.8f, 0.1f}, false},
    {"plant", 0.5, 0.5, 1.0, {0.2f, 0.2f, 0.1f, 0.5f, 0.4f, 0.5f}, true},
    {"shoe rack", 0.9, 0.35, 0.6, {0, 0, 0, 0, 0, 0.9f}, false},
    {"laundry basket", 0.5, 0.4, 0.6, {0, 0.3f, 0.6f, 0, 0, 0.2f}, true},
    {"backpack", 0.35, 0.25, 0.5, {0, 0.3f, 0, 0.2f, 0.4f, 0.3f}, true},
};

const std::vector<ColourName> kColours = {
    {"red", {40, 40, 200}},     {"green", {60, 160, 60}},   {"blue", {190, 90, 40}},
    {"yellow", {40, 210, 230}}, {"white", {235, 235, 235}}, {"black", {30, 30, 30}},
    {"brown", {40, 70, 120}},   {"grey", {128, 128, 128}},  {"orange", {30, 130, 240}},
    {"purple", {150, 50, 130}},
};

// Base wall and floor colours per room type (BGR), jittered per room.
const cv::Vec3b kWallBase[6] = {{120, 200, 230}, {200, 160, 180}, {220, 200, 140},
                                {150, 180, 200}, {150, 170, 140}, {190, 190, 190}};
const cv::Vec3b kFloorBase[6] = {{200, 200, 200}, {60, 100, 150}, {230, 230, 230},
                                 {40, 80, 120},   {120, 100, 90}, {140, 140, 150}};
const double kTileBase[6] = {0.3, 0.15, 0.25, 0.2, 0.6, 0.5};

int TypeIndex(RoomType t) { return static_cast<int>(t); }

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

cv::Vec3b Jitter(cv::Vec3b c, std::mt19937_64& rng, int amount) {
  std::uniform_int_distribution<int> d(-amount, amount);
  for (int i = 0; i < 3; ++i) c[i] = cv::saturate_cast<uint8_t>(c[i] + d(rng));
  return c;
}

struct Rect {
  Vector2d min, max;
  double Area() const { return (max - min).prod(); }
};

double Snap(double v) { return std::round(v * 10.0) / 10.0; }

std::vector<Rect> SplitPlan(double w, double d, const HouseOptions& o, std::mt19937_64& rng) {
  std::vector<Rect> leaves = {{Vector2d(0, 0), Vector2d(w, d)}};
  const int target = std::uniform_int_distribution<int>(o.min_rooms, o.max_rooms)(rng);
  while (static_cast<int>(leaves.size()) < target) {
    int best = -1;
    for (size_t i = 0; i < leaves.size(); ++i) {
      const Vector2d size = leaves[i].max - leaves[i].min;
      if (size.maxCoeff() < 2 * o.min_room_side) continue;
      if (best < 0 || leaves[i].Area() > leaves[static_cast<size_t>(best)].Area()) {
        best = static_cast<int>(i);
      }
    }
    if (best < 0) break;
    Rect r = leaves[static_cast<size_t>(best)];
    const Vector2d size = r.max - r.min;
    const int axis = size.x() >= size.y() ? 0 : 1;
    const double at =
        Snap(r.min[axis] + Uniform(rng, o.min_room_side, size[axis] - o.min_room_side));
    Rect a = r, b = r;
    a.max[axis] = at;
    b.min[axis] = at;
    leaves[static_cast<size_t>(best)] = a;
    leaves.push_back(b);
  }
  return leaves;
}

std::vector<RoomType> AssignTypes(const std::vector<Rect>& rects, std::mt19937_64& rng) {
  std::vector<size_t> by_area(rects.size());
  std::iota(by_area.begin(), by_area.end(), 0);
  std::sort(by_area.begin(), by_area.end(),
            [&](size_t a, size_t b) { return rects[a].Area() > rects[b].Area(); });
  std::vector<RoomType> types(rects.size(), RoomType::kBedroom);
  std::vector<RoomType> middle = {RoomType::kKitchen, RoomType::kBedroom};
  types[by_area.front()] = RoomType::kLivingRoom;
  types[by_area.back()] = RoomType::kBathroom;
  std::vector<size_t> rest(by_area.begin() + 1, by_area.end() - 1);
  std::shuffle(rest.begin(), rest.end(), rng);
  for (size_t i = 0; i < rest.size(); ++i) {
    const Vector2d size = rects[rest[i]].max - rects[rest[i]].min;
    if (i < middle.size()) {
      types[rest[i]] = middle[i];
    } else if (size.maxCoeff() / size.minCoeff() >= 2.2) {
      types[rest[i]] = RoomType::kCorridor;
    } else {
      const RoomType extra[] = {RoomType::kOffice, RoomType::kBedroom, RoomType::kOffice};
      types[rest[i]] = extra[std::uniform_int_distribution<int>(0, 2)(rng)];
    }
  }
  return types;
}

int Find(std::vector<int>& parent, int i) {
  while (parent[static_cast<size_t>(i)] != i) i = parent[static_cast<size_t>(i)];
  return i;
}

std::vector<Door> PlaceDoors(const std::vector<Room>& rooms, const HouseOptions& o,
                             std::mt19937_64& rng) {
  std::vector<Door> candidates;
  const double margin = 0.25 + o.door_width / 2;
  for (size_t a = 0; a < rooms.size(); ++a) {
    for (size_t b = 0; b < rooms.size(); ++b) {
      if (a == b) continue;
      for (int axis = 0; axis < 2; ++axis) {
        if (std::abs(rooms[a].max[axis] - rooms[b].min[axis]) > 1e-6) continue;
        const int other = 1 - axis;
        const double lo = std::max(rooms[a].min[other], rooms[b].min[other]) + margin;
        const double hi = std::min(rooms[a].max[other], rooms[b].max[other]) - margin;
        if (hi < lo) continue;
        Door d;
        d.room_a = static_cast<int>(a);
        d.room_b = static_cast<int>(b);
        d.vertical = axis == 0;
        d.centre[axis] = rooms[a].max[axis];
        d.centre[other] = Snap(Uniform(rng, lo, hi));
        candidates.push_back(d);
      }
    }
  }
  std::shuffle(candidates.begin(), candidates.end(), rng);
  std::vector<int> parent(rooms.size());
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<Door> doors;
  for (const Door& d : candidates) {
    const int ra = Find(parent, d.room_a), rb = Find(parent, d.room_b);
    if (ra != rb) {
      parent[static_cast<size_t>(ra)] = rb;
      doors.push_back(d);
    } else if (Uniform(rng, 0, 1) < o.extra_door_probability) {
      doors.push_back(d);
    }
  }
  return doors;
}

// Fills the cells of the axis-aligned rectangle [lo, hi] with `value`.
void FillRect(cv::Mat& grid, const House& h, const Vector2d& lo, const Vector2d& hi,
              uint8_t value) {
  const cv::Point a = h.CellOf(lo), b = h.CellOf(hi);
  for (int y = std::max(0, a.y); y <= std::min(grid.rows - 1, b.y); ++y) {
    for (int x = std::max(0, a.x); x <= std::min(grid.cols - 1, b.x); ++x) {
      grid.at<uint8_t>(y, x) = value;
    }
  }
}

// Every door and every room reachable by the robot from the first door (or room).
bool Connected(const House& h, const cv::Mat& inflated) {
  cv::Mat reach = cv::Mat::zeros(inflated.size(), CV_8UC1);
  std::vector<cv::Point> stack;
  auto seed_at = [&](const Vector2d& xy) {
    const cv::Point c = h.CellOf(xy);
    if (inflated.at<uint8_t>(c) == 0) stack.push_back(c);
  };
  if (!h.doors.empty()) {
    seed_at(h.doors.front().centre);
  } else {
    seed_at(0.5 * (h.rooms[0].min + h.rooms[0].max));
  }
  while (!stack.empty()) {
    const cv::Point p = stack.back();
    stack.pop_back();
    if (reach.at<uint8_t>(p)) continue;
    reach.at<uint8_t>(p) = 1;
    const cv::Point n[4] = {{p.x + 1, p.y}, {p.x - 1, p.y}, {p.x, p.y + 1}, {p.x, p.y - 1}};
    for (const cv::Point& q : n) {
      if (q.x >= 0 && q.y >= 0 && q.x < reach.cols && q.y < reach.rows && !reach.at<uint8_t>(q) &&
          inflated.at<uint8_t>(q) == 0) {
        stack.push_back(q);
      }
    }
  }
  for (const Door& d : h.doors) {
    if (!reach.at<uint8_t>(h.CellOf(d.centre))) return false;
  }
  for (const Room& r : h.rooms) {
    const cv::Point a = h.CellOf(r.min), b = h.CellOf(r.max);
    if (cv::countNonZero(reach(cv::Rect(a, b))) < 400) return false;  // about 1 m^2
  }
  return true;
}

// Tries to stand `obj` against a wall of `room`, clear of doors and other objects, keeping
// the house connected. Rebuilds the grids on success.
bool PlaceObject(House& h, Object& obj, int room, std::mt19937_64& rng) {
  const Category* cat = FindCategory(obj.category);
  const Room& r = h.rooms[static_cast<size_t>(room)];
  const double inset = h.options.wall_thickness / 2 + 0.02;
  for (int attempt = 0; attempt < 30; ++attempt) {
    const int side = std::uniform_int_distribution<int>(0, 3)(rng);  // S, N, W, E
    const bool along_x = side < 2;
    const Vector2d size =
        along_x ? Vector2d(cat->width, cat->depth) : Vector2d(cat->depth, cat->width);
    const Vector2d lo = r.min + Vector2d::Constant(inset), hi = r.max - Vector2d::Constant(inset);
    if ((hi - lo - size).minCoeff() < 0.6) continue;
    Vector2d min;
    if (along_x) {
      min.x() = Uniform(rng, lo.x(), hi.x() - size.x());
      min.y() = side == 0 ? lo.y() : hi.y() - size.y();
    } else {
      min.y() = Uniform(rng, lo.y(), hi.y() - size.y());
      min.x() = side == 2 ? lo.x() : hi.x() - size.x();
    }
    const Vector2d max = min + size;
    bool clear = true;
    for (const Door& d : h.doors) {
      const Vector2d nearest = d.centre.cwiseMax(min).cwiseMin(max);
      clear = clear && (nearest - d.centre).norm() > 1.0;
    }
    for (const Object& o : h.objects) {
      if (o.id == obj.id) continue;
      const bool apart = min.x() > o.max.x() + 0.25 || max.x() < o.min.x() - 0.25 ||
                         min.y() > o.max.y() + 0.25 || max.y() < o.min.y() - 0.25;
      clear = clear && apart;
    }
    if (!clear) continue;
    const Object before = obj;
    obj.room = room;
    obj.min = Eigen::Vector3d(min.x(), min.y(), 0);
    obj.max = Eigen::Vector3d(max.x(), max.y(), cat->height);
    h.RebuildGrids();
    if (Connected(h, h.inflated())) {
      return true;
    }
    obj = before;
    h.RebuildGrids();
  }
  return false;
}

int SampleCategory(RoomType type, std::mt19937_64& rng) {
  std::vector<double> w;
  for (const Category& c : kCategories) w.push_back(c.prior[TypeIndex(type)]);
  return std::discrete_distribution<int>(w.begin(), w.end())(rng);
}

std::string ObjectId(size_t n) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "obj-%02zu", n);
  return buf;
}

}  // namespace

std::string_view ToString(RoomType t) {
  switch (t) {
    case RoomType::kKitchen:
      return "kitchen";
    case RoomType::kBedroom:
      return "bedroom";
    case RoomType::kBathroom:
      return "bathroom";
    case RoomType::kLivingRoom:
      return "living room";
    case RoomType::kOffice:
      return "office";
    case RoomType::kCorridor:
      return "corridor";
  }
  return "corridor";
}

const std::vector<ColourName>& Colours() { return kColours; }
const std::vector<Category>& Categories() { return kCategories; }

const Category* FindCategory(std::string_view name) {
  for (const Category& c : kCategories) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

std::optional<int> House::RoomAt(const Vector2d& xy) const {
  for (const Room& r : rooms) {
    if ((xy.array() > r.min.array()).all() && (xy.array() < r.max.array()).all()) return r.index;
  }
  return std::nullopt;
}

cv::Point House::CellOf(const Vector2d& xy) const {
  return {static_cast<int>(std::floor(xy.x() / options.grid_cell)),
          static_cast<int>(std::floor(xy.y() / options.grid_cell))};
}

Vector2d House::CentreOf(cv::Point cell) const {
  return Vector2d((cell.x + 0.5) * options.grid_cell, (cell.y + 0.5) * options.grid_cell);
}

bool House::WallAt(const Vector2d& xy) const {
  const cv::Point c = CellOf(xy);
  if (c.x < 0 || c.y < 0 || c.x >= walls_.cols || c.y >= walls_.rows) return true;
  return walls_.at<uint8_t>(c) != 0;
}

bool House::Free(const Vector2d& xy) const {
  const cv::Point c = CellOf(xy);
  if (c.x < 0 || c.y < 0 || c.x >= inflated_.cols || c.y >= inflated_.rows) return false;
  return inflated_.at<uint8_t>(c) == 0;
}

void House::RebuildGrids() {
  const int cols = static_cast<int>(std::ceil(width / options.grid_cell));
  const int rows = static_cast<int>(std::ceil(depth / options.grid_cell));
  walls_ = cv::Mat::zeros(rows, cols, CV_8UC1);
  const double t = options.wall_thickness / 2;
  for (const Room& r : rooms) {
    FillRect(walls_, *this, {r.min.x() - t, r.min.y() - t}, {r.max.x() + t, r.min.y() + t}, 1);
    FillRect(walls_, *this, {r.min.x() - t, r.max.y() - t}, {r.max.x() + t, r.max.y() + t}, 1);
    FillRect(walls_, *this, {r.min.x() - t, r.min.y() - t}, {r.min.x() + t, r.max.y() + t}, 1);
    FillRect(walls_, *this, {r.max.x() - t, r.min.y() - t}, {r.max.x() + t, r.max.y() + t}, 1);
  }
  for (const Door& d : doors) {
    const Vector2d half = d.vertical ? Vector2d(2 * t, options.door_width / 2)
                                     : Vector2d(options.door_width / 2, 2 * t);
    FillRect(walls_, *this, d.centre - half, d.centre + half, 0);
  }
  obstacles_ = walls_.clone();
  for (const Object& o : objects) {
    FillRect(obstacles_, *this, o.min.head<2>(), o.max.head<2>(), 1);
  }
  const int k = static_cast<int>(std::ceil(options.robot_radius / options.grid_cell));
  cv::dilate(obstacles_, inflated_,
             cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * k + 1, 2 * k + 1)));
}

cv::Mat House::RenderPlan(int ppm) const {
  const int w = static_cast<int>(width * ppm), h = static_cast<int>(depth * ppm);
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  auto px = [&](const Vector2d& p) {
    return cv::Point(static_cast<int>(p.x() * ppm), h - 1 - static_cast<int>(p.y() * ppm));
  };
  for (const Room& r : rooms) {
    cv::Vec3b tint = r.wall_bgr;
    cv::rectangle(img, px(r.min), px(r.max), cv::Scalar(tint[0], tint[1], tint[2]), cv::FILLED);
  }
  for (int y = 0; y < walls_.rows; ++y) {
    for (int x = 0; x < walls_.cols; ++x) {
      if (!walls_.at<uint8_t>(y, x)) continue;
      cv::rectangle(img, px(CentreOf({x, y}) - Vector2d::Constant(options.grid_cell / 2)),
                    px(CentreOf({x, y}) + Vector2d::Constant(options.grid_cell / 2)),
                    cv::Scalar(0, 0, 0), cv::FILLED);
    }
  }
  for (const Object& o : objects) {
    cv::Vec3b c = kColours[0].bgr;
    for (const ColourName& n : kColours) {
      if (n.name == o.colour) c = n.bgr;
    }
    cv::rectangle(img, px(o.min.head<2>()), px(o.max.head<2>()), cv::Scalar(c[0], c[1], c[2]),
                  cv::FILLED);
    cv::rectangle(img, px(o.min.head<2>()), px(o.max.head<2>()), cv::Scalar(0, 0, 0), 1);
    cv::putText(img, o.category, px(o.min.head<2>()) + cv::Point(2, -3), cv::FONT_HERSHEY_PLAIN,
                0.8, cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  }
  for (const Room& r : rooms) {
    cv::putText(img, std::string(ToString(r.type)), px(0.5 * (r.min + r.max)) - cv::Point(30, 0),
                cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  }
  return img;
}

uint64_t SeedOf(std::initializer_list<uint64_t> parts) {
  return Fnv1a64(parts.begin(), parts.size() * sizeof(uint64_t), kFnvOffsetBasis);
}

House GenerateHouse(const std::string& id, uint64_t seed, const HouseOptions& o) {
  std::mt19937_64 rng(seed);
  House h;
  h.id = id;
  h.seed = seed;
  h.options = o;
  h.width = Snap(Uniform(rng, o.min_width, o.max_width));
  h.depth = Snap(Uniform(rng, o.min_depth, o.max_depth));
  const std::vector<Rect> rects = SplitPlan(h.width, h.depth, o, rng);
  const std::vector<RoomType> types = AssignTypes(rects, rng);
  for (size_t i = 0; i < rects.size(); ++i) {
    Room r;
    r.index = static_cast<int>(i);
    r.type = types[i];
    r.min = rects[i].min;
    r.max = rects[i].max;
    r.wall_bgr = Jitter(kWallBase[TypeIndex(r.type)], rng, 25);
    r.floor_bgr = Jitter(kFloorBase[TypeIndex(r.type)], rng, 20);
    r.stripe_period = Uniform(rng, 0.25, 0.9);
    r.tile = kTileBase[TypeIndex(r.type)] * Uniform(rng, 0.8, 1.25);
    h.rooms.push_back(r);
  }
  h.doors = PlaceDoors(h.rooms, o, rng);
  h.RebuildGrids();
  for (const Room& r : h.rooms) {
    const double area = (r.max - r.min).prod();
    const int count = std::clamp(static_cast<int>(std::lround(area / 5.0)), 2, 5);
    std::vector<std::string> taken;
    for (int n = 0; n < count; ++n) {
      const Category& cat = kCategories[static_cast<size_t>(SampleCategory(r.type, rng))];
      if (std::find(taken.begin(), taken.end(), cat.name) != taken.end()) continue;
      Object obj;
      obj.id = ObjectId(h.objects.size());
      obj.category = std::string(cat.name);
      obj.colour = std::string(
          kColours[std::uniform_int_distribution<size_t>(0, kColours.size() - 1)(rng)].name);
      h.objects.push_back(obj);
      if (PlaceObject(h, h.objects.back(), r.index, rng)) {
        taken.push_back(obj.category);
      } else {
        h.objects.pop_back();
        h.RebuildGrids();
      }
    }
  }
  return h;
}

std::vector<std::string> MoveObjects(House& h, uint64_t seed, double probability) {
  std::mt19937_64 rng(seed);
  std::vector<std::string> moved;
  for (Object& obj : h.objects) {
    const Category* cat = FindCategory(obj.category);
    if (!cat->movable || Uniform(rng, 0, 1) >= probability) continue;
    std::vector<double> w;
    for (const Room& r : h.rooms) w.push_back(cat->prior[TypeIndex(r.type)]);
    const int room = std::discrete_distribution<int>(w.begin(), w.end())(rng);
    if (PlaceObject(h, obj, room, rng)) moved.push_back(obj.id);
  }
  return moved;
}

}  // namespace himm::sim
