// Per-object ICP: crop the target around each object through one x-y bucket grid, then align
// the object's centred reference points to the crop coarse to fine with PCL's ICP.
#include "ess/registration.hpp"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "ess/parallel.hpp"
#include "ess/xy_buckets.hpp"

namespace ess {
namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
constexpr double kCellM = 1.0;  // bucket size: the crop of a ~1 m object visits ~9 cells

bool finite(const float* p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

void check(const PointsFRef& source, const std::vector<int64_t>& offsets, const PointsRef& origins,
           const AlignParams& p) {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("align_objects: " + what);
  };
  const int64_t k = origins.rows();
  if (int64_t(offsets.size()) != k + 1)
    fail("offsets must have K + 1 = " + std::to_string(k + 1) + " entries, got " +
         std::to_string(offsets.size()));
  if (offsets.front() != 0 || offsets.back() != source.rows())
    fail("offsets must start at 0 and end at the number of source points (" +
         std::to_string(source.rows()) + ")");
  for (int64_t i = 0; i < k; ++i)
    if (offsets[i + 1] < offsets[i])
      fail("offsets must not decrease (object " + std::to_string(i) + ")");
  for (int64_t i = 0; i < k; ++i)
    if (!origins.row(i).allFinite()) fail("origin " + std::to_string(i) + " is not finite");
  for (int64_t j = 0; j < source.rows(); ++j)
    if (!finite(source.row(j).data())) fail("source point " + std::to_string(j) + " is not finite");
  if (p.correspondence_schedule_m.empty()) fail("the correspondence schedule is empty");
  for (double d : p.correspondence_schedule_m)
    if (!(d > 0) || !std::isfinite(d)) fail("correspondence distances must be finite and > 0");
  if (!(p.crop_margin_m >= 0) || !std::isfinite(p.crop_margin_m))
    fail("crop_margin_m must be finite and >= 0");
  if (p.max_iterations < 1) fail("max_iterations must be >= 1");
  if (!(p.transformation_epsilon >= 0)) fail("transformation_epsilon must be >= 0");
  if (p.min_target_points < 0) fail("min_target_points must be >= 0");
  if (p.max_target_points < std::max<int64_t>(p.min_target_points, 1))
    fail("max_target_points must be >= max(min_target_points, 1)");
  if (p.max_source_points < 1) fail("max_source_points must be >= 1");
  if (!(p.inlier_m > 0) || !std::isfinite(p.inlier_m)) fail("inlier_m must be finite and > 0");
}

// Mixed into the object's seed so that its source sample is not drawn like its crop's.
constexpr uint64_t kSourceSeed = 0x9e3779b97f4a7c15ULL;

// Keeps a uniform random sample of `keep` entries (partial Fisher-Yates with `seed`: the same
// sample on every run and thread count), back in increasing order for memory locality.
template <class Index>
void thin(std::vector<Index>& idx, int64_t keep, uint64_t seed) {
  if (int64_t(idx.size()) <= keep) return;
  std::mt19937_64 rng{seed};
  for (int64_t i = 0; i < keep; ++i) {
    std::uniform_int_distribution<int64_t> pick(i, int64_t(idx.size()) - 1);
    std::swap(idx[i], idx[pick(rng)]);
  }
  idx.resize(keep);
  std::sort(idx.begin(), idx.end());
}

struct Fit {
  Eigen::Matrix4d transform;
  double fitness;
  bool converged;
  int64_t inliers;
};

// Object k (source rows b..e-1, origin o) aligned to the crop `idx`, which is thinned in place.
Fit alignOne(int64_t k, const PointsFRef& source, int64_t b, int64_t e, const Eigen::Vector3d& o,
             const PointsFRef& target, std::vector<uint32_t>& idx, const AlignParams& p) {
  thin(idx, p.max_target_points, uint64_t(k));
  std::vector<int64_t> rows(e - b);
  for (int64_t j = b; j < e; ++j) rows[j - b] = j;
  thin(rows, p.max_source_points, uint64_t(k) ^ kSourceSeed);
  // Centred on the origin, so that ICP's rotation is about the object's pivot.
  auto src = pcl::make_shared<Cloud>();
  auto tgt = pcl::make_shared<Cloud>();
  src->points.reserve(rows.size());
  for (int64_t j : rows) {
    const float* q = source.row(j).data();
    src->points.emplace_back(float(q[0] - o.x()), float(q[1] - o.y()), float(q[2] - o.z()));
  }
  tgt->points.reserve(idx.size());
  for (uint32_t j : idx) {
    const float* q = target.row(j).data();
    tgt->points.emplace_back(float(q[0] - o.x()), float(q[1] - o.y()), float(q[2] - o.z()));
  }
  for (Cloud* c : {src.get(), tgt.get()}) c->width = uint32_t(c->size()), c->height = 1;

  pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
  icp.setInputSource(src);
  icp.setInputTarget(tgt);  // its k-d tree is built once, for all stages
  icp.setMaximumIterations(p.max_iterations);
  icp.setTransformationEpsilon(p.transformation_epsilon);
  Cloud aligned;
  Eigen::Matrix4f t = Eigen::Matrix4f::Identity();
  bool converged = true;
  for (double d : p.correspondence_schedule_m) {
    icp.setMaxCorrespondenceDistance(d);
    icp.align(aligned, t);
    converged = converged && icp.hasConverged();
    t = icp.getFinalTransformation();
  }
  // getFitnessScore compares squared distances with its argument: d² keeps the inliers
  // within the last stage's correspondence distance d.
  const double d = p.correspondence_schedule_m.back();
  const double f = icp.getFitnessScore(d * d);
  const double kInf = std::numeric_limits<double>::infinity();
  // Inliers over all the object's points, on the k-d tree ICP built for the crop.
  const auto tree = icp.getSearchMethodTarget();
  const float r2 = float(p.inlier_m * p.inlier_m);
  std::vector<int> nn(1);
  std::vector<float> nn_d2(1);
  int64_t inliers = 0;
  for (int64_t j = b; j < e; ++j) {
    const float* q = source.row(j).data();
    const Eigen::Vector4f c(float(q[0] - o.x()), float(q[1] - o.y()), float(q[2] - o.z()), 1.f);
    const Eigen::Vector4f m = t * c;
    pcl::PointXYZ pt(m.x(), m.y(), m.z());
    if (tree->nearestKSearch(pt, 1, nn, nn_d2) > 0 && nn_d2[0] <= r2) ++inliers;
  }
  return {t.cast<double>(), f == std::numeric_limits<double>::max() ? kInf : f, converged, inliers};
}

}  // namespace

AlignResult alignObjects(const PointsFRef& source, const std::vector<int64_t>& offsets,
                         const PointsRef& origins, const PointsFRef& target,
                         const AlignParams& params) {
  check(source, offsets, origins, params);
  const int64_t k = origins.rows();
  AlignResult r;
  r.transforms.assign(k, Eigen::Matrix4d::Identity());
  r.fitness.assign(k, std::numeric_limits<double>::quiet_NaN());
  r.target_points.assign(k, 0);
  r.inliers.assign(k, 0);
  // std::vector<bool> packs bits: threads must not write neighbouring objects' flags into it.
  std::vector<char> converged(k, 0);
  if (k == 0) return r;
  const XYBuckets buckets(target, kCellM, params.threads);
#pragma omp parallel for num_threads(threadCount(params.threads)) schedule(dynamic, 1)
  for (int64_t i = 0; i < k; ++i) {
    const int64_t b = offsets[i], e = offsets[i + 1];
    if (b == e) continue;
    const Eigen::Matrix<float, 1, 3> lo = source.middleRows(b, e - b).colwise().minCoeff();
    const Eigen::Matrix<float, 1, 3> hi = source.middleRows(b, e - b).colwise().maxCoeff();
    const Eigen::Vector3d margin = Eigen::Vector3d::Constant(params.crop_margin_m);
    std::vector<uint32_t> idx = buckets.crop(lo.cast<double>().transpose() - margin,
                                             hi.cast<double>().transpose() + margin);
    r.target_points[i] = int64_t(idx.size());
    if (int64_t(idx.size()) < params.min_target_points) continue;
    const Fit fit = alignOne(i, source, b, e, origins.row(i).transpose(), target, idx, params);
    r.transforms[i] = fit.transform;
    r.fitness[i] = fit.fitness;
    converged[i] = fit.converged;
    r.inliers[i] = fit.inliers;
  }
  r.converged.assign(converged.begin(), converged.end());
  return r;
}

}  // namespace ess
