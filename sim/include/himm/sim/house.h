#pragma once

// Procedurally generated houses for the himm simulator: rectangular rooms of typed kinds
// split from a rectangular floor plan, doors between neighbouring rooms, and objects placed
// with room-type priors and colour attributes. Everything follows from one seed.
//
// Frame: x east, y north, z up, metres; the house occupies [0, width] x [0, depth]. Walls are
// floor-to-ceiling; objects are axis-aligned boxes standing on the floor.

#include <Eigen/Core>
#include <cstdint>
#include <initializer_list>
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

namespace himm::sim {

enum class RoomType { kKitchen, kBedroom, kBathroom, kLivingRoom, kOffice, kCorridor };
inline constexpr RoomType kRoomTypes[] = {RoomType::kKitchen,  RoomType::kBedroom,
                                          RoomType::kBathroom, RoomType::kLivingRoom,
                                          RoomType::kOffice,   RoomType::kCorridor};
// "kitchen", "bedroom", "bathroom", "living room", "office", "corridor".
std::string_view ToString(RoomType t);

// The colour attributes objects come in, with their display colours (BGR).
struct ColourName {
  std::string_view name;
  cv::Vec3b bgr;
};
const std::vector<ColourName>& Colours();

// An object category: its size and how likely each room type holds one.
struct Category {
  std::string_view name;
  double width, depth, height;  // metres; width along the wall it stands against
  float prior[6];               // weight per RoomType, in kRoomTypes order
  bool movable;                 // may move between episodes (dynamic environments)
};
const std::vector<Category>& Categories();
const Category* FindCategory(std::string_view name);

struct Room {
  int index = 0;
  RoomType type = RoomType::kCorridor;
  Eigen::Vector2d min, max;  // the room's floor, inside the walls' centre lines
  cv::Vec3b wall_bgr, floor_bgr;
  double stripe_period = 0.5;  // wall texture, metres
  double tile = 0.4;           // floor texture, metres
};

struct Door {
  int room_a = 0, room_b = 0;
  Eigen::Vector2d centre;
  bool vertical = false;  // in a wall running north-south
};

struct Object {
  std::string id;  // "obj-07"
  std::string category;
  std::string colour;
  int room = 0;
  Eigen::Vector3d min, max;
  Eigen::Vector2d centre() const { return 0.5 * (min + max).head<2>(); }
};

struct HouseOptions {
  double min_width = 11, max_width = 15;  // metres
  double min_depth = 8, max_depth = 11;
  int min_rooms = 5, max_rooms = 7;
  double min_room_side = 2.6;
  double wall_thickness = 0.1;
  double door_width = 0.9;
  double extra_door_probability = 0.3;  // doors beyond the spanning tree
  double grid_cell = 0.05;              // metres; the geometry grid
  double robot_radius = 0.18;           // kept clear to keep every room reachable
};

// A house: its plan, its objects and the grids derived from them.
class House {
 public:
  std::string id;
  uint64_t seed = 0;
  double width = 0, depth = 0;
  double wall_height = 2.5;
  std::vector<Room> rooms;
  std::vector<Door> doors;
  std::vector<Object> objects;
  HouseOptions options;

  // The room whose floor holds `xy`, if any (walls belong to none).
  std::optional<int> RoomAt(const Eigen::Vector2d& xy) const;
  // Grids of options.grid_cell, row 0 = lowest y. Walls only (rays); walls and objects
  // (collisions).
  const cv::Mat& walls() const { return walls_; }
  const cv::Mat& obstacles() const { return obstacles_; }
  // obstacles() grown by options.robot_radius: where the robot's centre cannot be.
  const cv::Mat& inflated() const { return inflated_; }
  cv::Point CellOf(const Eigen::Vector2d& xy) const;
  Eigen::Vector2d CentreOf(cv::Point cell) const;
  bool WallAt(const Eigen::Vector2d& xy) const;
  // Where a disc of options.robot_radius centred at `xy` touches no wall or object.
  bool Free(const Eigen::Vector2d& xy) const;
  // Redraws the obstacle grid after objects changed.
  void RebuildGrids();
  // A top-down plan: rooms tinted by type and labelled, walls, objects with their ids.
  cv::Mat RenderPlan(int pixels_per_metre = 40) const;

 private:
  cv::Mat walls_, obstacles_, inflated_;  // CV_8UC1 0/1
};

// A seed derived from others (FNV-1a over the values): houses, episodes, tasks and noise each
// get their own stream from the fleet seed.
uint64_t SeedOf(std::initializer_list<uint64_t> parts);

// Generates the house for `seed`; `id` names it.
House GenerateHouse(const std::string& id, uint64_t seed, const HouseOptions& options = {});

// Dynamic environments: each movable object moves, with `probability`, to another place its
// category's priors allow (possibly another room). Returns the ids of the objects moved.
std::vector<std::string> MoveObjects(House& house, uint64_t seed, double probability);

}  // namespace himm::sim
