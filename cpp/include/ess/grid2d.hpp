#pragma once
// Grid2D: the 2D occupancy grid of the PK phase (thesis §3.3.1, §3.3.2, §3.3.5): projection of
// a 3D OcTree over a z band, inflation, reachability, Dijkstra, and the 2D visited-cell sets
// built from precomputed Bresenham rays.
#include <octomap/OcTree.h>

#include <cstdint>
#include <vector>

#include "ess/types.hpp"

namespace ess {

class DenseGrid;

// Integer cells (x, y), one per row.
using Cells = Eigen::Matrix<int32_t, Eigen::Dynamic, 2, Eigen::RowMajor>;
using CellsRef = Eigen::Ref<const Cells>;

// Bresenham rays from (0,0), stored one after the other: ray i is rows
// [starts[i], starts[i+1]) of `offsets`, (0,0) first and its end point last.
struct RayOffsets {
  Cells offsets;
  std::vector<int64_t> starts{0};
  size_t numRays() const { return starts.size() - 1; }
};

// All cells of the Bresenham line from a to b, both included, in order from a.
Cells bresenhamLine(int x0, int y0, int x1, int y1);
// Eq. 3.1–3.2: (floor(R cos θ), floor(R sin θ)) for θ = -180°, -180° + step, ... < 180°,
// duplicates removed (first occurrence kept, so the order follows θ). R in cells.
Cells circlePointsAngle(double radius, double step_deg);
// Midpoint (Bresenham) circle of integer radius: one octant mirrored 8 ways, unique,
// ordered by angle from -180°.
Cells circlePointsBresenham(int radius);
// One Bresenham ray from (0,0) to each end point.
RayOffsets rayOffsets(const CellsRef& endpoints);

class Grid2D {
 public:
  static constexpr uint8_t kFreeCell = 0;
  static constexpr uint8_t kOccupiedCell = 1;
  static constexpr uint8_t kUnknownCell = 255;

  // Cells are stored x fastest: index = y * width + x (numpy shape (height, width)).
  // origin = world (x, y) of the lower corner of cell (0, 0).
  Grid2D(int width, int height, double resolution, double origin_x, double origin_y,
         uint8_t fill = kUnknownCell);

  // §3.3.1 projection. Voxels count when their centre z is in [z_min, z_max] (so the default
  // 0.1–0.9 m band at 0.1 m takes exactly the 8 voxel layers between 0.1 and 0.9 m). A cell
  // is occupied if any such voxel above it is occupied, free if one is free and none is
  // occupied, unknown otherwise. Cell size = tree resolution and cell (i, j) is the column of
  // keys (key_min_x + i, key_min_y + j), over the xy footprint of all the tree's leaves.
  static Grid2D fromOcTree(const octomap::OcTree& tree, double z_min = 0.1, double z_max = 0.9);
  // The same projection of a current snapshot of the tree (DenseGrid::fromMap, any padding):
  // the same cells, origin and size, from an array pass instead of a tree walk.
  static Grid2D fromDenseGrid(const DenseGrid& grid, double z_min = 0.1, double z_max = 0.9);

  int width() const { return width_; }
  int height() const { return height_; }
  double resolution() const { return resolution_; }
  double originX() const { return origin_x_; }
  double originY() const { return origin_y_; }
  size_t size() const { return data_.size(); }
  uint8_t* data() { return data_.data(); }
  const uint8_t* data() const { return data_.data(); }

  int64_t index(int x, int y) const { return int64_t(y) * width_ + x; }
  bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < width_ && y < height_; }
  uint8_t at(int x, int y) const { return data_[index(x, y)]; }
  void set(int x, int y, uint8_t value) { data_[index(x, y)] = value; }
  bool isFree(int x, int y) const { return inside(x, y) && at(x, y) == kFreeCell; }
  size_t count(uint8_t value) const;

  // floor((p - origin) / resolution); may lie outside the grid.
  Eigen::Vector2i worldToCell(double x, double y) const;
  // Centre of the cell.
  Eigen::Vector2d cellToWorld(int x, int y) const;

  // Morphological dilation of the occupied cells (and of unknown ones if asked) by a disk of
  // `radius` metres: every cell whose centre is within radius of a source cell's centre
  // becomes occupied; the others keep their value. Exact Euclidean distance transform.
  Grid2D inflated(double radius, bool unknown_as_occupied = false) const;

  // 1 for every free cell reachable from the start over free cells (8-connected), else 0.
  // A start that is not free reaches nothing.
  std::vector<uint8_t> reachable(int sx, int sy) const;

  // Dijkstra over free cells, 8-connected, costs 1 and √2 (in cells; times resolution for
  // metres). Unreachable cells (and all cells if the start is not free) are +inf.
  std::vector<double> distancesFrom(int sx, int sy) const;
  // Cells of a shortest path from start to goal, both included; empty if unreachable.
  Cells shortestPath(int sx, int sy, int gx, int gy) const;
  // Shortest-path distances (cells) between all pairs, one Dijkstra per cell in parallel.
  Eigen::MatrixXd pairwiseDistances(const CellsRef& cells) const;

  // §3.3.2: flat indices (sorted, unique) of the cells the rays visit from (x, y).
  std::vector<int64_t> visitedCells(int x, int y, const RayOffsets& rays, double min_range) const;
  std::vector<std::vector<int64_t>> visitedCellsBatch(const CellsRef& positions,
                                                      const RayOffsets& rays,
                                                      double min_range) const;

 private:
  // Settles cells from `source` until every cell of `targets` is settled (empty: all).
  void dijkstra(int64_t source, const std::vector<int64_t>& targets, std::vector<double>& dist,
                std::vector<int64_t>* parent) const;

  int width_;
  int height_;
  double resolution_;
  double origin_x_;
  double origin_y_;
  std::vector<uint8_t> data_;
};

}  // namespace ess
