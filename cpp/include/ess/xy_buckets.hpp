#pragma once
// A cloud's finite points bucketed into a coarse x-y grid (CSR of point indices): box crops
// that visit only the cells they overlap, and a cache-friendly spatial order of the points.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ess/types.hpp"

namespace ess {

class XYBuckets {
 public:
  // Buckets the finite points of `points` (whose memory must outlive this) into cells of `cell_m`
  // (doubled until the grid has at most 2^22 cells), on `threads` threads (<= 0: all). Inside
  // a cell the indices increase, whatever the thread count. Memory: 4 B per point.
  // Throws std::invalid_argument for 2^32 - 1 points or more.
  XYBuckets(const PointsFRef& points, double cell_m, int threads);

  int64_t cellCount() const { return int64_t(start_.empty() ? 0 : start_.size() - 1); }
  // The indices of cell c (row-major over x, then y) are index()[start(c) .. start(c+1)-1].
  int64_t start(int64_t c) const { return start_[c]; }
  const std::vector<uint32_t>& index() const { return index_; }

  // Indices (increasing inside each cell) of the finite points inside the closed box [lo, hi].
  std::vector<uint32_t> crop(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) const;

 private:
  int64_t cells(double extent) const;
  int64_t cellOf(const float* p) const;

  const float* row(int64_t j) const { return data_ + j * stride_; }

  const float* data_;  // the points' rows, `stride_` floats apart (not a Ref: no temporary)
  Eigen::Index stride_;
  double x0_ = 0, y0_ = 0, cell_ = 1;
  int64_t nx_ = 0, ny_ = 0;
  std::vector<int64_t> start_;
  std::vector<uint32_t> index_;
};

}  // namespace ess
