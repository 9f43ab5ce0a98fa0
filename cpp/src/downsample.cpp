// Voxel centroids and first points with one hash lookup per point: numpy's unique + bincount
// sorted the whole cloud for what is a grouping.
#include "ess/downsample.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <vector>

namespace ess {

namespace {

// The cell floor(p / voxel) of every finite row as one key: packed 21 bits an axis relative
// to the lowest cell (packed order is (x, y, z) order), or, for an extent too wide to pack,
// the rank of the cell among the distinct cells. rows: the finite rows, in input order.
void cellKeys(const PointsRef& points, double voxel, std::vector<uint64_t>& keys,
              std::vector<Eigen::Index>& rows) {
  if (!(voxel > 0)) throw std::invalid_argument("voxel must be > 0");
  const Eigen::Index n = points.rows();
  auto cell = [&](Eigen::Index i, int d) {
    return int64_t(std::floor(points(i, d) / voxel));  // numpy's floor(p / voxel)
  };
  // Two passes (the box, then the keys) rather than a stored cell per point: a TLS scan's
  // millions of points would need another hundred MB.
  rows.reserve(n);
  std::array<int64_t, 3> lo{INT64_MAX, INT64_MAX, INT64_MAX}, hi{INT64_MIN, INT64_MIN, INT64_MIN};
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!points.row(i).allFinite()) continue;
    for (int d = 0; d < 3; ++d) {
      const int64_t c = cell(i, d);
      lo[d] = std::min(lo[d], c), hi[d] = std::max(hi[d], c);
    }
    rows.push_back(i);
  }
  const size_t m = rows.size();
  bool packable = m > 0;
  for (int d = 0; d < 3 && packable; ++d) packable = uint64_t(hi[d] - lo[d]) < (uint64_t(1) << 21);
  keys.resize(m);
  if (packable) {
    for (size_t j = 0; j < m; ++j) {
      const Eigen::Index i = rows[j];
      keys[j] = (uint64_t(cell(i, 0) - lo[0]) << 42) | (uint64_t(cell(i, 1) - lo[1]) << 21) |
                uint64_t(cell(i, 2) - lo[2]);
    }
    return;
  }
  std::vector<std::array<int64_t, 3>> cells(m);
  for (size_t j = 0; j < m; ++j) cells[j] = {cell(rows[j], 0), cell(rows[j], 1), cell(rows[j], 2)};
  std::vector<size_t> order(m);
  std::iota(order.begin(), order.end(), size_t(0));
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return cells[a] < cells[b]; });
  uint64_t rank = 0;
  for (size_t j = 0; j < m; ++j) {
    if (j > 0 && cells[order[j]] != cells[order[j - 1]]) ++rank;
    keys[order[j]] = rank;
  }
}

// A set of keys by open addressing over key + 1 (0: empty), at most half full: a TLS scan
// has millions of points, and a node-based set or map costs more than the rest of the pass.
class KeySet {
 public:
  explicit KeySet(size_t keys) {
    while ((size_t(1) << bits_) < 2 * keys) ++bits_;
    table_.assign(size_t(1) << bits_, 0);
  }
  size_t slots() const { return table_.size(); }
  // The slot of `key` (stable: nothing is ever removed); added: it was not in the set yet.
  size_t insert(uint64_t key, bool& added) {
    const uint64_t k = key + 1;
    size_t slot = size_t((k * 0x9E3779B97F4A7C15ull) >> (64 - bits_));  // Fibonacci hashing
    while (table_[slot] != 0 && table_[slot] != k) slot = (slot + 1) & (table_.size() - 1);
    added = table_[slot] == 0;
    table_[slot] = k;
    return slot;
  }

 private:
  int bits_ = 4;
  std::vector<uint64_t> table_;
};

}  // namespace

Points voxelCentroids(const PointsRef& points, double voxel) {
  std::vector<uint64_t> keys;
  std::vector<Eigen::Index> rows;
  cellKeys(points, voxel, keys, rows);
  const size_t m = keys.size();
  // Groups in order of first appearance; sums in input order (as bincount adds them).
  KeySet set(m);
  std::vector<uint32_t> group_of(set.slots());  // per slot of the set
  std::vector<uint64_t> group_key;
  std::vector<std::array<double, 4>> sums;  // x, y, z, count
  for (size_t i = 0; i < m; ++i) {
    bool added;
    const size_t slot = set.insert(keys[i], added);
    if (added) {
      group_of[slot] = uint32_t(group_key.size());
      group_key.push_back(keys[i]);
      sums.push_back({0.0, 0.0, 0.0, 0.0});
    }
    std::array<double, 4>& s = sums[group_of[slot]];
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

std::vector<int64_t> firstPerVoxel(const PointsRef& points, double voxel) {
  std::vector<uint64_t> keys;
  std::vector<Eigen::Index> rows;
  cellKeys(points, voxel, keys, rows);
  KeySet set(keys.size());
  std::vector<int64_t> first;
  for (size_t i = 0; i < keys.size(); ++i) {
    bool added;
    set.insert(keys[i], added);
    if (added) first.push_back(int64_t(rows[i]));
  }
  return first;
}

}  // namespace ess
