// Amanatides–Woo traversal over a DenseGrid. The arithmetic (float points, double tMax,
// the tie rule in the minimum search) is copied from OctoMap 1.9 castRay / computeRayKeys so
// that both visit the same voxels; only the per-step tree search becomes an array lookup.
#ifdef _OPENMP
#include <omp.h>
#endif

#include <cmath>
#include <limits>

#include "ess/dense_grid.hpp"
#include "ess/occupancy_map.hpp"

namespace ess {
namespace {

struct Stepper {
  int step[3];
  double t_max[3];
  double t_delta[3];

  unsigned nextDim() const {
    if (t_max[0] < t_max[1]) return t_max[0] < t_max[2] ? 0 : 2;
    return t_max[1] < t_max[2] ? 1 : 2;
  }
};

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
  const int8_t start_state = state(key);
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
  Stepper s;
  for (unsigned i = 0; i < 3; ++i) {
    s.step[i] = direction(i) > 0.0 ? 1 : (direction(i) < 0.0 ? -1 : 0);
    if (s.step[i] != 0) {
      double border = keyToCoord(key[i]);
      border += double(s.step[i] * resolution_ * 0.5);
      s.t_max[i] = (border - origin(i)) / direction(i);
      s.t_delta[i] = resolution_ / std::fabs(direction(i));
    } else {
      s.t_max[i] = std::numeric_limits<double>::max();
      s.t_delta[i] = std::numeric_limits<double>::max();
    }
  }
  if (s.step[0] == 0 && s.step[1] == 0 && s.step[2] == 0) return false;
  const double max_range_sq = max_range * max_range;

  // Incremental state: the squared distance terms per axis (float, as OctoMap computes them)
  // change only on the axis stepped; the grid index and per-axis offsets move by strides.
  float dist_term[3];
  int rel[3];
  const std::ptrdiff_t stride[3] = {1, dims_[0], std::ptrdiff_t(dims_[0]) * dims_[1]};
  for (unsigned j = 0; j < 3; ++j) {
    const float c = float(keyToCoord(key[j]));
    dist_term[j] = (c - origin(j)) * (c - origin(j));
    rel[j] = int(key[j]) - int(min_key_[j]);
  }
  bool in_grid = inside(key);
  std::ptrdiff_t idx = in_grid ? std::ptrdiff_t(index(key)) : 0;

  while (true) {
    const unsigned dim = s.nextDim();
    if ((s.step[dim] < 0 && key[dim] == 0) || (s.step[dim] > 0 && key[dim] == 2 * kTreeMaxVal - 1)) {
      end = keyToCoord(key);
      return false;
    }
    key[dim] += s.step[dim];
    rel[dim] += s.step[dim];
    s.t_max[dim] += s.t_delta[dim];
    const float c = float(keyToCoord(key[dim]));
    dist_term[dim] = (c - origin(dim)) * (c - origin(dim));
    if (max_range_set) {
      double dist_sq = 0.0;
      dist_sq += dist_term[0];
      dist_sq += dist_term[1];
      dist_sq += dist_term[2];
      if (dist_sq > max_range_sq) {
        end = keyToCoord(key);
        return false;
      }
    }
    const bool now_in = rel[0] >= 0 && rel[0] < dims_[0] && rel[1] >= 0 && rel[1] < dims_[1] &&
                        rel[2] >= 0 && rel[2] < dims_[2];
    if (!now_in) {
      // Outside the grid all is unknown; with ignore_unknown the ray may still re-enter.
      in_grid = false;
      if (!ignore_unknown || leavingForGood(*this, key, s.step)) {
        end = keyToCoord(key);
        return false;
      }
      continue;
    }
    idx = in_grid ? idx + s.step[dim] * stride[dim] : std::ptrdiff_t(index(key));
    in_grid = true;
    const int8_t st = data_[idx];
    if (st == kOccupied) {
      end = keyToCoord(key);
      if (hit_key) *hit_key = key;
      return true;
    }
    if (st == kUnknown && !ignore_unknown) {
      end = keyToCoord(key);
      return false;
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
  Stepper s;
  octomap::OcTreeKey key = key_origin;
  for (unsigned i = 0; i < 3; ++i) {
    s.step[i] = direction(i) > 0.0 ? 1 : (direction(i) < 0.0 ? -1 : 0);
    if (s.step[i] != 0) {
      double border = keyToCoord(key[i]);
      border += float(s.step[i] * resolution_ * 0.5);  // OctoMap rounds this half-step to float
      s.t_max[i] = (border - origin(i)) / direction(i);
      s.t_delta[i] = resolution_ / std::fabs(direction(i));
    } else {
      s.t_max[i] = std::numeric_limits<double>::max();
      s.t_delta[i] = std::numeric_limits<double>::max();
    }
  }
  while (true) {
    const unsigned dim = s.nextDim();
    key[dim] += s.step[dim];
    s.t_max[dim] += s.t_delta[dim];
    if (key == key_end) break;
    const double dist_from_origin = std::min(std::min(s.t_max[0], s.t_max[1]), s.t_max[2]);
    if (dist_from_origin > length) break;
    ray.addKey(key);
  }
  return true;
}

namespace {

template <class CastOne>
DenseGrid::RayHits castMany(const PointsRef& origins, const PointsRef& directions, int threads,
                            CastOne cast_one) {
  const Eigen::Index n = directions.rows();
  const bool one_origin = origins.rows() == 1;
  if (!one_origin && origins.rows() != n)
    throw std::invalid_argument("origins must be (1,3) or as many rows as directions");
  DenseGrid::RayHits out;
  out.hit.assign(n, 0);
  out.end.setZero(n, 3);
#ifdef _OPENMP
  const int nthreads = threads > 0 ? threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 256) num_threads(nthreads)
#endif
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index o = one_origin ? 0 : i;
    const octomap::point3d origin(float(origins(o, 0)), float(origins(o, 1)), float(origins(o, 2)));
    const octomap::point3d dir(float(directions(i, 0)), float(directions(i, 1)), float(directions(i, 2)));
    octomap::point3d end;
    out.hit[i] = cast_one(origin, dir, end) ? 1 : 0;
    out.end.row(i) << end.x(), end.y(), end.z();
  }
  return out;
}

}  // namespace

DenseGrid::RayHits DenseGrid::castRays(const PointsRef& origins, const PointsRef& directions,
                                       double max_range, bool ignore_unknown, int threads) const {
  return castMany(origins, directions, threads,
                  [&](const octomap::point3d& o, const octomap::point3d& d, octomap::point3d& e) {
                    return castRay(o, d, e, ignore_unknown, max_range);
                  });
}

DenseGrid::RayHits castRaysOcTree(const OccupancyMap& map, const PointsRef& origins,
                                  const PointsRef& directions, double max_range,
                                  bool ignore_unknown, int threads) {
  const octomap::OcTree& tree = map.tree();
  return castMany(origins, directions, threads,
                  [&](const octomap::point3d& o, const octomap::point3d& d, octomap::point3d& e) {
                    return tree.castRay(o, d, e, ignore_unknown, max_range);
                  });
}

}  // namespace ess
