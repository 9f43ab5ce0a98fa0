#include "ess/visibility.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "ess/occupancy_map.hpp"
#include "ess/parallel.hpp"

namespace ess {
namespace {

octomap::point3d toPoint(const Eigen::Vector3d& v) {
  return octomap::point3d(float(v.x()), float(v.y()), float(v.z()));
}

// The points a ray from `from` aims at to see voxel `k`: the centres of its faces that look
// towards the position and are not covered by an occupied neighbour, moved a hair into the
// voxel. A ray that reaches one of them unobstructed enters the voxel through that face. Aiming
// at faces rather than at the voxel's centre is what lets a flat surface seen at a grazing
// angle count as seen: the line to its centre would pass through the neighbouring surface
// voxel first. No such face: the voxel is hidden (every ray's last step comes from one).
int exposedFaces(const DenseGrid& grid, const octomap::OcTreeKey& k, const octomap::OcTreeKey& from,
                 const Eigen::Vector3d& centre, Eigen::Vector3d aims[3]) {
  int n = 0;
  const double half = 0.5 * grid.resolution() * (1.0 - 1e-4);
  for (int d = 0; d < 3; ++d) {
    if (k[d] == from[d]) continue;
    const int side = from[d] > k[d] ? 1 : -1;
    octomap::OcTreeKey neighbour = k;
    neighbour[d] = octomap::key_type(int(k[d]) + side);
    if (grid.state(neighbour) == kOccupied) continue;
    aims[n] = centre;
    aims[n][d] += side * half;
    ++n;
  }
  return n;
}

}  // namespace

std::vector<std::vector<int64_t>> visibleTargets(const DenseGrid& grid, const PointsRef& positions,
                                                 const PointsRef& targets,
                                                 const VisibilityParams& params,
                                                 const OccupancyMap* reference, int threads) {
  const double cos_nadir = std::cos(params.nadir_exclusion_deg * M_PI / 180.0);
  std::vector<std::vector<int64_t>> out(positions.rows());
  std::vector<octomap::OcTreeKey> target_keys(targets.rows());
  for (Eigen::Index i = 0; i < targets.rows(); ++i)
    if (!grid.coordToKeyChecked(toPoint(targets.row(i)), target_keys[i]))
      throw std::out_of_range("a target lies outside the key range");
#pragma omp parallel for schedule(dynamic, 1) num_threads(threadCount(threads))
  for (Eigen::Index p = 0; p < positions.rows(); ++p) {
    const Eigen::Vector3d pos = positions.row(p);
    const octomap::point3d origin = toPoint(pos);
    octomap::OcTreeKey from;
    if (!grid.coordToKeyChecked(origin, from)) continue;
    std::vector<int64_t>& seen = out[p];
    for (Eigen::Index i = 0; i < targets.rows(); ++i) {
      const Eigen::Vector3d d = targets.row(i).transpose() - pos;
      const double dist = d.norm();
      if (dist < params.min_range || dist > params.max_range) continue;
      if (params.nadir_exclusion_deg > 0 && -d.z() > cos_nadir * dist) continue;
      Eigen::Vector3d aims[3];
      const int n_aims = exposedFaces(grid, target_keys[i], from, targets.row(i), aims);
      bool hit = false;
      for (int a = 0; a < n_aims && !hit; ++a) {
        const Eigen::Vector3d ray = aims[a] - pos;
        const double range = ray.norm() + grid.resolution();  // reach into the target voxel
        octomap::point3d end;
        if (reference) {
          hit = reference->tree().castRay(origin, toPoint(ray), end, true, range) &&
                reference->tree().coordToKey(end) == target_keys[i];
        } else {
          octomap::OcTreeKey hit_key;
          hit = grid.castRay(origin, toPoint(ray), end, true, range, &hit_key) &&
                hit_key == target_keys[i];
        }
      }
      if (hit) seen.push_back(i);
    }
  }
  return out;
}

std::vector<std::vector<int64_t>> forwardVisibleTargets(
    const DenseGrid& grid, const PointsRef& positions, const PointsRef& targets,
    const PointsRef& directions, const VisibilityParams& params, int threads) {
  // Targets by their dense-grid key, sorted, to map a hit voxel back to its target index.
  std::vector<std::pair<uint64_t, int64_t>> by_key(targets.rows());
  auto pack = [](const octomap::OcTreeKey& k) {
    return (uint64_t(k[0]) << 32) | (uint64_t(k[1]) << 16) | uint64_t(k[2]);
  };
  for (Eigen::Index i = 0; i < targets.rows(); ++i) {
    octomap::OcTreeKey k;
    if (!grid.coordToKeyChecked(toPoint(targets.row(i)), k))
      throw std::out_of_range("a target lies outside the key range");
    by_key[i] = {pack(k), i};
  }
  std::sort(by_key.begin(), by_key.end());
  const double cos_nadir = std::cos(params.nadir_exclusion_deg * M_PI / 180.0);
  std::vector<std::vector<int64_t>> out(positions.rows());
#pragma omp parallel for schedule(dynamic, 1) num_threads(threadCount(threads))
  for (Eigen::Index p = 0; p < positions.rows(); ++p) {
    const octomap::point3d origin = toPoint(positions.row(p));
    std::vector<int64_t>& seen = out[p];
    for (Eigen::Index r = 0; r < directions.rows(); ++r) {
      const Eigen::Vector3d dir = directions.row(r);
      if (params.nadir_exclusion_deg > 0 && -dir.z() > cos_nadir * dir.norm()) continue;
      octomap::point3d end;
      octomap::OcTreeKey hit_key;
      if (!grid.castRay(origin, toPoint(dir), end, true, params.max_range, &hit_key)) continue;
      if ((end - origin).norm() < params.min_range) continue;
      const auto it = std::lower_bound(by_key.begin(), by_key.end(),
                                       std::make_pair(pack(hit_key), int64_t(-1)));
      if (it != by_key.end() && it->first == pack(hit_key)) seen.push_back(it->second);
    }
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
  }
  return out;
}

Points sphereDirections(double h_step_deg, double v_step_deg, double v_max_deg) {
  if (!(h_step_deg > 0) || !(v_step_deg > 0))
    throw std::invalid_argument("angular steps must be > 0");
  std::vector<Eigen::Vector3d> dirs;
  const int nh = int(std::round(360.0 / h_step_deg));
  for (double phi = 0.0; phi <= v_max_deg + 1e-9; phi += v_step_deg) {
    const double sp = std::sin(phi * M_PI / 180.0), cp = std::cos(phi * M_PI / 180.0);
    if (sp < 1e-12) {  // the zenith (or nadir) once, not once per azimuth
      dirs.emplace_back(0.0, 0.0, cp);
      continue;
    }
    for (int h = 0; h < nh; ++h) {
      const double theta = (-180.0 + h * h_step_deg) * M_PI / 180.0;
      dirs.emplace_back(sp * std::cos(theta), sp * std::sin(theta), cp);
    }
  }
  Points out(dirs.size(), 3);
  for (size_t i = 0; i < dirs.size(); ++i) out.row(i) = dirs[i];
  return out;
}

}  // namespace ess
