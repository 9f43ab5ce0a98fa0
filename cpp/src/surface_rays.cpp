// SurfelField: rays to the surface inside their voxel (see surface_rays.hpp).
#include "ess/surface_rays.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ess/parallel.hpp"

namespace ess {
namespace {

octomap::point3d toPoint(const Eigen::Vector3d& v) {
  return octomap::point3d(float(v.x()), float(v.y()), float(v.z()));
}

// Distances along the unit ray (o, d) to where it enters and leaves the voxel at `centre`.
void chord(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& centre,
           double res, double& near, double& far) {
  near = 0.0;
  far = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) continue;
    const double t1 = (centre[a] - 0.5 * res - o[a]) / d[a];
    const double t2 = (centre[a] + 0.5 * res - o[a]) / d[a];
    near = std::max(near, std::min(t1, t2));
    far = std::min(far, std::max(t1, t2));
  }
}

}  // namespace

SurfelField::SurfelField(const DenseGrid& grid, const PointsRef& centres,
                         const PointsRef& centroids, const PointsRef& normals)
    : grid_(grid), centroid_(centroids), normal_(normals) {
  if (centroids.rows() != centres.rows() || normals.rows() != centres.rows())
    throw std::invalid_argument("SurfelField: centres, centroids and normals differ in length");
  const auto& dims = grid.dims();
  row_.assign(size_t(dims[0]) * dims[1] * dims[2], -1);
  const octomap::OcTreeKey lo = grid.minKey();
  for (Eigen::Index i = 0; i < centres.rows(); ++i) {
    octomap::OcTreeKey k;
    if (!grid.coordToKeyChecked(toPoint(centres.row(i)), k) || !grid.inside(k)) continue;
    row_[size_t(k[0] - lo[0]) +
         size_t(dims[0]) * (size_t(k[1] - lo[1]) + size_t(dims[1]) * size_t(k[2] - lo[2]))] =
        int32_t(i);
  }
}

void SurfelField::castRays(const Eigen::Vector3d& origin, const PointsRef& directions,
                           double max_range, int max_continue, int threads, uint8_t* hit,
                           double* range, double* end) const {
  const double res = grid_.resolution();
  const auto& dims = grid_.dims();
  const octomap::OcTreeKey lo = grid_.minKey();
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threadCount(threads))
  for (Eigen::Index r = 0; r < directions.rows(); ++r) {
    const Eigen::Vector3d d = directions.row(r).transpose().normalized();
    Eigen::Vector3d from = origin;
    double travelled = 0.0;  // from origin to `from`
    hit[r] = 0;
    for (int attempt = 0; attempt <= max_continue; ++attempt) {
      octomap::point3d e;
      octomap::OcTreeKey key;
      const double rest = max_range > 0 ? max_range - travelled : -1.0;
      if (max_range > 0 && rest <= 0) break;
      if (!grid_.castRay(toPoint(from), toPoint(d), e, true, rest, &key)) break;
      const Eigen::Vector3d centre(e.x(), e.y(), e.z());
      double near, far;
      chord(origin, d, centre, res, near, far);
      hit[r] = 1;
      for (int a = 0; a < 3; ++a) end[3 * r + a] = centre[a];
      range[r] = near;
      const int32_t row = row_[size_t(key[0] - lo[0]) +
                               size_t(dims[0]) * (size_t(key[1] - lo[1]) +
                                                  size_t(dims[1]) * size_t(key[2] - lo[2]))];
      if (row < 0 || !std::isfinite(centroid_(row, 0))) break;  // no points: the entry face
      const Eigen::Vector3d c = centroid_.row(row).transpose(), n = normal_.row(row).transpose();
      const double facing = d.dot(n);
      double t = (c - origin).dot(d);  // level with the centroid
      bool plane = std::isfinite(n[0]) && std::abs(facing) > 1e-6;
      if (plane) t = (c - origin).dot(n) / facing;
      const double inside = far - 1e-4 * res;  // a point on the far face is the next voxel's
      if (plane && t > far && attempt < max_continue) {  // the surface lies beyond: go on
        travelled = far + 1e-4 * res;
        from = origin + d * travelled;
        range[r] = inside;
        continue;
      }
      range[r] = std::clamp(t, near, std::max(near, inside));
      break;
    }
  }
}

}  // namespace ess
