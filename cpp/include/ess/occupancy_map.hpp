#pragma once
// OccupancyMap: the probabilistic OcTree of OctoMap behind one small interface.
#include <octomap/OcTree.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "ess/inner_occupancy.hpp"
#include "ess/saturated_free.hpp"
#include "ess/types.hpp"

namespace ess {

struct InsertStats {
  size_t dropped = 0;  // non-finite points skipped
  size_t erased = 0;   // occupied voxels set free by the eraser
  size_t skipped = 0;  // crossed voxels already at the clamping minimum (nothing to update)
};

// The per-thread buffers of the parallel insertion (cloud_insertion.cpp), kept from cloud to
// cloud: fresh zeroed pages for a LiDAR cloud's box (~350k words per set and thread) and
// growing key vectors (~1M keys) cost about as much as reading the bits out.
struct InsertScratch {
  // [thread][word], zero between calls
  std::vector<std::vector<uint64_t>> free_bits, occupied_bits;
  // [thread], the keys read out of the bitsets
  std::vector<std::vector<uint64_t>> free_keys, occupied_keys;
};

class OccupancyMap {
 public:
  explicit OccupancyMap(double resolution);
  explicit OccupancyMap(std::unique_ptr<octomap::OcTree> tree);

  // Reads a .bt (binary, occupied/free only) or .ot (full) file; throws std::runtime_error.
  static OccupancyMap read(const std::string& path);
  // Writes by extension (.bt or .ot) to a temporary name, then renames it into place.
  void write(const std::string& path) const;

  // The whole map as bytes, for a mission's checkpoint: the sensor model (hit, miss,
  // threshold, clamping) and OctoMap's full format (.ot: every node's log-odds, stale inner
  // nodes as they are), so fromBytes(toBytes()) goes on exactly as this map would.
  std::string toBytes() const;
  // Throws std::runtime_error on bytes toBytes() did not write (or that were cut short).
  static OccupancyMap fromBytes(const std::string& bytes);

  double resolution() const { return tree_->getResolution(); }
  size_t numLeafNodes() const { return tree_->getNumLeafNodes(); }

  // Integrates a cloud measured from `origin`; rays longer than max_range (<0: no limit)
  // mark free space only up to max_range. Non-finite points are skipped and counted.
  // lazy_eval leaves inner nodes stale (faster for many clouds): call updateInner() before
  // the map is read, written or snapshot.
  size_t insertPointCloud(const PointsRef& points, const Eigen::Vector3d& origin,
                          double max_range = -1.0, bool lazy_eval = false);

  // The same update as insertPointCloud(lazy_eval = true), with the work spread over threads
  // (cloud_insertion.cpp). Inner nodes are left stale: call updateInner() before reading.
  // erase: first set free the occupied voxels the rays cross (not those holding a point),
  // as eraseAlongRays (nbs.hpp) would. changes (when not null): replaced by the voxels whose
  // state the cloud changed (leaf_updates.hpp's packChange), for DenseGrid::applyChanges.
  InsertStats insertPointCloudParallel(const PointsRef& points, const Eigen::Vector3d& origin,
                                       double max_range = -1.0, int threads = 0, bool erase = false,
                                       std::vector<uint64_t>* changes = nullptr);
  void updateInner(int threads = 0) { updateInnerOccupancy(*tree_, threads); }

  // Sets the voxels containing the points to a definite state (clamped log-odds).
  void setOccupied(const PointsRef& points);
  void setFree(const PointsRef& points);
  // Sets voxels by key (octomap keys at the finest depth).
  void setOccupiedKeys(const Keys& keys);

  // kUnknown / kFree / kOccupied for each point.
  std::vector<int8_t> states(const PointsRef& points) const;

  // Centres of occupied / free voxels at the finest resolution (pruned nodes expanded).
  Points occupiedCenters() const;
  Points freeCenters() const;

  // Bounding box of all known voxels (their outer faces); empty map -> min > max.
  std::pair<Eigen::Vector3d, Eigen::Vector3d> bounds() const;

  // OctoMap's own castRay (the reference for the dense traversal).
  bool castRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_range,
               bool ignore_unknown, Eigen::Vector3d& end) const;

  const octomap::OcTree& tree() const { return *tree_; }
  // Write access from outside: the saturation mask (below) cannot follow, so it is dropped.
  octomap::OcTree& tree() {
    saturated_.clear();
    return *tree_;
  }
  // Voxel blocks in the saturation mask (for tests and the benchmark's memory figure).
  size_t saturatedBlocks() const { return saturated_.blocks(); }

 private:
  Points centers(bool occupied) const;
  std::unique_ptr<octomap::OcTree> tree_;
  // Voxels at the clamping minimum, kept by insertPointCloudParallel, whose misses skip them;
  // every other write clears it (saturated_free.hpp: a missing bit never changes a result).
  SaturatedFree saturated_;
  InsertScratch scratch_;
};

}  // namespace ess
