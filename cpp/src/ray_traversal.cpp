// Amanatides–Woo traversal over a DenseGrid. The walk is OctoMap 1.9's castRay /
// computeRayKeys (ray_walker.hpp), so that both visit the same voxels; only the per-step tree
// search becomes an array lookup, and castRay jumps across space known to be clear.
#include <cmath>

#include "ess/dense_grid.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/parallel.hpp"
#include "ess/ray_walker.hpp"

namespace ess {
namespace {

// The least clearance a jump is taken from. A jump restarts the walk (a floor and a division
// per axis, about 70 cycles on its critical path); from clearance c it skips c - 1 voxels
// along the ray's main axis, 1 to 3 steps each: below 4 stepping is as fast.
constexpr int kMinJumpClearance = 4;

// True when, in dimension d, the key is outside the grid and moving further away: the ray can
// never come back into the grid (it moves monotonically along every axis).
bool leavingForGood(const DenseGrid& g, const octomap::OcTreeKey& key, const int step[3]) {
  for (int d = 0; d < 3; ++d) {
    const int rel = int(key[d]) - int(g.minKey()[d]);
    if ((rel < 0 && step[d] <= 0) || (rel >= g.dims()[d] && step[d] >= 0)) return true;
  }
  return false;
}

}  // namespace

bool DenseGrid::castRay(const octomap::point3d& origin, const octomap::point3d& direction_in,
                        octomap::point3d& end, bool ignore_unknown, double max_range,
                        octomap::OcTreeKey* hit_key) const {
  octomap::OcTreeKey key;
  if (!coordToKeyChecked(origin, key)) return false;
  const int8_t start_state = clearance_valid_ ? brickState(key) : state(key);
  if (start_state == kOccupied) {
    end = keyToCoord(key);
    if (hit_key) *hit_key = key;
    return true;
  }
  if (start_state == kUnknown && !ignore_unknown) {
    end = keyToCoord(key);
    return false;
  }

  const octomap::point3d direction = direction_in.normalized();
  const bool max_range_set = max_range > 0.0;
  RayWalker w = RayWalker::start<HalfVoxel::kDouble>(keys_, origin, direction, key);
  if (!w.moves()) return false;
  const double max_range_sq = max_range * max_range;
  const double res = keys_.resolution();

  // State of the walk, in arrays indexed by constants only (the walker's callbacks get the
  // axis as a constant), which the compiler keeps in registers.
  int k[3] = {key[0], key[1], key[2]};
  const float o[3] = {origin(0), origin(1), origin(2)};
  const double dir[3] = {direction(0), direction(1), direction(2)};
  auto exactDistSq = [&]() {
    double dist_sq = 0.0;  // float terms summed in double, in OctoMap's order
    for (int j = 0; j < 3; ++j) {
      const float c = float(keys_.keyToCoord(octomap::key_type(k[j])));
      dist_sq += (c - o[j]) * (c - o[j]);
    }
    return dist_sq;
  };
  // A voxel entered at ray length t has its centre within t + (√3/2)·res of the origin, so
  // OctoMap's exact (float) range test is needed only within 2·res of max range, and no jump
  // may land beyond that.
  const double exact_from = max_range_set ? max_range - 2.0 * res : 1e300;
  auto finish = [&](bool hit) {
    key = octomap::OcTreeKey(k[0], k[1], k[2]);
    end = keyToCoord(key);
    if (hit && hit_key) *hit_key = key;
    return hit;
  };
  const uint8_t* clear = !clearance_valid_ ? nullptr
                         : ignore_unknown  ? clearance_occupied_.data()
                                           : clearance_stopping_.data();
  // Ray length per voxel along the fastest-moving axis: a jump of (c - 1) voxels.
  const double jump_unit =
      res / std::max(std::max(std::fabs(dir[0]), std::fabs(dir[1])), std::fabs(dir[2]));
  double t_enter = 0.0;  // ray length where the walk entered the current voxel

  while (true) {
    if (inside(octomap::OcTreeKey(k[0], k[1], k[2]))) {
      // Walk inside the grid. The grid never touches key 0 or 65535 (see the constructor), so
      // OctoMap's key-overflow test cannot fire here; only the stepped axis can leave the box.
      int r[3] = {k[0] - min_key_[0], k[1] - min_key_[1], k[2] - min_key_[2]};
      size_t brick = brickIndex(r[0], r[1], r[2]);
      bool left = false;
      while (!left) {
        const int c = clear ? clear[brick] : 0;
        const double t_jump = t_enter + (c - 1 - 1e-6) * jump_unit;
        if (c >= kMinJumpClearance && t_jump < exact_from) {
          // Every voxel within (c - 1) of this brick is clear: restart the walk further on, at
          // the ray's point there, in the voxel that holds it.
          for (int j = 0; j < 3; ++j) {
            const double p = double(o[j]) + t_jump * dir[j];
            k[j] = keys_.coordToKeyUnchecked(p);
            r[j] = k[j] - min_key_[j];
            w.restartAxis(keys_, j, k[j], p, dir[j], t_jump);
            left |= unsigned(r[j]) >= unsigned(dims_[j]);
          }
          t_enter = t_jump;
          if (!left) brick = brickIndex(r[0], r[1], r[2]);
          continue;  // the landing voxel is clear too
        }
        // One step: OctoMap's minimum search, ties included; D is a constant in each branch.
        w.advance([&](auto D, double t) {
          k[D] += w.step[D];
          r[D] += w.step[D];
          t_enter = t;
          left = unsigned(r[D]) >= unsigned(dims_[D]);
        });
        if (t_enter > exact_from && exactDistSq() > max_range_sq) return finish(false);
        if (left) break;
        if (clear) {  // the states' bit words are made with the clearance fields
          brick = brickIndex(r[0], r[1], r[2]);
          const uint64_t bit = uint64_t(1) << brickBit(r[0], r[1], r[2]);
          if (brick_occupied_[brick] & bit) return finish(true);
          if (!ignore_unknown && !(brick_known_[brick] & bit)) return finish(false);
          continue;
        }
        const int8_t state = data_[linear(r[0], r[1], r[2])];  // a grid without the fields
        if (state == kOccupied) return finish(true);
        if (state == kUnknown && !ignore_unknown) return finish(false);
      }
      // Just left the grid: outside all is unknown, and a ray never re-enters a box it left.
      if (!ignore_unknown || leavingForGood(*this, octomap::OcTreeKey(k[0], k[1], k[2]), w.step))
        return finish(false);
      continue;
    }
    // Outside the grid (only with ignore_unknown, before entering it): OctoMap's full step,
    // overflow and exact range tests included.
    const bool overflow = w.advance([&](auto D, double t) {
      if ((w.step[D] < 0 && k[D] == 0) || (w.step[D] > 0 && k[D] == kKeyMax)) return true;
      k[D] += w.step[D];
      t_enter = t;
      return false;
    });
    if (overflow) return finish(false);
    if (max_range_set && exactDistSq() > max_range_sq) return finish(false);
    const octomap::OcTreeKey now(k[0], k[1], k[2]);
    if (!inside(now)) {
      if (leavingForGood(*this, now, w.step)) return finish(false);
    } else if (state(now) == kOccupied) {
      return finish(true);  // entered the grid right at an obstacle
    }
  }
}

bool DenseGrid::computeRayKeys(const octomap::point3d& origin, const octomap::point3d& end,
                               octomap::KeyRay& ray) const {
  ray.reset();
  octomap::OcTreeKey key_origin, key_end;
  if (!coordToKeyChecked(origin, key_origin) || !coordToKeyChecked(end, key_end)) return false;
  if (key_origin == key_end) return true;
  ray.addKey(key_origin);

  octomap::point3d direction = (end - origin);
  const float length = float(direction.norm());
  direction /= length;
  RayWalker w = RayWalker::start<HalfVoxel::kFloat>(keys_, origin, direction, key_origin);
  octomap::OcTreeKey key = key_origin;
  while (true) {
    w.advance([&](auto D, double) { key[D] += w.step[D]; });
    if (key == key_end) break;
    if (w.tNext() > length) break;
    ray.addKey(key);
  }
  return true;
}

namespace {

template <class CastOne>
void castMany(const PointsRef& origins, const PointsRef& directions, int threads,
              DenseGrid::RayHits out, CastOne cast_one) {
  const Eigen::Index n = directions.rows();
  const bool one_origin = origins.rows() == 1;
  if (!one_origin && origins.rows() != n)
    throw std::invalid_argument("origins must be (1,3) or as many rows as directions");
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threadCount(threads))
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index o = one_origin ? 0 : i;
    const octomap::point3d origin(float(origins(o, 0)), float(origins(o, 1)), float(origins(o, 2)));
    const octomap::point3d dir(float(directions(i, 0)), float(directions(i, 1)),
                               float(directions(i, 2)));
    octomap::point3d end;
    out.hit[i] = cast_one(origin, dir, end) ? 1 : 0;
    out.end[3 * i] = end.x(), out.end[3 * i + 1] = end.y(), out.end[3 * i + 2] = end.z();
  }
}

}  // namespace

void DenseGrid::castRays(const PointsRef& origins, const PointsRef& directions, double max_range,
                         bool ignore_unknown, int threads, RayHits out) const {
  castMany(origins, directions, threads, out,
           [&](const octomap::point3d& o, const octomap::point3d& d, octomap::point3d& e) {
             return castRay(o, d, e, ignore_unknown, max_range);
           });
}

void castRaysOcTree(const OccupancyMap& map, const PointsRef& origins, const PointsRef& directions,
                    double max_range, bool ignore_unknown, int threads, DenseGrid::RayHits out) {
  const octomap::OcTree& tree = map.tree();
  castMany(origins, directions, threads, out,
           [&](const octomap::point3d& o, const octomap::point3d& d, octomap::point3d& e) {
             return tree.castRay(o, d, e, ignore_unknown, max_range);
           });
}

}  // namespace ess
