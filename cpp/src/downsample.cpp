// Voxel centroids with one hash lookup per point: numpy's unique + bincount sorted the whole
// cloud for what is a grouping.
#include "ess/downsample.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace ess {

Points voxelCentroids(const PointsRef& points, double voxel) {
  if (!(voxel > 0)) throw std::invalid_argument("voxel must be > 0");
  const Eigen::Index n = points.rows();
  std::vector<std::array<int64_t, 3>> cells;
  std::vector<Eigen::Index> rows;
  cells.reserve(n), rows.reserve(n);
  std::array<int64_t, 3> lo{INT64_MAX, INT64_MAX, INT64_MAX}, hi{INT64_MIN, INT64_MIN, INT64_MIN};
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!points.row(i).allFinite()) continue;
    std::array<int64_t, 3> c;
    for (int d = 0; d < 3; ++d) {
      c[d] = int64_t(std::floor(points(i, d) / voxel));  // numpy's floor(p / voxel)
      lo[d] = std::min(lo[d], c[d]), hi[d] = std::max(hi[d], c[d]);
    }
    cells.push_back(c);
    rows.push_back(i);
  }
  const size_t m = cells.size();
  // Cells relative to the lowest, packed 21 bits an axis: packed order is (x, y, z) order.
  bool packable = m > 0;
  for (int d = 0; d < 3 && packable; ++d) packable = uint64_t(hi[d] - lo[d]) < (uint64_t(1) << 21);
  std::vector<uint64_t> keys(m);
  if (packable) {
    for (size_t i = 0; i < m; ++i)
      keys[i] = (uint64_t(cells[i][0] - lo[0]) << 42) | (uint64_t(cells[i][1] - lo[1]) << 21) |
                uint64_t(cells[i][2] - lo[2]);
  } else {  // a huge extent at a tiny voxel: rank the distinct cells instead
    std::vector<size_t> order(m);
    std::iota(order.begin(), order.end(), size_t(0));
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return cells[a] < cells[b]; });
    uint64_t rank = 0;
    for (size_t j = 0; j < m; ++j) {
      if (j > 0 && cells[order[j]] != cells[order[j - 1]]) ++rank;
      keys[order[j]] = rank;
    }
  }
  // Groups in order of first appearance; sums in input order (as bincount adds them).
  std::unordered_map<uint64_t, size_t> group_of;
  group_of.reserve(m / 2 + 1);
  std::vector<uint64_t> group_key;
  std::vector<std::array<double, 4>> sums;  // x, y, z, count
  for (size_t i = 0; i < m; ++i) {
    const auto [it, added] = group_of.try_emplace(keys[i], group_key.size());
    if (added) {
      group_key.push_back(keys[i]);
      sums.push_back({0.0, 0.0, 0.0, 0.0});
    }
    std::array<double, 4>& s = sums[it->second];
    for (int d = 0; d < 3; ++d) s[d] += points(rows[i], d);
    s[3] += 1.0;
  }
  std::vector<size_t> order(group_key.size());
  std::iota(order.begin(), order.end(), size_t(0));
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return group_key[a] < group_key[b]; });
  Points out(Eigen::Index(order.size()), 3);
  for (size_t j = 0; j < order.size(); ++j)
    for (int d = 0; d < 3; ++d) out(Eigen::Index(j), d) = sums[order[j]][d] / sums[order[j]][3];
  return out;
}

}  // namespace ess
