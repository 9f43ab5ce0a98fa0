#pragma once
// The hot parts of the Next-Best-Scan phase (§3.4): the gain of many scanning position
// candidates (§3.4.5), the static model approximated from the dynamic one and the
// dynamic-object eraser (§3.4.3).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/keys.hpp"  // packKey, unpackKey
#include "ess/types.hpp"

namespace ess {

class OccupancyMap;

// Gain of each candidate (§3.4.5): rays in `directions` (unit or not) are cast in the static
// model, stopping at the first unknown voxel (OctoMap's castRay with ignore_unknown = false;
// outside the grid counts as unknown). A ray that stops at an unknown voxel -- not at an
// occupied one, not beyond max_range -- whose centre lies at z in [z_min, z_max] (world z) and
// at least min_range from the candidate counts that voxel; the gain is the number of distinct
// voxels counted. Rays are cut where they leave the height band for good, which changes no
// result (see nbs_gain.cpp). Parallel over candidates (or over rays when they are fewer than
// the threads); threads <= 0: all. The grid must be a current snapshot of the static model.
//
// With a region (§3.4.7, the parts processed one after another) a voxel counts only when the
// region's cell under its centre is set; the rays and their stops are unchanged.
struct PlaneMask;
std::vector<int64_t> gains(const DenseGrid& static_grid, const PointsRef& candidates,
                           const PointsRef& directions, double min_range, double max_range,
                           double z_min, double z_max, int threads = 0,
                           const PlaneMask* region = nullptr);

// A region of the plane as a grid of cells (a part of the model division): cell (x, y) is
// cells[y * width + x], its lower corner at origin + (x, y) * resolution. A point beyond the
// grid takes the nearest edge cell, so a division's parts tile the whole plane (as
// ess.planning.division.PartMap.part_at).
struct PlaneMask {
  const uint8_t* cells = nullptr;
  int width = 0, height = 0;
  double resolution = 1.0, origin_x = 0.0, origin_y = 0.0;

  bool contains(double x, double y) const {
    const auto clamp = [](double v, int n) {
      return std::min(std::max(int64_t(std::floor(v)), int64_t(0)), int64_t(n - 1));
    };
    const int64_t cx = clamp((x - origin_x) / resolution, width);
    const int64_t cy = clamp((y - origin_y) / resolution, height);
    return cells[cy * width + cx] != 0;
  }
};

struct ApproxStats {
  size_t visible = 0;         // dynamic-model voxels the TLS would see from the position
  size_t newly_occupied = 0;  // of those, not occupied in the static model before
  size_t newly_free = 0;      // voxels on the rays to them that were unknown before
};

// One approximated static scan (§3.4.3): the dynamic model's occupied voxels (their centres in
// dynamic_occupied, the grid a snapshot of the same model) that are visible from `position`
// (visibleTargets, the TLS reverse visibility) become occupied in the static map; the voxels
// the rays from the position to their centres traverse (end voxel excluded) become free,
// except voxels occupied in the static map or in the dynamic grid (see nbs_models.cpp). Free
// space is written as the largest aligned blocks (pruned nodes), not voxel by voxel.
// Several positions at once (the batch after the PK SPs) = this call once per position; the
// result does not depend on their order. Any DenseGrid of the static map is stale afterwards
// but `static_grid`: when given, a fromMap snapshot of static_map as it was, it is brought up
// to date in place (grown, the written voxels set, its clearance fields refreshed if it had
// them), equal to a fresh fromMap with the same padding at a fraction of its cost.
ApproxStats approximateStatic(OccupancyMap& static_map, const DenseGrid& dynamic_grid,
                              const PointsRef& dynamic_occupied, const Eigen::Vector3d& position,
                              double min_range, double max_range, double nadir_exclusion_deg,
                              int threads = 0, DenseGrid* static_grid = nullptr);

// Dynamic-object eraser (§3.4.3): for each new point (measured from `origin`, rays longer than
// max_range > 0 cut there), the voxels occupied in the dynamic map that the ray traverses before
// the point's voxel are set free: had they been occupied, the point could not have been
// measured. Voxels that hold a point of this cloud are kept (a grazing ray to a far floor
// point crosses nearer floor voxels). Returns how many were removed.
size_t eraseAlongRays(OccupancyMap& dynamic_map, const Eigen::Vector3d& origin,
                      const PointsRef& points, double max_range, int threads = 0);

}  // namespace ess
