// Model updates of §3.4.3: the approximated static scan and the dynamic-object eraser.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_set>

#include "ess/nbs.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/parallel.hpp"
#include "ess/ray_walker.hpp"
#include "ess/visibility.hpp"

namespace ess {
namespace {

octomap::point3d toPoint(const Eigen::Vector3d& v) {
  return octomap::point3d(float(v.x()), float(v.y()), float(v.z()));
}

std::vector<uint64_t> mergeDistinct(std::vector<std::vector<uint64_t>>& parts) {
  std::vector<uint64_t> all;
  for (auto& p : parts) all.insert(all.end(), p.begin(), p.end());
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  return all;
}

// Finest keys of the occupied voxels of the tree inside [lo, hi] (pruned leaves expanded).
std::unordered_set<uint64_t> occupiedKeys(const octomap::OcTree& tree, const octomap::OcTreeKey& lo,
                                          const octomap::OcTreeKey& hi) {
  std::unordered_set<uint64_t> keys;
  const unsigned depth = tree.getTreeDepth();
  for (auto it = tree.begin_leafs_bbx(lo, hi), end = tree.end_leafs_bbx(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    const int span = 1 << (depth - it.getDepth());
    const octomap::OcTreeKey k = it.getKey();
    int a[3], b[3];
    for (int d = 0; d < 3; ++d) {
      a[d] = std::max(int(k[d]) & ~(span - 1), int(lo[d]));
      b[d] = std::min((int(k[d]) & ~(span - 1)) + span - 1, int(hi[d]));
    }
    for (int x = a[0]; x <= b[0]; ++x)
      for (int y = a[1]; y <= b[1]; ++y)
        for (int z = a[2]; z <= b[2]; ++z) keys.insert(packKey(octomap::OcTreeKey(x, y, z)));
  }
  return keys;
}

// visibleTargets runs in parallel over positions; with one position, split the targets.
std::vector<int64_t> visibleFrom(const DenseGrid& g, const Eigen::Vector3d& p, const PointsRef& t,
                                 const VisibilityParams& params, int nthreads) {
  octomap::OcTreeKey k;  // checked here: an exception must not leave a parallel region
  for (Eigen::Index i = 0; i < t.rows(); ++i)
    if (!g.coordToKeyChecked(toPoint(t.row(i)), k))
      throw std::out_of_range("approximateStatic: a dynamic voxel lies outside the key range");
  Points pos(1, 3);
  pos.row(0) = p.transpose();
  const Eigen::Index n = t.rows();
  const Eigen::Index chunks = std::clamp<Eigen::Index>(n / 2048, 1, 16 * nthreads);
  std::vector<std::vector<int64_t>> parts(chunks);
#pragma omp parallel for schedule(dynamic, 1) num_threads(nthreads)
  for (Eigen::Index c = 0; c < chunks; ++c) {
    const Eigen::Index a = n * c / chunks, b = n * (c + 1) / chunks;
    parts[c] = visibleTargets(g, pos, t.middleRows(a, b - a), params, nullptr, 1)[0];
    for (int64_t& i : parts[c]) i += a;
  }
  std::vector<int64_t> all;  // chunks in order: sorted
  for (const auto& q : parts) all.insert(all.end(), q.begin(), q.end());
  return all;
}

// Voxels to set free over a box of keys (bit 2 of level 0: blocked, never marked), with a
// pyramid of aligned 2^L blocks: bit 0 = some voxel of the block is marked, bit 1 = all are.
struct BlockMask {
  struct Level {
    int lo[3], n[3];
    std::vector<uint8_t> f;
    long index(int x, int y, int z) const {
      x -= lo[0], y -= lo[1], z -= lo[2];
      if (x < 0 || y < 0 || z < 0 || x >= n[0] || y >= n[1] || z >= n[2]) return -1;
      return long(x) + long(n[0]) * (long(y) + long(n[1]) * z);
    }
  };
  std::vector<Level> levels;
  BlockMask(const int lo[3], const int hi[3]) : levels(17) {
    for (int L = 0; L <= 16; ++L) {
      Level& v = levels[L];
      for (int d = 0; d < 3; ++d) v.lo[d] = lo[d] >> L, v.n[d] = (hi[d] >> L) - v.lo[d] + 1;
      v.f.assign(size_t(v.n[0]) * v.n[1] * v.n[2], 0);
    }
  }
  // Each level from the one below, in one pass over the finer level (in memory order): a
  // block is marked when one of its 8 children is, fully when all 8 are (a child outside the
  // box is not marked).
  void build() {
    std::vector<uint8_t> full;  // per block: children fully marked
    for (int L = 1; L <= 16; ++L) {
      const Level& fine = levels[L - 1];
      Level& v = levels[L];
      full.assign(v.f.size(), 0);  // v.f: all 0 until now
      size_t i = 0;
      for (int z = 0; z < fine.n[2]; ++z) {
        const size_t pz = size_t(((fine.lo[2] + z) >> 1) - v.lo[2]);
        for (int y = 0; y < fine.n[1]; ++y) {
          const size_t py = size_t(((fine.lo[1] + y) >> 1) - v.lo[1]);
          const size_t row = size_t(v.n[0]) * (py + size_t(v.n[1]) * pz);
          for (int x = 0; x < fine.n[0]; ++x, ++i) {
            const uint8_t f = fine.f[i] & 3;  // 0, 1 (some marked) or 3 (all); blocked: 0
            if (f == 0) continue;
            const size_t b = row + size_t(((fine.lo[0] + x) >> 1) - v.lo[0]);
            v.f[b] = 1;
            full[b] += f >> 1;
          }
        }
      }
      for (size_t b = 0; b < v.f.size(); ++b)
        if (full[b] == 8) v.f[b] = 3;
    }
  }
  uint8_t flags(int L, const int b[3]) const {
    const long i = levels[L].index(b[0] >> L, b[1] >> L, b[2] >> L);
    return i >= 0 ? levels[L].f[i] : 0;
  }
};

// OctoMap's computeRayKeys walk (ray_walker.hpp) from the origin to `end`, fused with the
// marking: every voxel before end's that is not blocked. Safe from several threads (every
// writer stores the same value). The walk stays between its ends' keys, inside the box;
// should a float tie at the end take it out, it stops there.
void markRay(BlockMask::Level& m, const DenseGrid& g, const octomap::point3d& origin,
             const octomap::OcTreeKey& ko, const octomap::point3d& end) {
  octomap::OcTreeKey ke;
  if (!g.coordToKeyChecked(end, ke) || ke == ko) return;
  int k[3] = {ko[0] - m.lo[0], ko[1] - m.lo[1], ko[2] - m.lo[2]};
  const int e[3] = {ke[0] - m.lo[0], ke[1] - m.lo[1], ke[2] - m.lo[2]};
  const std::ptrdiff_t stride[3] = {1, m.n[0], std::ptrdiff_t(m.n[0]) * m.n[1]};
  std::ptrdiff_t idx = k[0] + stride[1] * k[1] + stride[2] * k[2];
  uint8_t* f = m.f.data();
  auto mark = [&] {
    if (!(__atomic_load_n(&f[idx], __ATOMIC_RELAXED) & 4))
      __atomic_store_n(&f[idx], uint8_t(3), __ATOMIC_RELAXED);
  };
  mark();
  octomap::point3d direction = (end - origin);
  const float length = float(direction.norm());
  direction /= length;
  RayWalker w = RayWalker::start<HalfVoxel::kFloat>(g.keys(), origin, direction, ko);
  while (true) {
    const bool out = w.advance([&](auto D, double) {
      k[D] += w.step[D];
      idx += w.step[D] * stride[D];
      return unsigned(k[D]) >= unsigned(m.n[D]);
    });
    if ((k[0] == e[0] && k[1] == e[1] && k[2] == e[2]) || w.tNext() > length || out) return;
    mark();
  }
}

// Sets free the marked voxels of block (base, L), creating one leaf per fully marked unknown
// block -- a pruned node -- instead of 8^L finest voxels: one TLS scan frees millions of
// voxels, far too many to write one at a time. Free leaves stay as they are; an occupied
// leaf the rays cross is set free (expanded first when only part of it is crossed). Returns
// the voxels set free.
size_t writeFree(octomap::OcTree& tree, octomap::OcTreeNode* node, octomap::OcTreeNode* parent,
                 unsigned child, const int base[3], int L, const BlockMask& mask, float value) {
  const uint8_t f = mask.flags(L, base);
  if (!(f & 1)) return 0;
  if (!node) {
    node = tree.createNodeChild(parent, child);
    if (f & 2) {
      node->setLogOdds(value);
      return size_t(1) << (3 * L);
    }
  } else if (!tree.nodeHasChildren(node)) {  // a known leaf
    if (!tree.isNodeOccupied(node)) return 0;
    if (f & 2) {
      node->setLogOdds(value);
      return size_t(1) << (3 * L);
    }
    tree.expandNode(node);
  }
  size_t n = 0;
  const int half = 1 << (L - 1);  // L > 0: a single voxel is either all marked or not at all
  for (unsigned c = 0; c < 8; ++c) {
    const int b[3] = {base[0] + (c & 1 ? half : 0), base[1] + (c & 2 ? half : 0),
                      base[2] + (c & 4 ? half : 0)};
    octomap::OcTreeNode* kid = tree.nodeChildExists(node, c) ? tree.getNodeChild(node, c) : nullptr;
    n += writeFree(tree, kid, node, c, b, L - 1, mask, value);
  }
  return n;
}

// The static map's snapshot after approximateStatic's writes: the visible voxels became
// occupied, the marked ones free (level 0 of the mask: 3), nothing else changed.
void updateSnapshot(DenseGrid& grid, const OccupancyMap& static_map,
                    const std::vector<int64_t>& visible, const PointsRef& dynamic_occupied,
                    const BlockMask::Level& m) {
  const bool clearance = grid.hasClearance();
  grid.growTo(static_map);
  const octomap::OcTree& tree = static_map.tree();
  for (const int64_t i : visible)
    grid.set(tree.coordToKey(toPoint(dynamic_occupied.row(i))), kOccupied);
  const uint8_t* f = m.f.data();
  for (int z = 0; z < m.n[2]; ++z)
    for (int y = 0; y < m.n[1]; ++y)
      for (int x = 0; x < m.n[0]; ++x, ++f)
        if (*f == 3) grid.set(octomap::OcTreeKey(m.lo[0] + x, m.lo[1] + y, m.lo[2] + z), kFree);
  if (clearance) grid.refreshClearance();
}

}  // namespace

ApproxStats approximateStatic(OccupancyMap& static_map, const DenseGrid& dynamic_grid,
                              const PointsRef& dynamic_occupied, const Eigen::Vector3d& position,
                              double min_range, double max_range, double nadir_exclusion_deg,
                              int threads, DenseGrid* static_grid) {
  octomap::OcTree& tree = static_map.tree();
  if (std::abs(tree.getResolution() - dynamic_grid.resolution()) > 1e-12)
    throw std::invalid_argument("approximateStatic: static and dynamic resolutions differ");
  const octomap::point3d origin = toPoint(position);
  octomap::OcTreeKey ko;
  if (!position.allFinite() || !dynamic_grid.coordToKeyChecked(origin, ko))
    throw std::out_of_range("approximateStatic: position outside the key range");
  const VisibilityParams params{min_range, max_range, nadir_exclusion_deg};
  const int nthreads = threadCount(threads);
  const std::vector<int64_t> visible =
      visibleFrom(dynamic_grid, position, dynamic_occupied, params, nthreads);
  ApproxStats stats;
  stats.visible = visible.size();
  if (visible.empty()) return stats;

  const float occ = tree.getClampingThresMaxLog(), free = tree.getClampingThresMinLog();
  for (const int64_t i : visible) {  // lazy: inner nodes once at the end
    const octomap::OcTreeKey k = tree.coordToKey(toPoint(dynamic_occupied.row(i)));
    const octomap::OcTreeNode* node = tree.search(k);
    if (!node || !tree.isNodeOccupied(node)) ++stats.newly_occupied;
    tree.setNodeValue(k, occ, true);
  }

  // The air the rays cross, over the box of the grid and the position. Voxels occupied in the
  // dynamic grid are blocked: the line to a voxel's centre clips a neighbouring surface voxel
  // when the surface is seen at a grazing angle (why visibility aims at faces, not centres).
  const octomap::OcTreeKey gmin = dynamic_grid.minKey();
  const auto dims = dynamic_grid.dims();
  int lo[3], hi[3];
  for (int d = 0; d < 3; ++d)
    lo[d] = std::min<int>(gmin[d], ko[d]), hi[d] = std::max<int>(gmin[d] + dims[d] - 1, ko[d]);
  BlockMask mask(lo, hi);
  BlockMask::Level& m = mask.levels[0];
  const int8_t* states = dynamic_grid.data().data();
  for (int z = 0; z < dims[2]; ++z)
    for (int y = 0; y < dims[1]; ++y)
      for (int x = 0; x < dims[0]; ++x, ++states)
        if (*states == kOccupied) m.f[m.index(gmin[0] + x, gmin[1] + y, gmin[2] + z)] = 4;
#pragma omp parallel for schedule(dynamic, 256) num_threads(nthreads)
  for (size_t i = 0; i < visible.size(); ++i)
    markRay(m, dynamic_grid, origin, ko, toPoint(dynamic_occupied.row(visible[i])));
  mask.build();
  // The voxels the rays cross become free (§3.4.3: "we assume the points would not be
  // collected if any of them was occupied"), also those an earlier approximation made
  // occupied: the dynamic model, which blocks the rays wherever it is occupied now, has since
  // seen them free -- LiDAR noise or a person -- and the static model sheds them here.
  const int root_base[3] = {0, 0, 0};
  stats.newly_free = writeFree(tree, tree.getRoot(), nullptr, 0, root_base, 16, mask, free);
  updateInnerOccupancy(tree, nthreads);
  if (static_grid != nullptr)
    updateSnapshot(*static_grid, static_map, visible, dynamic_occupied, m);
  return stats;
}

size_t eraseAlongRays(OccupancyMap& dynamic_map, const Eigen::Vector3d& origin,
                      const PointsRef& points, double max_range, int threads) {
  octomap::OcTree& tree = dynamic_map.tree();
  const octomap::point3d o = toPoint(origin);
  octomap::OcTreeKey ko;
  if (!origin.allFinite() || !tree.coordToKeyChecked(o, ko)) return 0;
  // Ray ends (cut at max range) and the voxels that hold a point of this cloud.
  std::vector<octomap::point3d> ends;
  std::unordered_set<uint64_t> hit;
  octomap::OcTreeKey lo = ko, hi = ko;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!points.row(i).allFinite()) continue;
    octomap::point3d e(float(points(i, 0)), float(points(i, 1)), float(points(i, 2)));
    octomap::OcTreeKey k;
    if (max_range > 0 && (e - o).norm() > max_range) {
      e = o + (e - o).normalized() * float(max_range);
    } else if (tree.coordToKeyChecked(e, k)) {
      hit.insert(packKey(k));  // a measured voxel: never erased by a grazing ray to another
    }
    if (!tree.coordToKeyChecked(e, k)) continue;
    ends.push_back(e);
    for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], k[d]), hi[d] = std::max(hi[d], k[d]);
  }
  const std::unordered_set<uint64_t> occupied = occupiedKeys(tree, lo, hi);
  if (occupied.empty() || ends.empty()) return 0;

  const int nthreads = threadCount(threads);
  std::vector<std::vector<uint64_t>> parts(nthreads);
#pragma omp parallel num_threads(nthreads)
  {
    octomap::KeyRay ray;
    std::vector<uint64_t>& mine = parts[threadId()];
#pragma omp for schedule(dynamic, 256)
    for (size_t i = 0; i < ends.size(); ++i) {
      // OctoMap's ray keys: from the origin's voxel up to, not including, the point's voxel.
      if (!tree.computeRayKeys(o, ends[i], ray)) continue;
      for (const auto& k : ray) {
        const uint64_t p = packKey(k);
        if (occupied.count(p) && !hit.count(p)) mine.push_back(p);
      }
    }
  }
  const std::vector<uint64_t> erased = mergeDistinct(parts);
  const float free = tree.getClampingThresMinLog();
  for (const uint64_t p : erased) tree.setNodeValue(unpackKey(p), free, true);
  if (!erased.empty()) updateInnerOccupancy(tree, nthreads);
  return erased.size();
}

}  // namespace ess
