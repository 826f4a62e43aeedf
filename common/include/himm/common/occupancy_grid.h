#pragma once

// The grids behind OccupancyMap (himm/common/occupancy_map.h), as OpenCV matrices: inside
// himm only (not installed). The mapper, the map renders and the agent's planner work on the
// grid; a robot's code sees the OccupancyMap around it.

#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "himm/common/occupancy_map.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm {

// Not thread-safe: one owner at a time. A copy owns its grids (cv::Mat copies would share
// them), so a copy handed to a reader never changes under it.
class OccupancyGrid {
 public:
  explicit OccupancyGrid(MapOptions options = {});
  OccupancyGrid(const OccupancyGrid& other);
  OccupancyGrid& operator=(const OccupancyGrid& other);
  OccupancyGrid(OccupancyGrid&&) = default;
  OccupancyGrid& operator=(OccupancyGrid&&) = default;

  // Adds one observation: `depth_m` is CV_32FC1 metres (0 = no reading) of the image the
  // intrinsics describe; `pose` is the camera's. INVALID_ARGUMENT when the depth does not
  // match the intrinsics or the pose is not finite, OUT_OF_RANGE when the map would grow past
  // max_cells_per_side; the map is unchanged then. Updates the frontiers, unless
  // `update_frontiers` is false: a caller integrating several observations at once (the
  // mapper's batches) then calls UpdateFrontiers() after the last, which finds the same
  // frontiers on the same grid; ids are matched against the set before the batch.
  Status Integrate(const Pose& pose, const Intrinsics& intrinsics, const cv::Mat& depth_m,
                   bool update_frontiers = true);
  // Finds the frontiers of the grid as it is, from the last pose's position; a frontier keeps
  // the id of the one found before it within frontier_match_distance. Nothing before the
  // first observation.
  void UpdateFrontiers();

  CellState At(const Eigen::Vector2d& xy) const;
  bool Explored(const Eigen::Vector2d& xy) const;
  const std::vector<Frontier>& frontiers() const { return frontiers_; }
  const std::vector<Pose>& trajectory() const { return trajectory_; }
  // Observations Integrate refused and the mapper skipped, recorded with the map.
  uint32_t refused_observations() const { return refused_; }
  void NoteRefused() { ++refused_; }
  const MapOptions& options() const { return options_; }
  // World coordinates of the grid's lower-left corner, and its size in cells.
  Eigen::Vector2d origin() const { return origin_; }
  int width() const { return cells_.cols; }
  int height() const { return cells_.rows; }
  // CV_8UC1 grids, row 0 = lowest y: CellState values, and 0/1 explored flags.
  const cv::Mat& cells() const { return cells_; }
  const cv::Mat& explored() const { return explored_; }
  size_t CountCells(CellState state) const;
  size_t CountExplored() const;

  // A colour image of the map, cropped to what was seen plus options.margin_m: unknown grey,
  // free white (explored tinted green), obstacles black, the trajectory and camera headings
  // in blue, kept frontiers in orange and pruned ones as grey rings, each with its id,
  // highlighted poses in red, marks as named red crosses; with the legend panel on the
  // right, a scale bar and the x and y axes of the environment frame. North (+y) is up.
  cv::Mat Render(const RenderOptions& options = {}) const;
  // The part of the grid Render shows, in cells of the grid (it may reach past the grid's
  // edge, drawn unknown): what was seen plus the margin. Empty before the first observation.
  cv::Rect RenderWindow(const RenderOptions& options = {}) const;
  // The pixels per cell Render draws at: options.pixels_per_cell (at least 1), or less when
  // that would make the map part larger than options.max_pixels.
  double RenderScale(const RenderOptions& options = {}) const;
  // The same for a `window` RenderWindow(options) gave (which scans the whole grid).
  double RenderScale(const RenderOptions& options, const cv::Rect& window) const;
  // Render() encoded as PNG.
  std::vector<uint8_t> RenderPng(const RenderOptions& options = {}) const;

  // A compact binary form (protobuf himm.proto.OccupancyMapState), and back.
  std::vector<uint8_t> Serialize() const;
  // Reads what Serialize wrote; options the record does not hold (max_cells_per_side) come
  // from `base`. DATA_LOSS when the record is corrupt or inconsistent.
  static Result<OccupancyGrid> Deserialize(const std::vector<uint8_t>& bytes,
                                           const MapOptions& base = {});

 private:
  // Render's parts: the cells of `window` at `s` pixels a cell; the trajectory, poses,
  // frontiers, marks and origin over them (true when a pruned frontier was drawn); the legend
  // panel at column `x` (the row below its last line).
  void DrawCells(cv::Mat& map, const cv::Rect& window, double s) const;
  bool DrawOverlays(cv::Mat& map, const RenderOptions& o, const cv::Rect& window, double s) const;
  int DrawLegend(cv::Mat& img, const RenderOptions& o, int x, bool any_pruned, double s) const;
  // UpdateFrontiers' parts: the open unknown space, the frontiers beside it, their ids.
  cv::Mat OpenUnknown() const;
  std::vector<Frontier> FindFrontiers(const cv::Mat& open_unknown) const;
  void KeepFrontierIds(std::vector<Frontier>& found);

  cv::Point CellOf(const Eigen::Vector2d& xy) const;  // may lie outside the grid
  Eigen::Vector2d CentreOf(const cv::Point& cell) const;
  // Grows the grid to hold the box [lo, hi]; OUT_OF_RANGE (nothing changed) when it would
  // grow past max_cells_per_side, INVALID_ARGUMENT when the box is not finite.
  Status Cover(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi);
  // What the frame's depth hit in each cell of `window` (a part of the grid that holds every
  // reading within max_depth): kFloor, kObstacle, kCeiling or kNoHit (occupancy_map.cc).
  // Marks the frame's obstacle hits occupied and frees the cells along each ray from the
  // camera cell up to its end or the first blocking cell (an obstacle hit or a cell next to
  // one); `hits` covers `window` of the grid. Cells within options_.explored_radius that a
  // ray passes are explored.
  void TraceRays(const cv::Mat& hits, const cv::Rect& window, const cv::Point& cam_cell);
  // The robot stands on free ground: unknown cells of its footprint become free, and all of
  // them explored.
  void StandOnFreeGround(const cv::Point& cam_cell);
  cv::Mat FrameHits(const Pose& pose, const Intrinsics& k, const cv::Mat& depth,
                    const cv::Rect& window) const;

  MapOptions options_;
  uint32_t refused_ = 0;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  cv::Mat cells_;     // CV_8UC1 CellState, row 0 = lowest y
  cv::Mat explored_;  // CV_8UC1 0/1
  std::vector<Frontier> frontiers_;
  std::vector<Pose> trajectory_;
  uint32_t next_frontier_id_ = 1;
};

}  // namespace himm
