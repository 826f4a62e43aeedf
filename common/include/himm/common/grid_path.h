#pragma once

// Shortest paths on a 2D grid: an 8-connected Dijkstra distance field with octile steps,
// and the path that descends it. Used by the agent to plan on its occupancy map and by the
// simulator for ground-truth geodesic distances.

#include <opencv2/core.hpp>
#include <vector>

namespace himm {

// `cost` is CV_32FC1: the price of entering each cell (>= 1 for passable cells, in cell
// lengths), or +infinity where the cell cannot be entered. The result is CV_32FC1: the
// cheapest cost from any of `sources` to each cell, +infinity where no path exists. Sources
// outside the grid or on blocked cells are ignored.
cv::Mat DistanceField(const cv::Mat& cost, const std::vector<cv::Point>& sources);

// The cells from `from` down the field to a source (both ends included): each step moves to
// the neighbour with the smallest value. Empty when `from` is unreachable.
std::vector<cv::Point> DescendField(const cv::Mat& field, cv::Point from);

// Whether `p` lies on the grid.
inline bool OnGrid(const cv::Mat& grid, cv::Point p) {
  return p.x >= 0 && p.y >= 0 && p.x < grid.cols && p.y < grid.rows;
}

}  // namespace himm
