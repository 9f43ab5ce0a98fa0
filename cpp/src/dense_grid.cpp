#include "ess/dense_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ess/clearance.hpp"
#include "ess/keys.hpp"
#include "ess/leaf_updates.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/octree_walk.hpp"
#include "ess/parallel.hpp"

namespace ess {

DenseGrid::DenseGrid(double resolution, const octomap::OcTreeKey& min_key,
                     const std::array<int, 3>& dims)
    : keys_(resolution), min_key_(min_key), dims_(dims) {
  for (int d = 0; d < 3; ++d)
    // Keys 0 and 65535 stay outside, so a ray inside the grid can never overflow the key range.
    if (dims[d] < 0 || (dims[d] > 0 && (min_key[d] < 1 || int(min_key[d]) + dims[d] > 65535)))
      throw std::invalid_argument("DenseGrid box must lie within keys 1..65534");
  data_.assign(size_t(dims[0]) * dims[1] * dims[2], int8_t(kUnknown));
}

void DenseGrid::refreshClearance() {
  for (int d = 0; d < 3; ++d) brick_dims_[d] = (dims_[d] + (1 << kBrickShift) - 1) >> kBrickShift;
  const size_t n_bricks = size_t(brick_dims_[0]) * brick_dims_[1] * brick_dims_[2];
  // The two fields (and their bit words) are independent: one thread each.
#pragma omp parallel for num_threads(2) schedule(static, 1)
  for (int field = 0; field < 2; ++field) {
    const bool ignore_unknown = field == 0;
    const std::vector<uint8_t> fine =
        chessboardClearance(data_, dims_, !ignore_unknown, !ignore_unknown);
    std::vector<uint8_t>& coarse = ignore_unknown ? clearance_occupied_ : clearance_stopping_;
    std::vector<uint64_t>& words = ignore_unknown ? brick_occupied_ : brick_known_;
    coarse.assign(n_bricks, 255);
    words.assign(n_bricks, 0);
    // A row's voxels a brick (kSide along x) at a time: their minimum and their bits.
    constexpr int kSide = 1 << kBrickShift;
    const int8_t want = ignore_unknown ? int8_t(kOccupied) : int8_t(kUnknown);
    for (int z = 0; z < dims_[2]; ++z)
      for (int y = 0; y < dims_[1]; ++y) {
        const size_t row = brickIndex(0, y, z), first = linear(0, y, z);
        const uint8_t* f = &fine[first];
        const int8_t* s = &data_[first];
        const unsigned shift = brickBit(0, y, z);
        for (int x0 = 0, b = 0; x0 < dims_[0]; x0 += kSide, ++b) {
          const int n = std::min(kSide, dims_[0] - x0);
          uint8_t c = coarse[row + b];
          unsigned bits = 0;
          for (int j = 0; j < n; ++j) {
            c = std::min(c, f[x0 + j]);
            // occupied (ignore_unknown's field), known (the other's)
            bits |= unsigned(ignore_unknown ? s[x0 + j] == want : s[x0 + j] != want) << j;
          }
          coarse[row + b] = c;
          words[row + b] |= uint64_t(bits) << shift;
        }
      }
  }
  clearance_valid_ = true;
}

uint8_t DenseGrid::clearance(const octomap::OcTreeKey& key, bool ignore_unknown) const {
  if (!clearance_valid_ || !inside(key)) return 0;
  return (ignore_unknown ? clearance_occupied_ : clearance_stopping_)[brickIndex(
      int(key[0]) - min_key_[0], int(key[1]) - min_key_[1], int(key[2]) - min_key_[2])];
}

namespace {

// fromMap's box: the leaves' box grown by `padding` (kept inside keys 1..65534); dims all 0
// for a map without leaves.
void mapBox(const octomap::OcTree& tree, int padding, octomap::OcTreeKey& min_key,
            std::array<int, 3>& dims) {
  std::array<int, 3> lo, hi;
  leafKeyBox(tree, lo, hi);
  if (hi[0] < 0) {
    min_key = octomap::OcTreeKey(kKeyCenter, kKeyCenter, kKeyCenter), dims = {0, 0, 0};
    return;
  }
  for (int d = 0; d < 3; ++d) {
    const int a = std::max(1, lo[d] - padding), b = std::min(65534, hi[d] + padding);
    min_key[d] = octomap::key_type(a);
    dims[d] = b - a + 1;
  }
}

}  // namespace

DenseGrid DenseGrid::fromMap(const OccupancyMap& map, int padding, bool clearance) {
  const octomap::OcTree& tree = map.tree();
  octomap::OcTreeKey min_key;
  std::array<int, 3> dims;
  mapBox(tree, padding, min_key, dims);
  DenseGrid grid(tree.getResolution(), min_key, dims);
  grid.padding_ = padding;
  if (dims[0] > 0) grid.update(map, clearance);
  return grid;
}

void DenseGrid::growTo(const OccupancyMap& map) {
  octomap::OcTreeKey min_key;
  std::array<int, 3> dims;
  mapBox(map.tree(), padding_, min_key, dims);
  resizeTo(min_key, dims);
}

void DenseGrid::applyChanges(const std::vector<uint64_t>& changes) {
  if (changes.empty()) return;
  // The box fromMap would now give: the leaves' box grows only by new voxels, which are all
  // changes (unknown before), and growing by the padding commutes with the union of boxes.
  int lo[3], hi[3];
  for (int d = 0; d < 3; ++d) {
    lo[d] = dims_[d] > 0 ? int(min_key_[d]) : 65535;
    hi[d] = dims_[d] > 0 ? int(min_key_[d]) + dims_[d] - 1 : -1;
  }
  for (const uint64_t c : changes) {
    const octomap::OcTreeKey k = unpackKey(c);
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::min(lo[d], std::max(1, int(k[d]) - padding_));
      hi[d] = std::max(hi[d], std::min(65534, int(k[d]) + padding_));
    }
  }
  octomap::OcTreeKey min_key;
  std::array<int, 3> dims;
  for (int d = 0; d < 3; ++d) min_key[d] = octomap::key_type(lo[d]), dims[d] = hi[d] - lo[d] + 1;
  resizeTo(min_key, dims);
  for (const uint64_t c : changes) {  // a key 0 or 65535 lies outside every grid
    const octomap::OcTreeKey k = unpackKey(c);
    if (inside(k)) data_[index(k)] = (c & kChangedToOccupied) ? kOccupied : kFree;
  }
  clearance_valid_ = false;
}

void DenseGrid::resizeTo(const octomap::OcTreeKey& min_key, const std::array<int, 3>& dims) {
  if (min_key == min_key_ && dims == dims_) return;
  DenseGrid grown(resolution(), min_key, dims);
  grown.padding_ = padding_;
  int a[3], b[3];  // the overlap, in keys
  for (int d = 0; d < 3; ++d) {
    a[d] = std::max(int(min_key[d]), int(min_key_[d]));
    b[d] = std::min(int(min_key[d]) + dims[d], int(min_key_[d]) + dims_[d]);
  }
  if (a[0] < b[0] && a[1] < b[1] && a[2] < b[2])
    for (int z = a[2]; z < b[2]; ++z)
      for (int y = a[1]; y < b[1]; ++y) {
        const octomap::OcTreeKey from(a[0], y, z);
        std::copy_n(&data_[index(from)], b[0] - a[0], &grown.data_[grown.index(from)]);
      }
  *this = std::move(grown);
}

void DenseGrid::update(const OccupancyMap& map, bool clearance) {
  const octomap::OcTree& tree = map.tree();
  if (std::abs(tree.getResolution() - resolution()) > 1e-12)
    throw std::invalid_argument("DenseGrid::update: map resolution differs from the grid's");
  std::fill(data_.begin(), data_.end(), int8_t(kUnknown));
  const std::vector<LeafRef> parts = walkParts(tree);
  // Leaves are disjoint: threads write disjoint voxels.
#pragma omp parallel for schedule(dynamic, 4)
  for (size_t p = 0; p < parts.size(); ++p)
    walkLeaves(tree, parts[p], [&](const LeafRef& leaf) {
      const int8_t s = tree.isNodeOccupied(leaf.node) ? kOccupied : kFree;
      const int span = leaf.span(tree);
      int a[3], b[3];
      for (int d = 0; d < 3; ++d) {
        a[d] = std::max(int(leaf.key[d]), int(min_key_[d]));
        b[d] = std::min(int(leaf.key[d]) + span, int(min_key_[d]) + dims_[d]);
      }
      for (int z = a[2]; z < b[2]; ++z)
        for (int y = a[1]; y < b[1]; ++y)
          for (int x = a[0]; x < b[0]; ++x) data_[index(octomap::OcTreeKey(x, y, z))] = s;
    });
  clearance_valid_ = false;
  if (clearance) refreshClearance();
}

size_t DenseGrid::count(int8_t state) const {
  return std::count(data_.begin(), data_.end(), state);
}

void DenseGrid::set(const octomap::OcTreeKey& key, int8_t state) {
  if (!inside(key)) throw std::out_of_range("DenseGrid::set: key outside the grid");
  data_[index(key)] = state;
  clearance_valid_ = false;
}

std::vector<int8_t> DenseGrid::states(const PointsRef& points) const {
  std::vector<int8_t> out(points.rows(), kUnknown);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    octomap::OcTreeKey key;
    const octomap::point3d p(float(points(i, 0)), float(points(i, 1)), float(points(i, 2)));
    if (std::isfinite(p.x() + p.y() + p.z()) && coordToKeyChecked(p, key)) out[i] = state(key);
  }
  return out;
}

Points DenseGrid::centers(int8_t state) const {
  // One z slice per task, counted first, so that the rows come out in slice order.
  std::vector<size_t> per_slice(dims_[2] + 1, 0);
  const size_t slice = size_t(dims_[0]) * dims_[1];
#pragma omp parallel for schedule(static)
  for (int z = 0; z < dims_[2]; ++z)
    per_slice[z + 1] =
        std::count(data_.begin() + z * slice, data_.begin() + (z + 1) * slice, state);
  for (int z = 0; z < dims_[2]; ++z) per_slice[z + 1] += per_slice[z];
  Points out(per_slice[dims_[2]], 3);
#pragma omp parallel for schedule(static)
  for (int z = 0; z < dims_[2]; ++z) {
    size_t row = per_slice[z], i = z * slice;
    const float cz = float(keys_.keyToCoord(octomap::key_type(min_key_[2] + z)));
    for (int y = 0; y < dims_[1]; ++y) {
      const float cy = float(keys_.keyToCoord(octomap::key_type(min_key_[1] + y)));
      for (int x = 0; x < dims_[0]; ++x, ++i)
        if (data_[i] == state) {
          out(row, 0) = float(keys_.keyToCoord(octomap::key_type(min_key_[0] + x)));
          out(row, 1) = cy;
          out(row++, 2) = cz;
        }
    }
  }
  return out;
}

}  // namespace ess
