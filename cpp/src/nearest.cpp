// Nearest-neighbour distances: one exact PCL k-d tree over the cloud, queries in parallel.
#include "ess/nearest.hpp"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "ess/parallel.hpp"
#include "ess/xy_buckets.hpp"

namespace ess {
namespace {

constexpr double kQueryCellM = 1.0;  // ~the tree's branches one cache holds at scan densities

bool finite(const float* p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

// The finite points only, so that the tree needs no index mapping.
pcl::PointCloud<pcl::PointXYZ>::Ptr finiteCloud(const PointsFRef& cloud) {
  auto out = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  const Eigen::Index m = cloud.rows();
  size_t count = 0;
  for (Eigen::Index j = 0; j < m; ++j) count += finite(cloud.row(j).data());
  out->points.reserve(count);
  for (Eigen::Index j = 0; j < m; ++j) {
    const float* p = cloud.row(j).data();
    if (finite(p)) out->points.emplace_back(p[0], p[1], p[2]);
  }
  out->width = uint32_t(out->points.size());
  out->height = 1;
  out->is_dense = true;
  return out;
}

}  // namespace

void nearestDistances(const PointsFRef& queries, const PointsFRef& cloud, float* out, int threads,
                      float max_distance) {
  if (!(max_distance > 0)) throw std::invalid_argument("max_distance must be > 0");
  const bool bounded = std::isfinite(max_distance);
  const float kInf = std::numeric_limits<float>::infinity();
  const Eigen::Index n = queries.rows();
  const float kNaN = std::numeric_limits<float>::quiet_NaN();
  const auto points = finiteCloud(cloud);
  if (points->empty()) {
    for (Eigen::Index i = 0; i < n; ++i)
      out[i] = finite(queries.row(i).data()) ? std::numeric_limits<float>::infinity() : kNaN;
    return;
  }
  pcl::KdTreeFLANN<pcl::PointXYZ> tree(false);  // k = 1: nothing to sort
  tree.setInputCloud(points);
  // Queries cell by cell of an x-y grid: neighbouring queries walk the same branches of the
  // tree, which is several times faster than the callers' order on clouds beyond the cache.
  // Non-finite queries are in no cell and keep their NaN.
  const XYBuckets order(queries, kQueryCellM, threads);
  const std::vector<uint32_t>& index = order.index();
  const int nt = threadCount(threads);
#pragma omp parallel for num_threads(nt) schedule(static)
  for (Eigen::Index i = 0; i < n; ++i) out[i] = kNaN;
  // nearestKSearch is const and keeps no state: one tree serves every thread.
#pragma omp parallel num_threads(nt)
  {
    pcl::Indices nearest(1);
    std::vector<float> sq(1);
#pragma omp for schedule(dynamic, 8)
    for (int64_t c = 0; c < order.cellCount(); ++c)
      for (int64_t s = order.start(c); s < order.start(c + 1); ++s) {
        const float* q = queries.row(index[s]).data();
        const pcl::PointXYZ p(q[0], q[1], q[2]);
        if (!bounded) {
          tree.nearestKSearch(p, 1, nearest, sq);
          out[index[s]] = std::sqrt(sq[0]);
        } else {  // FLANN keeps the closest max_nn (1) points within the radius
          const int found = tree.radiusSearch(p, max_distance, nearest, sq, 1);
          out[index[s]] = found > 0 ? std::sqrt(sq[0]) : kInf;
        }
      }
  }
}

std::vector<float> nearestDistances(const PointsFRef& queries, const PointsFRef& cloud, int threads,
                                    float max_distance) {
  std::vector<float> out(size_t(queries.rows()));
  nearestDistances(queries, cloud, out.data(), threads, max_distance);
  return out;
}

}  // namespace ess
