// Cloud insertion with the rays walked in parallel: the same update as OctoMap's
// insertPointCloud (free along every ray, occupied at every end point, occupied wins), but
// its single-threaded hash-set collection of ray keys becomes per-thread vectors merged by
// sorting. Mission clouds come every 0.5 m, so this runs hundreds of times per mission.
#include <algorithm>
#include <cmath>
#include <vector>

#include "ess/occupancy_map.hpp"
#include "ess/parallel.hpp"

namespace ess {
namespace {

uint64_t pack(const octomap::OcTreeKey& k) {
  return (uint64_t(k[0]) << 32) | (uint64_t(k[1]) << 16) | uint64_t(k[2]);
}

octomap::OcTreeKey unpack(uint64_t p) {
  return octomap::OcTreeKey(octomap::key_type(p >> 32), octomap::key_type((p >> 16) & 0xFFFF),
                            octomap::key_type(p & 0xFFFF));
}

std::vector<uint64_t> sortedUnion(std::vector<std::vector<uint64_t>>& parts) {
  for (auto& part : parts) {
    std::sort(part.begin(), part.end());
    part.erase(std::unique(part.begin(), part.end()), part.end());
  }
  std::vector<uint64_t> out;
  for (auto& part : parts) {
    std::vector<uint64_t> merged;
    merged.reserve(out.size() + part.size());
    std::set_union(out.begin(), out.end(), part.begin(), part.end(), std::back_inserter(merged));
    out.swap(merged);
  }
  return out;
}

}  // namespace

size_t OccupancyMap::insertPointCloudParallel(const PointsRef& points,
                                              const Eigen::Vector3d& origin, double max_range,
                                              int threads) {
  octomap::OcTree& tree = *tree_;
  const octomap::point3d o(float(origin.x()), float(origin.y()), float(origin.z()));
  const int n = threadCount(threads);
  std::vector<std::vector<uint64_t>> free_parts(n), occupied_parts(n);
  size_t dropped = 0;
#pragma omp parallel num_threads(n) reduction(+ : dropped)
  {
    octomap::KeyRay ray;
    std::vector<uint64_t>& free_keys = free_parts[threadId()];
    std::vector<uint64_t>& occupied_keys = occupied_parts[threadId()];
#pragma omp for schedule(dynamic, 512)
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      if (!points.row(i).allFinite()) {
        ++dropped;
        continue;
      }
      octomap::point3d p(float(points(i, 0)), float(points(i, 1)), float(points(i, 2)));
      // As OctoMap: a point beyond max range only frees space up to max range.
      const bool in_range = max_range < 0 || (p - o).norm() <= max_range;
      if (!in_range) p = o + (p - o).normalized() * float(max_range);
      if (tree.computeRayKeys(o, p, ray))
        for (const auto& k : ray) free_keys.push_back(pack(k));
      octomap::OcTreeKey end;
      if (in_range && tree.coordToKeyChecked(p, end)) occupied_keys.push_back(pack(end));
    }
  }
  const std::vector<uint64_t> occupied = sortedUnion(occupied_parts);
  const std::vector<uint64_t> all_free = sortedUnion(free_parts);
  std::vector<uint64_t> free;
  free.reserve(all_free.size());
  std::set_difference(all_free.begin(), all_free.end(), occupied.begin(), occupied.end(),
                      std::back_inserter(free));
  for (const uint64_t k : free) tree.updateNode(unpack(k), false, true);
  for (const uint64_t k : occupied) tree.updateNode(unpack(k), true, true);
  return dropped;
}

}  // namespace ess
