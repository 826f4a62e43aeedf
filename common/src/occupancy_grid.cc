#include "himm/common/occupancy_grid.h"

#include <functional>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "proto/himm_store.pb.h"

namespace himm {
namespace {

constexpr int kGrowChunk = 64;        // cells added on each side when the grid grows
constexpr double kRobotRadius = 0.3;  // the robot stands on free ground, metres
// What a frame's depth hit in a cell: obstacle wins over floor, floor over ceiling.
constexpr uint8_t kCeiling = 0, kFloor = 1, kObstacle = 2, kNoHit = 255;

uint8_t Byte(CellState s) { return static_cast<uint8_t>(s); }

}  // namespace

OccupancyGrid::OccupancyGrid(MapOptions options) : options_(options) {}

OccupancyGrid::OccupancyGrid(const OccupancyGrid& other)
    : options_(other.options_),
      refused_(other.refused_),
      origin_(other.origin_),
      cells_(other.cells_.clone()),
      explored_(other.explored_.clone()),
      frontiers_(other.frontiers_),
      trajectory_(other.trajectory_),
      next_frontier_id_(other.next_frontier_id_) {}

OccupancyGrid& OccupancyGrid::operator=(const OccupancyGrid& other) {
  if (this != &other) *this = OccupancyGrid(other);
  return *this;
}

cv::Point OccupancyGrid::CellOf(const Eigen::Vector2d& xy) const {
  // Clamped far outside any grid, so that no coordinate overflows the conversion to int.
  auto cell = [this](double v, double origin) {
    const double c = std::floor((v - origin) / options_.cell_size);
    return static_cast<int>(std::isnan(c) ? -1e9 : std::clamp(c, -1e9, 1e9));
  };
  return {cell(xy.x(), origin_.x()), cell(xy.y(), origin_.y())};
}

Eigen::Vector2d OccupancyGrid::CentreOf(const cv::Point& c) const {
  return origin_ + options_.cell_size * Eigen::Vector2d(c.x + 0.5, c.y + 0.5);
}

Status OccupancyGrid::Cover(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
  if (!lo.allFinite() || !hi.allFinite()) {
    return Status::InvalidArgument("the observation's map footprint is not finite");
  }
  const double cell = options_.cell_size;
  const double most = options_.max_cells_per_side;
  Eigen::Vector2d origin = origin_;
  double cols = cells_.cols, rows = cells_.rows;
  if (cells_.empty()) {
    const double half = kGrowChunk * cell / 2;
    origin =
        Eigen::Vector2d(std::floor((lo.x() - half) / cell), std::floor((lo.y() - half) / cell)) *
        cell;
    cols = rows = kGrowChunk;
  }
  // Growth in whole chunks on each side, computed in floating point so that no far-off
  // coordinate can overflow an int.
  auto chunks_below = [](double c) { return c < 0 ? std::floor(-c / kGrowChunk) + 1 : 0.0; };
  auto chunks_above = [](double c, double n) {
    return c >= n ? std::floor((c - n) / kGrowChunk) + 1 : 0.0;
  };
  const double left = kGrowChunk * chunks_below(std::floor((lo.x() - origin.x()) / cell));
  const double bottom = kGrowChunk * chunks_below(std::floor((lo.y() - origin.y()) / cell));
  const double right = kGrowChunk * chunks_above(std::floor((hi.x() - origin.x()) / cell), cols);
  const double top = kGrowChunk * chunks_above(std::floor((hi.y() - origin.y()) / cell), rows);
  if (cols + left + right > most || rows + bottom + top > most) {
    char msg[192];
    std::snprintf(msg, sizeof msg,
                  "the map would grow to %.0fx%.0f cells, over maps.max_cells_per_side (%d)",
                  cols + left + right, rows + bottom + top, options_.max_cells_per_side);
    return Status(Code::kOutOfRange, msg);
  }
  if (cells_.empty()) {
    origin_ = origin;
    cells_ = cv::Mat(kGrowChunk, kGrowChunk, CV_8UC1, cv::Scalar(Byte(CellState::kUnknown)));
    explored_ = cv::Mat::zeros(kGrowChunk, kGrowChunk, CV_8UC1);
  }
  if (left == 0 && bottom == 0 && right == 0 && top == 0) return Status::Ok();
  const int l = static_cast<int>(left), b = static_cast<int>(bottom);
  const int r = static_cast<int>(right), t = static_cast<int>(top);
  cv::Mat cells, explored;
  cv::copyMakeBorder(cells_, cells, b, t, l, r, cv::BORDER_CONSTANT,
                     cv::Scalar(Byte(CellState::kUnknown)));
  cv::copyMakeBorder(explored_, explored, b, t, l, r, cv::BORDER_CONSTANT, cv::Scalar(0));
  cells_ = cells;
  explored_ = explored;
  origin_ -= cell * Eigen::Vector2d(l, b);
  return Status::Ok();
}

cv::Mat OccupancyGrid::FrameHits(const Pose& pose, const Intrinsics& k, const cv::Mat& depth,
                                 const cv::Rect& window) const {
  const Eigen::Matrix3d r = pose.orientation.normalized().toRotationMatrix();
  const Eigen::Vector3d& t = pose.position;
  cv::Mat hits(window.size(), CV_8UC1, cv::Scalar(kNoHit));
  const int stride = options_.pixel_stride > 0
                         ? options_.pixel_stride
                         : std::max(1, static_cast<int>(std::lround(depth.cols / 160.0)));
  // A pixel's reading d lies at t + d * (x * r0 + y * r1 + r2), (x, y) its normalised image
  // coordinates; cells are counted from the window's corner.
  const Eigen::Vector3d r0 = r.col(0) / k.fx, r1 = r.col(1) / k.fy;
  const Eigen::Vector3d r2 = r.col(2) - k.cx * r0 - k.cy * r1;
  const double inv_cell = 1.0 / options_.cell_size;
  const Eigen::Vector2d corner = origin_ + options_.cell_size * Eigen::Vector2d(window.x, window.y);
  for (int v = stride / 2; v < depth.rows; v += stride) {
    const float* row = depth.ptr<float>(v);
    const Eigen::Vector3d row_ray = (v + 0.5) * r1 + r2;
    for (int u = stride / 2; u < depth.cols; u += stride) {
      const double d = row[u];
      if (!(d > 0) || d > options_.max_depth) continue;
      const Eigen::Vector3d p = t + d * ((u + 0.5) * r0 + row_ray);
      const double h = p.z() - options_.floor_z;
      const double cx = std::floor((p.x() - corner.x()) * inv_cell);
      const double cy = std::floor((p.y() - corner.y()) * inv_cell);
      if (!(cx >= 0 && cy >= 0 && cx < window.width && cy < window.height)) continue;
      const cv::Point c(static_cast<int>(cx), static_cast<int>(cy));
      const uint8_t hit = h < options_.min_obstacle_height    ? kFloor
                          : h <= options_.max_obstacle_height ? kObstacle
                                                              : kCeiling;
      uint8_t& cell = hits.at<uint8_t>(c);
      cell = cell == kNoHit ? hit : std::max(cell, hit);
    }
  }
  return hits;
}

void OccupancyGrid::TraceRays(const cv::Mat& hits, const cv::Rect& window,
                              const cv::Point& cam_cell) {
  const double radius_cells2 = std::pow(options_.explored_radius / options_.cell_size, 2);
  auto explore = [&](const cv::Point& c) {
    const double dx = c.x - cam_cell.x, dy = c.y - cam_cell.y;
    if (dx * dx + dy * dy <= radius_cells2) explored_.at<uint8_t>(c) = 1;
  };
  // This frame's obstacles, and the cells next to them: rays stop there, so that a ray passing
  // over a low obstacle (to the wall behind a sofa) cannot clear the sofa's cells that no
  // pixel happened to hit.
  cv::Mat blocking = cv::Mat::zeros(window.size(), CV_8UC1);  // rays stay in the window
  std::vector<std::pair<cv::Point, uint8_t>> endpoints;
  for (int y = 0; y < hits.rows; ++y) {
    const uint8_t* row = hits.ptr<uint8_t>(y);
    for (int x = 0; x < hits.cols; ++x) {
      if (row[x] == kNoHit) continue;
      const cv::Point cell = window.tl() + cv::Point(x, y);
      endpoints.emplace_back(cell, row[x]);
      if (row[x] != kObstacle) continue;
      cells_.at<uint8_t>(cell) = Byte(CellState::kOccupied);
      blocking.at<uint8_t>(y, x) = 1;
    }
  }
  cv::dilate(blocking, blocking, cv::Mat::ones(3, 3, CV_8UC1));
  // Free space: along each ray up to its end or the first blocking cell. (No ray makes a cell
  // occupied, so the rays' order does not matter.)
  for (const auto& [end, hit] : endpoints) {
    cv::LineIterator line(cells_, cam_cell, end, 8);
    for (int i = 0; i < line.count; ++i, ++line) {
      uint8_t& cell = **line;
      const cv::Point pos = line.pos();
      explore(pos);
      if (cell == Byte(CellState::kOccupied) ||
          (blocking.at<uint8_t>(pos - window.tl()) && pos != end))
        break;
      if (pos != end || hit == kFloor) cell = Byte(CellState::kFree);
    }
    // Floor seen over a low obstacle is free too; a ceiling point says nothing of the floor
    // below it.
    uint8_t& last = cells_.at<uint8_t>(end);
    if (hit == kFloor && last != Byte(CellState::kOccupied)) last = Byte(CellState::kFree);
  }
}

void OccupancyGrid::StandOnFreeGround(const cv::Point& cam_cell) {
  const int robot = static_cast<int>(std::ceil(kRobotRadius / options_.cell_size));
  for (int dy = -robot; dy <= robot; ++dy) {
    for (int dx = -robot; dx <= robot; ++dx) {
      if (dx * dx + dy * dy > robot * robot) continue;
      const cv::Point c(cam_cell.x + dx, cam_cell.y + dy);
      if (c.x < 0 || c.y < 0 || c.x >= cells_.cols || c.y >= cells_.rows) continue;
      uint8_t& cell = cells_.at<uint8_t>(c);
      if (cell == Byte(CellState::kUnknown)) cell = Byte(CellState::kFree);
      explored_.at<uint8_t>(c) = 1;
    }
  }
}

Status OccupancyGrid::Integrate(const Pose& pose, const Intrinsics& k, const cv::Mat& depth,
                                bool update_frontiers) {
  if (depth.type() != CV_32FC1 || depth.cols != static_cast<int>(k.width) ||
      depth.rows != static_cast<int>(k.height)) {
    return Status::InvalidArgument(
        "depth must be float32 metres (kDepth32F, CV_32FC1) of the intrinsics' size");
  }
  if (!(k.fx > 0) || !(k.fy > 0)) return Status::InvalidArgument("focal lengths must be positive");
  if (!pose.position.allFinite() || !pose.orientation.coeffs().allFinite() ||
      !(pose.orientation.norm() > 0)) {
    return Status::InvalidArgument("the camera pose is not finite");
  }
  const Eigen::Vector2d cam(pose.position.x(), pose.position.y());
  // A reading of z-depth d lies up to d * |(x, y, 1)| from the camera, (x, y) the normalised
  // image coordinates of the farthest corner: the grid must reach that far.
  const double corner_x = std::max(k.cx, k.width - k.cx) / k.fx;
  const double corner_y = std::max(k.cy, k.height - k.cy) / k.fy;
  const double reach =
      options_.max_depth * std::sqrt(1 + corner_x * corner_x + corner_y * corner_y) +
      options_.cell_size;
  HIMM_RETURN_IF_ERROR(
      Cover(cam - Eigen::Vector2d(reach, reach), cam + Eigen::Vector2d(reach, reach)));

  const cv::Point cam_cell = CellOf(cam);
  const int half = static_cast<int>(std::ceil(reach / options_.cell_size));
  const cv::Rect window =
      cv::Rect(cam_cell.x - half, cam_cell.y - half, 2 * half + 1, 2 * half + 1) &
      cv::Rect(0, 0, cells_.cols, cells_.rows);
  TraceRays(FrameHits(pose, k, depth, window), window, cam_cell);
  StandOnFreeGround(cam_cell);
  trajectory_.push_back(pose);
  if (update_frontiers) UpdateFrontiers();
  return Status::Ok();
}

// Unknown space that leads somewhere: regions touching the grid's edge or large enough, 1
// in the mask returned.
cv::Mat OccupancyGrid::OpenUnknown() const {
  cv::Mat unknown = cells_ == Byte(CellState::kUnknown);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(unknown, labels, stats, centroids, 4, CV_32S);
  const double min_cells = options_.min_unknown_region / (options_.cell_size * options_.cell_size);
  std::vector<uint8_t> open(static_cast<size_t>(n), 0);
  for (int label = 1; label < n; ++label) {
    const int x = stats.at<int>(label, cv::CC_STAT_LEFT), y = stats.at<int>(label, cv::CC_STAT_TOP);
    const bool edge = x == 0 || y == 0 ||
                      x + stats.at<int>(label, cv::CC_STAT_WIDTH) == cells_.cols ||
                      y + stats.at<int>(label, cv::CC_STAT_HEIGHT) == cells_.rows;
    open[static_cast<size_t>(label)] = edge || stats.at<int>(label, cv::CC_STAT_AREA) >= min_cells;
  }
  cv::Mat open_unknown = cv::Mat::zeros(cells_.size(), CV_8UC1);
  for (int y = 0; y < cells_.rows; ++y) {
    for (int x = 0; x < cells_.cols; ++x) {
      open_unknown.at<uint8_t>(y, x) = open[static_cast<size_t>(labels.at<int>(y, x))];
    }
  }
  return open_unknown;
}

// The frontiers of the current map: clusters of free cells beside open unknown space, each at
// its cell nearest the cluster's centroid that the robot can reach from where it is now;
// without ids.
std::vector<Frontier> OccupancyGrid::FindFrontiers(const cv::Mat& open_unknown) const {
  const uint8_t kFree = Byte(CellState::kFree);
  cv::Mat frontier = cv::Mat::zeros(cells_.size(), CV_8UC1);
  for (int y = 1; y + 1 < cells_.rows; ++y) {
    for (int x = 1; x + 1 < cells_.cols; ++x) {
      if (cells_.at<uint8_t>(y, x) != kFree) continue;
      if (open_unknown.at<uint8_t>(y, x - 1) || open_unknown.at<uint8_t>(y, x + 1) ||
          open_unknown.at<uint8_t>(y - 1, x) || open_unknown.at<uint8_t>(y + 1, x)) {
        frontier.at<uint8_t>(y, x) = 255;
      }
    }
  }
  // Free space reachable from where the robot is now.
  cv::Mat reachable = (cells_ == kFree) / 255;  // 1 = free
  const cv::Point start = CellOf(trajectory_.back().position.head<2>());
  if (cv::Rect(0, 0, reachable.cols, reachable.rows).contains(start) &&
      reachable.at<uint8_t>(start) == 1) {
    cv::floodFill(reachable, start, cv::Scalar(2), nullptr, cv::Scalar(0), cv::Scalar(0), 8);
  }

  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(frontier, labels, stats, centroids, 8, CV_32S);
  std::vector<Frontier> found;
  for (int label = 1; label < n; ++label) {
    const int area = stats.at<int>(label, cv::CC_STAT_AREA);
    if (area < options_.min_frontier_cells) continue;
    const cv::Point2d centroid(centroids.at<double>(label, 0), centroids.at<double>(label, 1));
    std::optional<cv::Point> best;
    double best_d2 = 0;
    const int x0 = stats.at<int>(label, cv::CC_STAT_LEFT),
              y0 = stats.at<int>(label, cv::CC_STAT_TOP);
    for (int y = y0; y < y0 + stats.at<int>(label, cv::CC_STAT_HEIGHT); ++y) {
      for (int x = x0; x < x0 + stats.at<int>(label, cv::CC_STAT_WIDTH); ++x) {
        if (labels.at<int>(y, x) != label || reachable.at<uint8_t>(y, x) != 2) continue;
        const double d2 = std::pow(x - centroid.x, 2) + std::pow(y - centroid.y, 2);
        if (!best || d2 < best_d2) {
          best = cv::Point(x, y);
          best_d2 = d2;
        }
      }
    }
    if (!best) continue;  // not reachable from here
    Frontier f;
    f.point = CentreOf(*best);
    f.cells = static_cast<uint32_t>(area);
    f.centroid = origin_ + options_.cell_size * Eigen::Vector2d(centroid.x + 0.5, centroid.y + 0.5);
    found.push_back(f);
  }

  return found;
}

// Gives `found` ids: each keeps the id of the nearest unclaimed old frontier within
// frontier_match_distance (greedily, nearest pairs first), the others new ones.
void OccupancyGrid::KeepFrontierIds(std::vector<Frontier>& found) {
  std::vector<std::tuple<double, size_t, size_t>> pairs;
  for (size_t i = 0; i < found.size(); ++i) {
    for (size_t j = 0; j < frontiers_.size(); ++j) {
      const double d = (found[i].point - frontiers_[j].point).norm();
      if (d <= options_.frontier_match_distance) pairs.emplace_back(d, i, j);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<bool> new_done(found.size()), old_done(frontiers_.size());
  for (const auto& [d, i, j] : pairs) {
    if (new_done[i] || old_done[j]) continue;
    found[i].id = frontiers_[j].id;
    new_done[i] = old_done[j] = true;
  }
  for (size_t i = 0; i < found.size(); ++i) {
    if (!new_done[i]) found[i].id = next_frontier_id_++;
  }
}

void OccupancyGrid::UpdateFrontiers() {
  if (trajectory_.empty()) return;
  std::vector<Frontier> found = FindFrontiers(OpenUnknown());
  KeepFrontierIds(found);
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.id < b.id; });
  frontiers_ = std::move(found);
}

CellState OccupancyGrid::At(const Eigen::Vector2d& xy) const {
  const cv::Point c = CellOf(xy);
  if (cells_.empty() || c.x < 0 || c.y < 0 || c.x >= cells_.cols || c.y >= cells_.rows) {
    return CellState::kUnknown;
  }
  return static_cast<CellState>(cells_.at<uint8_t>(c));
}

bool OccupancyGrid::Explored(const Eigen::Vector2d& xy) const {
  const cv::Point c = CellOf(xy);
  if (explored_.empty() || c.x < 0 || c.y < 0 || c.x >= explored_.cols || c.y >= explored_.rows) {
    return false;
  }
  return explored_.at<uint8_t>(c) != 0;
}

size_t OccupancyGrid::CountCells(CellState state) const {
  return cells_.empty() ? 0 : static_cast<size_t>(cv::countNonZero(cells_ == Byte(state)));
}

size_t OccupancyGrid::CountExplored() const {
  return explored_.empty() ? 0 : static_cast<size_t>(cv::countNonZero(explored_));
}

cv::Rect OccupancyGrid::RenderWindow(const RenderOptions& o) const {
  if (cells_.empty()) return {};
  int x0 = cells_.cols, y0 = cells_.rows, x1 = -1, y1 = -1;
  auto take = [&](int x, int y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  };
  for (int y = 0; y < cells_.rows; ++y) {
    const uint8_t* cell = cells_.ptr<uint8_t>(y);
    const uint8_t* seen = explored_.ptr<uint8_t>(y);
    for (int x = 0; x < cells_.cols; ++x) {
      if (cell[x] != Byte(CellState::kUnknown) || seen[x] != 0) take(x, y);
    }
  }
  // Points are clamped to a grid's width around it: a far mark does not make a huge image.
  auto point = [&](const Eigen::Vector2d& xy) {
    const cv::Point c = CellOf(xy);
    take(std::clamp(c.x, -cells_.cols, 2 * cells_.cols),
         std::clamp(c.y, -cells_.rows, 2 * cells_.rows));
  };
  if (o.trajectory) {
    for (const Pose& p : trajectory_) point(p.position.head<2>());
  }
  for (const Pose& p : o.highlighted) point(p.position.head<2>());
  if (o.frontiers) {
    for (const Frontier& f : frontiers_) point(f.point);
  }
  for (const MapMark& m : o.marks) point(m.at.head<2>());
  if (x1 < x0) return {};
  const int margin = static_cast<int>(std::ceil(std::max(0.0, o.margin_m) / options_.cell_size));
  return {x0 - margin, y0 - margin, x1 - x0 + 1 + 2 * margin, y1 - y0 + 1 + 2 * margin};
}

namespace {

const cv::Scalar kUnknownColour(128, 128, 128), kFreeColour(245, 245, 245),
    kExploredColour(200, 235, 200), kObstacleColour(30, 30, 30), kTrajectoryColour(200, 120, 30),
    kHighlightColour(40, 40, 220), kFrontierColour(0, 140, 255), kPrunedColour(150, 150, 150),
    kMarkColour(20, 20, 200), kInk(20, 20, 20);

// Text with a white halo, legible on any cell colour.
void Label(cv::Mat& img, const std::string& text, cv::Point at, const cv::Scalar& colour,
           double scale = 0.45) {
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255), 3,
              cv::LINE_AA);
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

void Cross(cv::Mat& img, cv::Point at, int r, const cv::Scalar& colour, int thickness) {
  cv::line(img, at + cv::Point(-r, -r), at + cv::Point(r, r), colour, thickness, cv::LINE_AA);
  cv::line(img, at + cv::Point(-r, r), at + cv::Point(r, -r), colour, thickness, cv::LINE_AA);
}

// The longest round length (1, 2 or 5 times a power of ten) of at most `max_m` metres.
double ScaleBarMetres(double max_m) {
  double best = 0.1;
  for (double decade = 0.1; decade <= 1000; decade *= 10) {
    for (double f : {1.0, 2.0, 5.0}) {
      if (f * decade <= max_m) best = f * decade;
    }
  }
  return best;
}

std::string Metres(double m) {
  char text[32];
  std::snprintf(text, sizeof text, m < 1 ? "%.1f m" : "%.0f m", m);
  return text;
}

}  // namespace

double OccupancyGrid::RenderScale(const RenderOptions& o) const {
  return RenderScale(o, RenderWindow(o));
}

double OccupancyGrid::RenderScale(const RenderOptions& o, const cv::Rect& window) const {
  const double want = std::max(1, o.pixels_per_cell);
  const double cells = static_cast<double>(window.area());
  if (cells <= 0 || o.max_pixels == 0 || cells * want * want <= static_cast<double>(o.max_pixels)) {
    return want;
  }
  const double fit = std::sqrt(static_cast<double>(o.max_pixels) / cells);
  return fit >= 1 ? std::floor(fit) : fit;
}

void OccupancyGrid::DrawCells(cv::Mat& map, const cv::Rect& window, double s) const {
  const int map_w = map.cols, map_h = map.rows;
  // Each pixel shows the cell under its corner: s pixels a cell, or one cell in 1/s.
  std::vector<int> column_cell(static_cast<size_t>(map_w));
  for (int c = 0; c < map_w; ++c) {
    column_cell[static_cast<size_t>(c)] =
        window.x + std::min(window.width - 1, static_cast<int>(c / s));
  }
  for (int r = 0; r < map_h; ++r) {
    const int y =
        window.y + window.height - 1 - std::min(window.height - 1, static_cast<int>(r / s));
    auto* out = map.ptr<cv::Vec3b>(r);
    const bool row_inside = y >= 0 && y < cells_.rows;
    const uint8_t* cell = row_inside ? cells_.ptr<uint8_t>(y) : nullptr;
    const uint8_t* seen = row_inside ? explored_.ptr<uint8_t>(y) : nullptr;
    for (int c = 0; c < map_w; ++c) {
      const int x = column_cell[static_cast<size_t>(c)];
      cv::Vec3b colour(128, 128, 128);
      if (row_inside && x >= 0 && x < cells_.cols) {
        switch (static_cast<CellState>(cell[x])) {
          case CellState::kFree:
            colour = seen[x] ? cv::Vec3b(200, 235, 200) : cv::Vec3b(245, 245, 245);
            break;
          case CellState::kOccupied:
            colour = cv::Vec3b(30, 30, 30);
            break;
          default:
            break;
        }
      }
      out[c] = colour;
    }
  }
}

bool OccupancyGrid::DrawOverlays(cv::Mat& map, const RenderOptions& o, const cv::Rect& window,
                                 double s) const {
  const int si = std::max(1, static_cast<int>(s));
  const int map_w = map.cols, map_h = map.rows;
  bool any_pruned = false;
  auto pixel = [&](const Eigen::Vector2d& xy) {
    const Eigen::Vector2d g = (xy - origin_) / options_.cell_size;
    return cv::Point(static_cast<int>((g.x() - window.x) * s),
                     static_cast<int>((window.y + window.height - g.y()) * s));
  };
  auto draw_pose = [&](const Pose& p, const cv::Scalar& colour, int radius) {
    const Eigen::Vector3d fwd = p.orientation.normalized() * Eigen::Vector3d::UnitZ();
    const cv::Point a = pixel(p.position.head<2>());
    Eigen::Vector2d dir(fwd.x(), fwd.y());
    if (dir.norm() > 1e-6) dir.normalize();
    const cv::Point b = pixel(p.position.head<2>() + 0.4 * dir);
    cv::circle(map, a, radius, colour, cv::FILLED, cv::LINE_AA);
    cv::arrowedLine(map, a, b, colour, std::max(1, si / 3), cv::LINE_AA, 0, 0.35);
  };
  if (o.trajectory && !trajectory_.empty()) {
    std::vector<cv::Point> line;
    for (const Pose& p : trajectory_) line.push_back(pixel(p.position.head<2>()));
    cv::polylines(map, line, false, kTrajectoryColour, std::max(1, si / 3), cv::LINE_AA);
    for (const Pose& p : trajectory_) draw_pose(p, kTrajectoryColour, std::max(2, si / 2));
  }
  for (const Pose& p : o.highlighted) draw_pose(p, kHighlightColour, std::max(3, si));
  if (o.frontiers) {
    for (const Frontier& f : frontiers_) {
      const cv::Point p = pixel(f.point);
      const int r = std::max(4, si);
      const bool pruned = std::find(o.pruned_frontiers.begin(), o.pruned_frontiers.end(), f.id) !=
                          o.pruned_frontiers.end();
      any_pruned = any_pruned || pruned;
      if (pruned) {
        cv::circle(map, p, r, kPrunedColour, 2, cv::LINE_AA);
        Cross(map, p, r - 1, kPrunedColour, 1);
      } else {
        cv::circle(map, p, r, kFrontierColour, cv::FILLED, cv::LINE_AA);
      }
      Label(map, std::to_string(f.id), p + cv::Point(r + 2, -r - 2),
            pruned ? kPrunedColour : cv::Scalar(0, 90, 200), 0.5);
    }
  }
  for (const MapMark& m : o.marks) {
    const cv::Point p = pixel(m.at.head<2>());
    const int r = std::max(6, si + 3);
    Cross(map, p, r, kMarkColour, 3);
    // Beside the cross, on whichever side the name fits in the picture.
    int base = 0;
    const cv::Size size = cv::getTextSize(m.label, cv::FONT_HERSHEY_SIMPLEX, 0.5, 1, &base);
    const int x = p.x + r + 3 + size.width + 4 <= map_w ? p.x + r + 3 : p.x - r - 3 - size.width;
    Label(map, m.label, {std::max(0, x), std::clamp(p.y + r + 3, size.height, map_h - 2)},
          kMarkColour, 0.5);
  }
  // The environment frame's origin, when it is in the picture.
  const cv::Point origin = pixel(Eigen::Vector2d::Zero());
  if (o.legend && cv::Rect(0, 0, map_w, map_h).contains(origin)) {
    cv::drawMarker(map, origin, kInk, cv::MARKER_CROSS, 10, 1, cv::LINE_AA);
    Label(map, "(0, 0)", origin + cv::Point(4, -4), kInk, 0.4);
  }
  return any_pruned;
}

int OccupancyGrid::DrawLegend(cv::Mat& img, const RenderOptions& o, int x, bool any_pruned,
                              double s) const {
  constexpr int kPanel = 190;
  int y = 22;
  Label(img, "legend", {x, y}, kInk, 0.55);
  auto swatch = [&](const cv::Scalar& colour, const std::string& name) {
    y += 20;
    cv::rectangle(img, {x, y - 11}, {x + 14, y + 1}, colour, cv::FILLED);
    cv::rectangle(img, {x, y - 11}, {x + 14, y + 1}, cv::Scalar(90, 90, 90), 1);
    Label(img, name, {x + 22, y}, kInk);
  };
  auto symbol = [&](const std::function<void(cv::Point)>& draw, const std::string& name) {
    y += 20;
    draw({x + 7, y - 5});
    Label(img, name, {x + 22, y}, kInk);
  };
  swatch(kFreeColour, "free");
  swatch(kExploredColour, "free, explored");
  swatch(kObstacleColour, "occupied");
  swatch(kUnknownColour, "unknown");
  if (o.frontiers && !frontiers_.empty()) {
    symbol([&](cv::Point p) { cv::circle(img, p, 5, kFrontierColour, cv::FILLED, cv::LINE_AA); },
           any_pruned ? "frontier, kept (id)" : "frontier (id)");
    if (any_pruned) {
      symbol(
          [&](cv::Point p) {
            cv::circle(img, p, 5, kPrunedColour, 2, cv::LINE_AA);
            Cross(img, p, 4, kPrunedColour, 1);
          },
          "frontier, pruned");
    }
  }
  if (o.trajectory && !trajectory_.empty()) {
    symbol(
        [&](cv::Point p) {
          cv::line(img, p + cv::Point(-7, 0), p + cv::Point(7, 0), kTrajectoryColour, 2);
          cv::circle(img, p, 3, kTrajectoryColour, cv::FILLED);
        },
        "trajectory, headings");
  }
  if (!o.highlighted.empty()) {
    symbol([&](cv::Point p) { cv::circle(img, p, 5, kHighlightColour, cv::FILLED, cv::LINE_AA); },
           "highlighted pose");
  }
  if (!o.marks.empty()) {
    symbol([&](cv::Point p) { Cross(img, p, 5, kMarkColour, 2); }, "named point");
  }
  // The scale bar (at the map's scale) and the environment frame's axes.
  const double metres = ScaleBarMetres((kPanel - 70) * options_.cell_size / s);
  const int bar = std::max(1, static_cast<int>(metres / options_.cell_size * s));
  y += 30;
  cv::line(img, {x, y}, {x + bar, y}, kInk, 3);
  cv::line(img, {x, y - 5}, {x, y + 5}, kInk, 2);
  cv::line(img, {x + bar, y - 5}, {x + bar, y + 5}, kInk, 2);
  Label(img, Metres(metres), {x + bar + 6, y + 5}, kInk);
  y += 46;
  const cv::Point axes(x + 4, y);
  cv::arrowedLine(img, axes, axes + cv::Point(24, 0), cv::Scalar(0, 0, 200), 2, cv::LINE_AA, 0,
                  0.3);
  cv::arrowedLine(img, axes, axes + cv::Point(0, -24), cv::Scalar(0, 150, 0), 2, cv::LINE_AA, 0,
                  0.3);
  Label(img, "x", axes + cv::Point(27, 5), cv::Scalar(0, 0, 200));
  Label(img, "y", axes + cv::Point(-3, -28), cv::Scalar(0, 150, 0));
  Label(img, "environment frame", axes + cv::Point(44, 0), kInk, 0.4);
  y += 22;
  char cell[48];
  std::snprintf(cell, sizeof cell, "cell %.2f m, north up", options_.cell_size);
  Label(img, cell, {x, y}, kInk, 0.4);
  return y;
}

cv::Mat OccupancyGrid::Render(const RenderOptions& o) const {
  const cv::Rect window = RenderWindow(o);
  const double s = RenderScale(o, window);
  const int si = std::max(1, static_cast<int>(s));  // sizes of what is drawn on the map
  constexpr int kPanel = 190;                       // the legend's width
  if (window.empty()) {
    cv::Mat img(std::max(120, 16 * si), std::max(200, 16 * si), CV_8UC3, kUnknownColour);
    Label(img, "nothing seen yet", {10, 30}, kInk, 0.5);
    return img;
  }
  const int map_w = std::max(1, static_cast<int>(window.width * s));
  const int map_h = std::max(1, static_cast<int>(window.height * s));
  const int legend_h = o.legend ? 400 : 0;  // at most; cropped to what it holds
  cv::Mat img(std::max(map_h, legend_h), map_w + (o.legend ? kPanel : 0), CV_8UC3,
              cv::Scalar(255, 255, 255));
  cv::Mat map = img(cv::Rect(0, 0, map_w, map_h));
  DrawCells(map, window, s);
  const bool any_pruned = DrawOverlays(map, o, window, s);
  if (!o.legend) return img;
  const int y = DrawLegend(img, o, map_w + 12, any_pruned, s);
  // As tall as the map or the legend, whichever is taller.
  return img.rowRange(0, std::min(img.rows, std::max(map_h, y + 12))).clone();
}

std::vector<uint8_t> OccupancyGrid::RenderPng(const RenderOptions& options) const {
  std::vector<uint8_t> png;
  // A map is mostly even areas: the strongest deflate halves the PNG for a few ms more, and
  // replies that carry two maps stay within one datagram.
  cv::imencode(".png", Render(options), png, {cv::IMWRITE_PNG_COMPRESSION, 9});
  return png;
}

std::vector<uint8_t> OccupancyGrid::Serialize() const {
  proto::OccupancyMapState m;
  m.set_cell_size(options_.cell_size);
  m.set_floor_z(options_.floor_z);
  m.set_min_obstacle_height(options_.min_obstacle_height);
  m.set_max_obstacle_height(options_.max_obstacle_height);
  m.set_max_depth(options_.max_depth);
  m.set_explored_radius(options_.explored_radius);
  m.set_pixel_stride(options_.pixel_stride);
  m.set_min_frontier_cells(options_.min_frontier_cells);
  m.set_frontier_match_distance(options_.frontier_match_distance);
  m.set_min_unknown_region(options_.min_unknown_region);
  m.set_origin_x(origin_.x());
  m.set_origin_y(origin_.y());
  m.set_width(cells_.cols);
  m.set_height(cells_.rows);
  if (!cells_.empty()) {
    m.set_cells(cells_.data, cells_.total());
    m.set_explored(explored_.data, explored_.total());
  }
  for (const Frontier& f : frontiers_) {
    auto* r = m.add_frontiers();
    r->set_id(f.id);
    r->set_x(f.point.x());
    r->set_y(f.point.y());
    r->set_cells(f.cells);
    r->set_centroid_x(f.centroid.x());
    r->set_centroid_y(f.centroid.y());
  }
  m.set_next_frontier_id(next_frontier_id_);
  m.set_refused_observations(refused_);
  for (const Pose& p : trajectory_) {
    auto* r = m.add_trajectory();
    r->mutable_position()->set_x(p.position.x());
    r->mutable_position()->set_y(p.position.y());
    r->mutable_position()->set_z(p.position.z());
    r->set_qx(p.orientation.x());
    r->set_qy(p.orientation.y());
    r->set_qz(p.orientation.z());
    r->set_qw(p.orientation.w());
  }
  std::vector<uint8_t> out(m.ByteSizeLong());
  m.SerializeToArray(out.data(), static_cast<int>(out.size()));
  return out;
}

Result<OccupancyGrid> OccupancyGrid::Deserialize(const std::vector<uint8_t>& bytes,
                                                 const MapOptions& base) {
  proto::OccupancyMapState m;
  if (!m.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) {
    return Status::DataLoss("occupancy map record is corrupt");
  }
  const size_t n = static_cast<size_t>(m.width()) * static_cast<size_t>(m.height());
  if (m.width() < 0 || m.height() < 0 || m.cells().size() != n || m.explored().size() != n ||
      !(m.cell_size() > 0) || !std::isfinite(m.origin_x()) || !std::isfinite(m.origin_y())) {
    return Status::DataLoss("occupancy map record has inconsistent sizes");
  }
  MapOptions o = base;
  o.cell_size = m.cell_size();
  o.floor_z = m.floor_z();
  o.min_obstacle_height = m.min_obstacle_height();
  o.max_obstacle_height = m.max_obstacle_height();
  o.max_depth = m.max_depth();
  o.explored_radius = m.explored_radius();
  o.pixel_stride = m.pixel_stride();
  o.min_frontier_cells = m.min_frontier_cells();
  o.frontier_match_distance = m.frontier_match_distance();
  o.min_unknown_region = m.min_unknown_region();
  OccupancyGrid map(o);
  map.origin_ = {m.origin_x(), m.origin_y()};
  if (n > 0) {
    map.cells_ = cv::Mat(m.height(), m.width(), CV_8UC1);
    map.explored_ = cv::Mat(m.height(), m.width(), CV_8UC1);
    std::memcpy(map.cells_.data, m.cells().data(), n);
    std::memcpy(map.explored_.data, m.explored().data(), n);
  }
  for (const auto& r : m.frontiers()) {
    map.frontiers_.push_back({r.id(), {r.x(), r.y()}, r.cells(), {r.centroid_x(), r.centroid_y()}});
  }
  map.next_frontier_id_ = m.next_frontier_id();
  map.refused_ = m.refused_observations();
  for (const auto& r : m.trajectory()) {
    Pose p;
    p.position = {r.position().x(), r.position().y(), r.position().z()};
    p.orientation = Eigen::Quaterniond(r.qw(), r.qx(), r.qy(), r.qz());
    map.trajectory_.push_back(p);
  }
  return map;
}

}  // namespace himm
