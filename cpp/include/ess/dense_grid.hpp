#pragma once
// DenseGrid: a flat snapshot (unknown / free / occupied per finest voxel) of an OcTree over a
// box of keys, and Amanatides–Woo traversal over it. Keys, voxel centres and the traversal's
// arithmetic are OctoMap's, so castRay / computeRayKeys agree with OcTree's voxel for voxel;
// a dense lookup replaces the tree descent at every step.
#include <octomap/OcTree.h>

#include <array>
#include <cstdint>
#include <vector>

#include "ess/keys.hpp"
#include "ess/types.hpp"

namespace ess {

class OccupancyMap;

class DenseGrid {
 public:
  // An all-unknown grid of dims voxels starting at min_key.
  DenseGrid(double resolution, const octomap::OcTreeKey& min_key, const std::array<int, 3>& dims);

  // Snapshot of the map over its known bounding box, grown by `padding` voxels each side.
  // clearance false: no clearance fields (castRay then walks voxel by voxel), for snapshots
  // that are only read as states (the similarity scores): the fields cost as much as the rest.
  static DenseGrid fromMap(const OccupancyMap& map, int padding = 1, bool clearance = true);
  // Re-reads the states of the map's voxels that fall inside this grid.
  void update(const OccupancyMap& map, bool clearance = true);
  // After the map grew: this grid over the box fromMap would now give it (the map's leaves,
  // grown by this grid's padding), states copied where the boxes overlap and unknown in the
  // new part. For a writer that then set()s every voxel it changed, so that the grid equals
  // a fresh fromMap without reading the tree again. The clearance fields are then stale.
  void growTo(const OccupancyMap& map);
  // A snapshot that follows its map: the changes one insertion made to the map
  // (OccupancyMap::insertPointCloudParallel's), applied to a grid that equalled a fromMap of
  // the map before it (same padding); it then equals a fromMap of the map after it, box
  // included, without reading the tree. The clearance fields are then stale.
  void applyChanges(const std::vector<uint64_t>& changes);
  bool hasClearance() const { return clearance_valid_; }

  double resolution() const { return keys_.resolution(); }
  const KeySpace& keys() const { return keys_; }
  const octomap::OcTreeKey& minKey() const { return min_key_; }
  const std::array<int, 3>& dims() const { return dims_; }
  const std::vector<int8_t>& data() const { return data_; }
  size_t count(int8_t state) const;

  // Key conversions exactly as OcTreeBaseImpl (keys.hpp).
  bool coordToKeyChecked(const octomap::point3d& p, octomap::OcTreeKey& key) const {
    return keys_.coordToKeyChecked(p, key);
  }
  double keyToCoord(octomap::key_type k) const { return keys_.keyToCoord(k); }
  octomap::point3d keyToCoord(const octomap::OcTreeKey& key) const { return keys_.keyToCoord(key); }

  bool inside(const octomap::OcTreeKey& key) const {
    return int(key[0]) - min_key_[0] >= 0 && int(key[0]) - min_key_[0] < dims_[0] &&
           int(key[1]) - min_key_[1] >= 0 && int(key[1]) - min_key_[1] < dims_[1] &&
           int(key[2]) - min_key_[2] >= 0 && int(key[2]) - min_key_[2] < dims_[2];
  }
  // kUnknown outside the grid.
  int8_t state(const octomap::OcTreeKey& key) const {
    return inside(key) ? data_[index(key)] : int8_t(kUnknown);
  }
  // Sets one voxel. The clearance fields are then stale and castRay walks voxel by voxel
  // until refreshClearance() (update() refreshes them too).
  void set(const octomap::OcTreeKey& key, int8_t state);
  void refreshClearance();
  // Clearance (see clearance.hpp) of a voxel for rays that ignore / stop at unknown space.
  uint8_t clearance(const octomap::OcTreeKey& key, bool ignore_unknown) const;
  std::vector<int8_t> states(const PointsRef& points) const;
  // Centres of the voxels in `state`, x fastest, then y, then z; each as OctoMap's float
  // keyToCoord gives it (what OccupancyMap::occupiedCenters returns, in another order). A
  // scan of the flat array: far cheaper than walking the tree the grid was made from.
  Points centers(int8_t state) const;

  // Same contract as OccupancyOcTreeBase::castRay: true and `end` = centre of the first
  // occupied voxel; false on unknown (unless ignore_unknown), beyond max_range (>0) or when
  // the ray leaves the grid for good (outside the grid everything is unknown). Across empty
  // space the walk jumps by the clearance and restarts from the landing point, so the first
  // hit is OctoMap's except where the ray passes exactly through a voxel edge or corner.
  bool castRay(const octomap::point3d& origin, const octomap::point3d& direction,
               octomap::point3d& end, bool ignore_unknown = false, double max_range = -1.0,
               octomap::OcTreeKey* hit_key = nullptr) const;

  // Same contract as OcTreeBaseImpl::computeRayKeys: keys from origin's voxel up to, not
  // including, end's voxel. Pure geometry, independent of the grid's content.
  bool computeRayKeys(const octomap::point3d& origin, const octomap::point3d& end,
                      octomap::KeyRay& ray) const;

  // Many rays at once, in parallel (threads <= 0: all). Origins are (1,3) or (N,3).
  // Results are written in place: hit[i] (0/1) and end[3i..3i+2], for N = directions.rows().
  struct RayHits {
    uint8_t* hit;
    double* end;
  };
  void castRays(const PointsRef& origins, const PointsRef& directions, double max_range,
                bool ignore_unknown, int threads, RayHits out) const;

 private:
  // This grid over another box: states copied where the boxes overlap, unknown elsewhere.
  void resizeTo(const octomap::OcTreeKey& min_key, const std::array<int, 3>& dims);

  size_t linear(int rx, int ry, int rz) const {
    return size_t(rx) + size_t(dims_[0]) * (size_t(ry) + size_t(dims_[1]) * size_t(rz));
  }

  size_t index(const octomap::OcTreeKey& key) const {
    return size_t(int(key[0]) - min_key_[0]) +
           size_t(dims_[0]) * (size_t(int(key[1]) - min_key_[1]) +
                               size_t(dims_[1]) * size_t(int(key[2]) - min_key_[2]));
  }

  KeySpace keys_;
  octomap::OcTreeKey min_key_;
  std::array<int, 3> dims_;
  std::vector<int8_t> data_;
  int padding_ = 0;  // fromMap's: voxels beyond the map's leaves on each side
  // Per brick of 4 x 4 x 4 voxels, the smallest chessboard distance (in voxels) from its voxels
  // to the nearest voxel that stops a ray: occupied only (for ignore_unknown) / occupied,
  // unknown or outside the grid. Per brick, not per voxel, so that the field stays in cache:
  // a jump lands far away, and a miss in a per-voxel field costs more than the steps it saves.
  static constexpr int kBrickShift = 2;
  size_t brickIndex(int rx, int ry, int rz) const {
    return size_t(rx >> kBrickShift) +
           size_t(brick_dims_[0]) *
               (size_t(ry >> kBrickShift) + size_t(brick_dims_[1]) * size_t(rz >> kBrickShift));
  }
  // A voxel's bit in its brick's word (x fastest, as the voxels' order).
  static unsigned brickBit(int rx, int ry, int rz) {
    return unsigned(rx & 3) | (unsigned(ry & 3) << 2) | (unsigned(rz & 3) << 4);
  }
  std::array<int, 3> brick_dims_{0, 0, 0};
  std::vector<uint8_t> clearance_occupied_, clearance_stopping_;
  // The states again, a brick's 64 voxels in one word (occupied / known), made with the
  // clearance fields: castRay's per-step test reads 2 MB of these where it would read an
  // 18 MB byte array (the sample hall), and the hot part of it stays in cache.
  std::vector<uint64_t> brick_occupied_, brick_known_;
  // state() from the bit words (valid with the clearance fields).
  int8_t brickState(const octomap::OcTreeKey& key) const {
    if (!inside(key)) return kUnknown;
    const int rx = int(key[0]) - min_key_[0], ry = int(key[1]) - min_key_[1],
              rz = int(key[2]) - min_key_[2];
    const size_t b = brickIndex(rx, ry, rz);
    const uint64_t bit = uint64_t(1) << brickBit(rx, ry, rz);
    return (brick_occupied_[b] & bit) ? kOccupied : (brick_known_[b] & bit) ? kFree : kUnknown;
  }
  bool clearance_valid_ = false;
};

// The reference: the same batch through OcTree::castRay.
void castRaysOcTree(const OccupancyMap& map, const PointsRef& origins, const PointsRef& directions,
                    double max_range, bool ignore_unknown, int threads, DenseGrid::RayHits out);

}  // namespace ess
