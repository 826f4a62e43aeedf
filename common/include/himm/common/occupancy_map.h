#pragma once

// The physical space of an episode: a 2D occupancy exploration map built from depth images
// and camera poses, and the frontiers of its free space.
//
// Frame: the environment's x-y plane, z up (ROS REP-103); `MapOptions::floor_z` is the floor
// height. Cells are square; the grid grows in chunks whenever a reading falls outside it.
// Integration is incremental: each observation touches only the cells its rays cross.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "himm/common/raw_image.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm {

struct MapOptions {
  // Side of a cell. Default: 0.1 m.
  double cell_size = 0.1;
  // Height of the floor in the environment frame. Default: 0 m.
  double floor_z = 0.0;
  // Points between these heights above the floor are obstacles; lower ones are floor, higher
  // ones ceiling. Default: 0.2 m and 1.8 m.
  double min_obstacle_height = 0.2;
  double max_obstacle_height = 1.8;
  // Depth readings beyond this are ignored. Default: 5 m.
  double max_depth = 5.0;
  // Cells seen within this distance of the camera count as explored. Default: 1.7 m.
  double explored_radius = 1.7;
  // Every n-th depth pixel in each direction is integrated; 0 picks n so that about 160
  // columns are sampled (1 for 160x120, 4 for 640x480). Default: 0.
  int pixel_stride = 0;
  // Frontier clusters smaller than this many cells are dropped. Default: 5.
  int min_frontier_cells = 5;
  // Unknown pockets enclosed by known cells and smaller than this (under furniture, inside a
  // cupboard) lead nowhere and make no frontier. Default: 1 m^2.
  double min_unknown_region = 1.0;
  // A frontier keeps its id when its new representative lies this close to its old one.
  // Default: 1.0 m.
  double frontier_match_distance = 1.0;
  // The grid never grows past this many cells on a side (409.6 m at 0.1 m cells); an
  // observation that would grow it further is refused by Integrate. Default: 4096.
  int max_cells_per_side = 4096;
};

enum class CellState : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

inline constexpr size_t kDefaultMaxRenderPixels = size_t{8} << 20;

// Drawing options for OccupancyMap::Render.
struct RenderOptions {
  int pixels_per_cell = 4;
  bool frontiers = true;
  bool trajectory = true;
  std::vector<Pose> highlighted;  // e.g. the poses of retrieved observations
  // Frontiers drawn as pruned (a grey ring with a cross) rather than kept.
  std::vector<uint32_t> pruned_frontiers;
  // Labelled points: a recalled target, an object instance, a goal (a red cross, named).
  std::vector<MapMark> marks;
  // Around what was seen (known cells, the trajectory, the poses, frontiers and marks), this
  // much of the grid is shown; the rest is cropped. Default: 1 m.
  double margin_m = 1.0;
  // A legend panel (what each colour and symbol is), a scale bar in metres and the
  // environment frame's axes. Default: true.
  bool legend = true;
  // Most pixels of the map part of the picture: past it the map is drawn at fewer pixels per
  // cell (whole ones while at least one, else a fraction, sampling the cells), so that no ask
  // and no map can make a picture larger than this. Default: 8 Mi pixels (24 MiB as BGR).
  size_t max_pixels = kDefaultMaxRenderPixels;
};

class OccupancyGrid;  // the grids themselves (himm/common/occupancy_grid.h, inside himm)

// Not thread-safe: one owner at a time. A copy owns its grids, so a copy handed to a reader
// never changes under it.
class OccupancyMap {
 public:
  explicit OccupancyMap(MapOptions options = {});
  explicit OccupancyMap(OccupancyGrid grid);
  ~OccupancyMap();
  OccupancyMap(const OccupancyMap& other);
  OccupancyMap& operator=(const OccupancyMap& other);
  OccupancyMap(OccupancyMap&&) noexcept;
  OccupancyMap& operator=(OccupancyMap&&) noexcept;

  // Adds one observation: `depth_m` is a kDepth32F image (metres, 0 = no reading) of the
  // image the intrinsics describe; `pose` is the camera's. INVALID_ARGUMENT when the depth
  // does not match the intrinsics or the pose is not finite, OUT_OF_RANGE when the map would
  // grow past max_cells_per_side; the map is unchanged then. Updates the frontiers, unless
  // `update_frontiers` is false: a caller integrating several observations at once then
  // calls UpdateFrontiers() after the last, which finds the same frontiers on the same grid.
  Status Integrate(const Pose& pose, const Intrinsics& intrinsics, const RawImage& depth_m,
                   bool update_frontiers = true);
  // Finds the frontiers of the grid as it is, from the last pose's position; a frontier keeps
  // the id of the one found before it within frontier_match_distance.
  void UpdateFrontiers();

  CellState At(const Eigen::Vector2d& xy) const;
  bool Explored(const Eigen::Vector2d& xy) const;
  const std::vector<Frontier>& frontiers() const;
  const std::vector<Pose>& trajectory() const;
  // Observations Integrate refused and the mapper skipped, recorded with the map.
  uint32_t refused_observations() const;
  void NoteRefused();
  const MapOptions& options() const;
  // World coordinates of the grid's lower-left corner, and its size in cells.
  Eigen::Vector2d origin() const;
  int width() const;
  int height() const;
  // kGray8 images of the grid, row 0 = lowest y: CellState values, and 0/1 explored flags.
  RawImage Cells() const;
  RawImage ExploredCells() const;
  size_t CountCells(CellState state) const;
  size_t CountExplored() const;

  // A kBgr8 picture of the map, cropped to what was seen plus options.margin_m: unknown grey,
  // free white (explored tinted green), obstacles black, the trajectory and camera headings
  // in blue, kept frontiers in orange and pruned ones as grey rings, each with its id,
  // highlighted poses in red, marks as named red crosses; with the legend panel on the
  // right, a scale bar and the x and y axes of the environment frame. North (+y) is up.
  RawImage Render(const RenderOptions& options = {}) const;
  // The pixels per cell Render draws at: options.pixels_per_cell (at least 1), or less when
  // that would make the map part larger than options.max_pixels.
  double RenderScale(const RenderOptions& options = {}) const;
  // Render() encoded as PNG.
  std::vector<uint8_t> RenderPng(const RenderOptions& options = {}) const;

  // A compact binary form (protobuf himm.proto.OccupancyMapState), and back.
  std::vector<uint8_t> Serialize() const;
  // Reads what Serialize wrote; options the record does not hold (max_cells_per_side) come
  // from `base`. DATA_LOSS when the record is corrupt or inconsistent.
  static Result<OccupancyMap> Deserialize(const std::vector<uint8_t>& bytes,
                                          const MapOptions& base = {});

  // The grids themselves, for himm's own code (himm/common/occupancy_grid.h).
  const OccupancyGrid& grid() const { return *grid_; }
  OccupancyGrid& grid() { return *grid_; }

 private:
  std::unique_ptr<OccupancyGrid> grid_;  // never null
};

}  // namespace himm
