#include "himm/common/occupancy_map.h"

#include <utility>

#include "himm/common/image_cv.h"
#include "himm/common/occupancy_grid.h"

namespace himm {

OccupancyMap::OccupancyMap(MapOptions options) : grid_(std::make_unique<OccupancyGrid>(options)) {}
OccupancyMap::OccupancyMap(OccupancyGrid grid)
    : grid_(std::make_unique<OccupancyGrid>(std::move(grid))) {}
OccupancyMap::~OccupancyMap() = default;
OccupancyMap::OccupancyMap(const OccupancyMap& other)
    : grid_(std::make_unique<OccupancyGrid>(*other.grid_)) {}
OccupancyMap& OccupancyMap::operator=(const OccupancyMap& other) {
  if (this != &other) *grid_ = *other.grid_;
  return *this;
}
// A map moved from is an empty one with the same options, never one without a grid.
OccupancyMap::OccupancyMap(OccupancyMap&& other) noexcept
    : grid_(std::exchange(other.grid_, std::make_unique<OccupancyGrid>(other.grid_->options()))) {}
OccupancyMap& OccupancyMap::operator=(OccupancyMap&& other) noexcept {
  std::swap(grid_, other.grid_);
  return *this;
}

// The grid checks the depth's type and size (a kGray8 image is a CV_8UC1 matrix to it).
Status OccupancyMap::Integrate(const Pose& pose, const Intrinsics& intrinsics,
                               const RawImage& depth_m, bool update_frontiers) {
  return grid_->Integrate(pose, intrinsics, MatOf(depth_m), update_frontiers);
}
void OccupancyMap::UpdateFrontiers() { grid_->UpdateFrontiers(); }

CellState OccupancyMap::At(const Eigen::Vector2d& xy) const { return grid_->At(xy); }
bool OccupancyMap::Explored(const Eigen::Vector2d& xy) const { return grid_->Explored(xy); }
const std::vector<Frontier>& OccupancyMap::frontiers() const { return grid_->frontiers(); }
const std::vector<Pose>& OccupancyMap::trajectory() const { return grid_->trajectory(); }
uint32_t OccupancyMap::refused_observations() const { return grid_->refused_observations(); }
void OccupancyMap::NoteRefused() { grid_->NoteRefused(); }
const MapOptions& OccupancyMap::options() const { return grid_->options(); }
Eigen::Vector2d OccupancyMap::origin() const { return grid_->origin(); }
int OccupancyMap::width() const { return grid_->width(); }
int OccupancyMap::height() const { return grid_->height(); }
RawImage OccupancyMap::Cells() const { return ImageOf(grid_->cells()); }
RawImage OccupancyMap::ExploredCells() const { return ImageOf(grid_->explored()); }
size_t OccupancyMap::CountCells(CellState state) const { return grid_->CountCells(state); }
size_t OccupancyMap::CountExplored() const { return grid_->CountExplored(); }

RawImage OccupancyMap::Render(const RenderOptions& options) const {
  return ImageOf(grid_->Render(options));
}
double OccupancyMap::RenderScale(const RenderOptions& options) const {
  return grid_->RenderScale(options);
}
std::vector<uint8_t> OccupancyMap::RenderPng(const RenderOptions& options) const {
  return grid_->RenderPng(options);
}

std::vector<uint8_t> OccupancyMap::Serialize() const { return grid_->Serialize(); }
Result<OccupancyMap> OccupancyMap::Deserialize(const std::vector<uint8_t>& bytes,
                                               const MapOptions& base) {
  HIMM_ASSIGN_OR_RETURN(OccupancyGrid grid, OccupancyGrid::Deserialize(bytes, base));
  return OccupancyMap(std::move(grid));
}

}  // namespace himm
