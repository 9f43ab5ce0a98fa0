// Gain of scanning position candidates (§3.4.5): distinct first-unknown voxels per candidate.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ess/nbs.hpp"
#include "ess/parallel.hpp"

namespace ess {
namespace {

struct Band {
  double min_range, max_range, z_min, z_max;
  const PlaneMask* region;  // nullptr: everywhere
};

// Ray length after which the ray's z stays outside [lo, hi]; -1 when it is never inside.
double slabExit(double z0, double dz, double lo, double hi) {
  if (dz > 0) return z0 > hi ? -1.0 : (hi - z0) / dz;
  if (dz < 0) return z0 < lo ? -1.0 : (lo - z0) / dz;
  return (z0 < lo || z0 > hi) ? -1.0 : std::numeric_limits<double>::infinity();
}

// Appends the packed key of every counted voxel of rays [r0, r1) from `origin`.
void castCandidate(const DenseGrid& g, const octomap::point3d& origin, const PointsRef& dirs,
                   Eigen::Index r0, Eigen::Index r1, const Band& b, std::vector<uint64_t>& out) {
  const double res = g.resolution();
  const double max_sq = b.max_range > 0 ? b.max_range * b.max_range : 1e300;
  for (Eigen::Index r = r0; r < r1; ++r) {
    const double n = dirs.row(r).norm();
    if (!(n > 0)) continue;
    // A counted voxel's centre is in [z_min, z_max], so the ray enters it with z in the band
    // widened by res/2; past the point where z leaves the band widened by res for good, every
    // voxel the ray enters has its centre outside the band. Stopping the walk there (max range
    // that far plus 2 res, beyond the farthest centre of a voxel entered before it) changes
    // no count and skips the known air above and below the band.
    const double t_exit = slabExit(origin.z(), dirs(r, 2) / n, b.z_min - res, b.z_max + res);
    if (t_exit < 0) continue;
    double limit = t_exit + 2.0 * res;
    if (b.max_range > 0) limit = std::min(limit, b.max_range);
    const octomap::point3d dir(float(dirs(r, 0)), float(dirs(r, 1)), float(dirs(r, 2)));
    octomap::point3d end;
    if (g.castRay(origin, dir, end, false, std::isfinite(limit) ? limit : -1.0)) continue;
    octomap::OcTreeKey key;
    if (!g.coordToKeyChecked(end, key) || g.state(key) != kUnknown) continue;
    if (end.z() < b.z_min || end.z() > b.z_max) continue;
    double d_sq = 0.0;  // float terms summed in double, as castRay's own range test
    for (int j = 0; j < 3; ++j) d_sq += (end(j) - origin(j)) * (end(j) - origin(j));
    if (d_sq > max_sq || d_sq < b.min_range * b.min_range) continue;
    if (b.region != nullptr && !b.region->contains(end.x(), end.y())) continue;
    const uint64_t p = packKey(key);
    if (out.empty() || out.back() != p) out.push_back(p);  // neighbouring rays often agree
  }
}

int64_t countDistinct(std::vector<uint64_t>& keys) {
  std::sort(keys.begin(), keys.end());
  return int64_t(std::unique(keys.begin(), keys.end()) - keys.begin());
}

}  // namespace

std::vector<int64_t> gains(const DenseGrid& static_grid, const PointsRef& candidates,
                           const PointsRef& directions, double min_range, double max_range,
                           double z_min, double z_max, int threads, const PlaneMask* region) {
  if (!(z_min <= z_max)) throw std::invalid_argument("gain height band: z_min > z_max");
  if (min_range < 0) throw std::invalid_argument("gain: min_range must be >= 0");
  if (region != nullptr && (region->cells == nullptr || region->width < 1 || region->height < 1 ||
                            !(region->resolution > 0)))
    throw std::invalid_argument("gain region: an empty mask or a resolution <= 0");
  const Band band{min_range, max_range, z_min, z_max, region};
  const Eigen::Index n = candidates.rows(), n_rays = directions.rows();
  const int nthreads = threadCount(threads);
  std::vector<int64_t> out(n, 0);
  std::vector<octomap::point3d> origins(n);
  std::vector<bool> valid(n);
  for (Eigen::Index c = 0; c < n; ++c) {
    origins[c] =
        octomap::point3d(float(candidates(c, 0)), float(candidates(c, 1)), float(candidates(c, 2)));
    octomap::OcTreeKey k;  // outside the key range (or NaN): gain 0
    valid[c] = candidates.row(c).allFinite() && static_grid.coordToKeyChecked(origins[c], k);
  }
  if (n >= nthreads) {
    // Enough candidates to keep every thread busy: one candidate per task.
#pragma omp parallel num_threads(nthreads)
    {
      std::vector<uint64_t> keys;
#pragma omp for schedule(dynamic, 1)
      for (Eigen::Index c = 0; c < n; ++c) {
        if (!valid[c]) continue;
        keys.clear();
        castCandidate(static_grid, origins[c], directions, 0, n_rays, band, keys);
        out[c] = countDistinct(keys);
      }
    }
    return out;
  }
  // Fewer candidates than threads: split each one's rays, then merge the keys.
  for (Eigen::Index c = 0; c < n; ++c) {
    if (!valid[c]) continue;
    std::vector<std::vector<uint64_t>> parts(nthreads);
#pragma omp parallel num_threads(nthreads)
    {
#ifdef _OPENMP
      std::vector<uint64_t>& mine = parts[omp_get_thread_num()];
#else
      std::vector<uint64_t>& mine = parts[0];
#endif
      const Eigen::Index chunk = 1024;
#pragma omp for schedule(dynamic, 1)
      for (Eigen::Index r0 = 0; r0 < n_rays; r0 += chunk)
        castCandidate(static_grid, origins[c], directions, r0, std::min(n_rays, r0 + chunk), band,
                      mine);
    }
    std::vector<uint64_t> all;
    for (auto& p : parts) all.insert(all.end(), p.begin(), p.end());
    out[c] = countDistinct(all);
  }
  return out;
}

}  // namespace ess
