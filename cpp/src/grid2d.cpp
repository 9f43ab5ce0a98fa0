// Grid2D: projection, inflation, reachability, Dijkstra and visited cells (§3.3.1–§3.3.5).
#include "ess/grid2d.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>
#include <unordered_set>

#include "ess/dense_grid.hpp"
#include "ess/keys.hpp"
#include "ess/octree_walk.hpp"

namespace ess {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
const double kCost[8] = {1, 1, 1, 1, M_SQRT2, M_SQRT2, M_SQRT2, M_SQRT2};

Cells toCells(const std::vector<int32_t>& xy) {
  Cells cells(xy.size() / 2, 2);
  std::copy(xy.begin(), xy.end(), cells.data());
  return cells;
}

// Felzenszwalb–Huttenlocher 1D squared Euclidean distance transform of f (0 at sources, a
// large finite value elsewhere) into d; v and z are scratch of sizes n and n + 1.
void distanceTransform1d(const double* f, int n, double* d, int* v, double* z) {
  int k = 0;
  v[0] = 0;
  z[0] = -kInf;
  z[1] = kInf;
  for (int q = 1; q < n; ++q) {
    double s;
    while (true) {
      const int p = v[k];
      s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * (q - p));
      if (s > z[k]) break;
      --k;  // z[0] = -inf, so k never drops below 0
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    d[q] = double(q - v[k]) * (q - v[k]) + f[v[k]];
  }
}

}  // namespace

Grid2D::Grid2D(int width, int height, double resolution, double origin_x, double origin_y,
               uint8_t fill)
    : width_(width),
      height_(height),
      resolution_(resolution),
      origin_x_(origin_x),
      origin_y_(origin_y) {
  if (width < 0 || height < 0 || !(resolution > 0.0))
    throw std::invalid_argument("Grid2D needs width, height >= 0 and resolution > 0");
  data_.assign(size_t(width) * size_t(height), fill);
}

Grid2D Grid2D::fromOcTree(const octomap::OcTree& tree, double z_min, double z_max) {
  const KeySpace keys(tree.getResolution());
  const double res = keys.resolution();
  // Keys of the layers whose centres (k - kKeyCenter + 0.5) res lie in [z_min, z_max]; the
  // 1e-9 (voxel) keeps a centre sitting exactly on a bound inside despite rounding.
  const int kz_lo = int(std::ceil(keys.toUnits(z_min) - 0.5 - 1e-9)) + kKeyCenter;
  const int kz_hi = int(std::floor(keys.toUnits(z_max) - 0.5 + 1e-9)) + kKeyCenter;
  struct Leaf {
    int x, y, size;
    bool occupied;
  };
  // The bounds of every leaf, and the leaves that reach into the band; parts in parallel.
  const std::vector<LeafRef> parts = walkParts(tree);
  std::vector<std::vector<Leaf>> bands(parts.size());
  int x_lo = INT_MAX, y_lo = INT_MAX, x_hi = INT_MIN, y_hi = INT_MIN;
#pragma omp parallel
  {
    int lo[2] = {INT_MAX, INT_MAX}, hi[2] = {INT_MIN, INT_MIN};
#pragma omp for schedule(dynamic, 4) nowait
    for (size_t p = 0; p < parts.size(); ++p)
      walkLeaves(tree, parts[p], [&](const LeafRef& leaf) {
        // A pruned (coarser) leaf covers size^3 finest voxels from its lower-corner key.
        const octomap::OcTreeKey& k = leaf.key;
        const int size = leaf.span(tree);
        for (int a = 0; a < 2; ++a)
          lo[a] = std::min(lo[a], int(k[a])), hi[a] = std::max(hi[a], int(k[a]) + size - 1);
        if (int(k[2]) <= kz_hi && int(k[2]) + size - 1 >= kz_lo)
          bands[p].push_back({int(k[0]), int(k[1]), size, tree.isNodeOccupied(leaf.node)});
      });
#pragma omp critical
    {
      x_lo = std::min(x_lo, lo[0]), y_lo = std::min(y_lo, lo[1]);
      x_hi = std::max(x_hi, hi[0]), y_hi = std::max(y_hi, hi[1]);
    }
  }
  std::vector<Leaf> band;
  for (const auto& b : bands) band.insert(band.end(), b.begin(), b.end());
  if (x_lo > x_hi) return Grid2D(0, 0, res, 0.0, 0.0);
  // Origin: the lower corner of key column (x_lo, y_lo).
  Grid2D grid(x_hi - x_lo + 1, y_hi - y_lo + 1, res, (x_lo - kKeyCenter) * res,
              (y_lo - kKeyCenter) * res);
  for (const Leaf& leaf : band) {
    const uint8_t value = leaf.occupied ? kOccupiedCell : kFreeCell;
    for (int y = leaf.y - y_lo; y < leaf.y - y_lo + leaf.size; ++y) {
      uint8_t* row = grid.data() + grid.index(0, y);
      for (int x = leaf.x - x_lo; x < leaf.x - x_lo + leaf.size; ++x)
        if (value == kOccupiedCell || row[x] == kUnknownCell) row[x] = value;
    }
  }
  return grid;
}

Grid2D Grid2D::fromDenseGrid(const DenseGrid& g, double z_min, double z_max) {
  const KeySpace& keys = g.keys();
  const double res = keys.resolution();
  const int kz_lo = int(std::ceil(keys.toUnits(z_min) - 0.5 - 1e-9)) + kKeyCenter;  // as above
  const int kz_hi = int(std::floor(keys.toUnits(z_max) - 0.5 + 1e-9)) + kKeyCenter;
  const std::array<int, 3>& d = g.dims();
  const octomap::OcTreeKey& k0 = g.minKey();
  // Per column: known at any height (the leaves' xy footprint), and its state in the band.
  std::vector<uint8_t> known(size_t(d[0]) * d[1], 0), band(size_t(d[0]) * d[1], kUnknownCell);
  const int8_t* s = g.data().data();
  for (int z = 0; z < d[2]; ++z) {
    const bool in_band = int(k0[2]) + z >= kz_lo && int(k0[2]) + z <= kz_hi;
    for (size_t c = 0; c < known.size(); ++c, ++s) {
      if (*s == kUnknown) continue;
      known[c] = 1;
      if (in_band && (*s == kOccupied || band[c] == kUnknownCell))
        band[c] = *s == kOccupied ? kOccupiedCell : kFreeCell;
    }
  }
  int x_lo = INT_MAX, y_lo = INT_MAX, x_hi = INT_MIN, y_hi = INT_MIN;
  for (int y = 0; y < d[1]; ++y)
    for (int x = 0; x < d[0]; ++x)
      if (known[size_t(y) * d[0] + x])
        x_lo = std::min(x_lo, x), x_hi = std::max(x_hi, x), y_lo = std::min(y_lo, y),
        y_hi = std::max(y_hi, y);
  if (x_lo > x_hi) return Grid2D(0, 0, res, 0.0, 0.0);
  Grid2D grid(x_hi - x_lo + 1, y_hi - y_lo + 1, res, (int(k0[0]) + x_lo - kKeyCenter) * res,
              (int(k0[1]) + y_lo - kKeyCenter) * res);
  for (int y = y_lo; y <= y_hi; ++y)
    std::copy(&band[size_t(y) * d[0] + x_lo], &band[size_t(y) * d[0] + x_hi] + 1,
              grid.data() + grid.index(0, y - y_lo));
  return grid;
}

size_t Grid2D::count(uint8_t value) const {
  return size_t(std::count(data_.begin(), data_.end(), value));
}

Eigen::Vector2i Grid2D::worldToCell(double x, double y) const {
  return {int(std::floor((x - origin_x_) / resolution_)),
          int(std::floor((y - origin_y_) / resolution_))};
}

Eigen::Vector2d Grid2D::cellToWorld(int x, int y) const {
  return {origin_x_ + (x + 0.5) * resolution_, origin_y_ + (y + 0.5) * resolution_};
}

Grid2D Grid2D::inflated(double radius, bool unknown_as_occupied) const {
  // Squared distance (cells) to the nearest source: columns first, then rows.
  const double big = 1e20;
  std::vector<double> cols(size()), dist(size());
#pragma omp parallel
  {
    const int n = std::max(width_, height_);
    std::vector<double> f(n), d(n), z(n + 1);
    std::vector<int> v(n);
#pragma omp for
    for (int x = 0; x < width_; ++x) {
      for (int y = 0; y < height_; ++y) {
        const uint8_t c = data_[index(x, y)];
        const bool source = c == kOccupiedCell || (unknown_as_occupied && c == kUnknownCell);
        f[y] = source ? 0.0 : big;
      }
      distanceTransform1d(f.data(), height_, d.data(), v.data(), z.data());
      for (int y = 0; y < height_; ++y) cols[index(x, y)] = d[y];
    }
#pragma omp for
    for (int y = 0; y < height_; ++y)
      distanceTransform1d(&cols[index(0, y)], width_, &dist[index(0, y)], v.data(), z.data());
  }
  Grid2D out = *this;
  const double r = radius / resolution_;
  const double r2 = r * r + 1e-9;  // a centre exactly at the radius is inside the disk
  for (size_t i = 0; i < size(); ++i)
    if (dist[i] <= r2) out.data_[i] = kOccupiedCell;
  return out;
}

std::vector<uint8_t> Grid2D::reachable(int sx, int sy) const {
  std::vector<uint8_t> mask(size(), 0);
  if (!isFree(sx, sy)) return mask;
  std::vector<int64_t> stack{index(sx, sy)};
  mask[stack.back()] = 1;
  while (!stack.empty()) {
    const int64_t i = stack.back();
    stack.pop_back();
    const int x = int(i % width_), y = int(i / width_);
    for (int k = 0; k < 8; ++k) {
      const int nx = x + kDx[k], ny = y + kDy[k];
      if (!isFree(nx, ny) || mask[index(nx, ny)]) continue;
      mask[index(nx, ny)] = 1;
      stack.push_back(index(nx, ny));
    }
  }
  return mask;
}

void Grid2D::dijkstra(int64_t source, const std::vector<int64_t>& targets,
                      std::vector<double>& dist, std::vector<int64_t>* parent) const {
  dist.assign(size(), kInf);
  if (parent) parent->assign(size(), -1);
  if (source < 0 || source >= int64_t(size()) || data_[source] != kFreeCell) return;
  // Early exit once every free target is settled (the pairwise matrix needs only those).
  std::vector<uint8_t> is_target(targets.empty() ? 0 : size(), 0);
  size_t remaining = 0;
  for (int64_t t : targets)
    if (t >= 0 && t < int64_t(size()) && data_[t] == kFreeCell && !is_target[t])
      is_target[t] = 1, ++remaining;
  if (!targets.empty() && remaining == 0) return;
  using Item = std::pair<double, int64_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  dist[source] = 0.0;
  queue.push({0.0, source});
  while (!queue.empty()) {
    const auto [d, i] = queue.top();
    queue.pop();
    if (d > dist[i]) continue;  // stale entry
    if (!targets.empty() && is_target[i] && --remaining == 0) return;
    const int x = int(i % width_), y = int(i / width_);
    for (int k = 0; k < 8; ++k) {
      const int nx = x + kDx[k], ny = y + kDy[k];
      if (!isFree(nx, ny)) continue;
      const int64_t j = index(nx, ny);
      if (d + kCost[k] < dist[j]) {
        dist[j] = d + kCost[k];
        if (parent) (*parent)[j] = i;
        queue.push({dist[j], j});
      }
    }
  }
}

std::vector<double> Grid2D::distancesFrom(int sx, int sy) const {
  std::vector<double> dist;
  dijkstra(inside(sx, sy) ? index(sx, sy) : -1, {}, dist, nullptr);
  return dist;
}

Cells Grid2D::shortestPath(int sx, int sy, int gx, int gy) const {
  if (!isFree(sx, sy) || !isFree(gx, gy)) return Cells(0, 2);
  std::vector<double> dist;
  std::vector<int64_t> parent;
  dijkstra(index(sx, sy), {index(gx, gy)}, dist, &parent);
  std::vector<int32_t> xy;
  if (std::isinf(dist[index(gx, gy)])) return Cells(0, 2);
  for (int64_t i = index(gx, gy); i >= 0; i = parent[i])
    xy.insert(xy.end(), {int32_t(i % width_), int32_t(i / width_)});
  Cells path = toCells(xy);
  return path.colwise().reverse().eval();
}

Eigen::MatrixXd Grid2D::pairwiseDistances(const CellsRef& cells) const {
  const int n = int(cells.rows());
  std::vector<int64_t> idx(n);
  for (int i = 0; i < n; ++i)
    idx[i] = inside(cells(i, 0), cells(i, 1)) ? index(cells(i, 0), cells(i, 1)) : -1;
  Eigen::MatrixXd out = Eigen::MatrixXd::Constant(n, n, kInf);
  // Row i solves only j > i and mirrors it, so the matrix is exactly symmetric.
#pragma omp parallel for schedule(dynamic)
  for (int i = 0; i < n; ++i) {
    out(i, i) = 0.0;
    std::vector<int64_t> targets(idx.begin() + i + 1, idx.end());
    if (targets.empty() || idx[i] < 0) continue;
    std::vector<double> dist;
    dijkstra(idx[i], targets, dist, nullptr);
    for (int j = i + 1; j < n; ++j) out(i, j) = out(j, i) = idx[j] < 0 ? kInf : dist[idx[j]];
  }
  return out;
}

std::vector<int64_t> Grid2D::visitedCells(int x, int y, const RayOffsets& rays,
                                          double min_range) const {
  // §3.3.2, as we read it: each ray is walked from the SP until it leaves the grid, ends, or
  // reaches the first occupied cell, which is included. If that occupied cell is closer than
  // the minimum range (centre-to-centre) the scanner could not see it, so none of the ray's
  // cells are added; otherwise all traversed cells are, near ones included (the thesis keeps
  // "all traversed points"). Unknown cells are traversed like free ones (the prior is binary).
  std::vector<int64_t> out;
  if (!inside(x, y) || rays.offsets.rows() == 0) return out;
  const int ext = rays.offsets.cwiseAbs().maxCoeff();
  const int x0 = std::max(0, x - ext), x1 = std::min(width_ - 1, x + ext);
  const int y0 = std::max(0, y - ext), y1 = std::min(height_ - 1, y + ext);
  const int ww = x1 - x0 + 1;
  std::vector<uint8_t> seen(size_t(ww) * size_t(y1 - y0 + 1), 0);  // window, no sort needed
  const double min2 = std::pow(min_range / resolution_, 2);
  std::vector<int64_t> ray;
  for (size_t r = 0; r < rays.numRays(); ++r) {
    ray.clear();
    bool keep = true;
    for (int64_t k = rays.starts[r]; k < rays.starts[r + 1]; ++k) {
      const int dx = rays.offsets(k, 0), dy = rays.offsets(k, 1);
      if (!inside(x + dx, y + dy)) break;
      ray.push_back(int64_t(y + dy - y0) * ww + (x + dx - x0));
      if (at(x + dx, y + dy) == kOccupiedCell) {
        keep = double(dx) * dx + double(dy) * dy >= min2;
        break;
      }
    }
    if (keep)
      for (int64_t w : ray) seen[w] = 1;
  }
  for (int wy = y0; wy <= y1; ++wy)
    for (int wx = x0; wx <= x1; ++wx)
      if (seen[size_t(wy - y0) * ww + (wx - x0)]) out.push_back(index(wx, wy));
  return out;
}

std::vector<std::vector<int64_t>> Grid2D::visitedCellsBatch(const CellsRef& positions,
                                                            const RayOffsets& rays,
                                                            double min_range) const {
  std::vector<std::vector<int64_t>> out(positions.rows());
#pragma omp parallel for schedule(dynamic)
  for (Eigen::Index i = 0; i < positions.rows(); ++i)
    out[i] = visitedCells(positions(i, 0), positions(i, 1), rays, min_range);
  return out;
}

}  // namespace ess
