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

namespace ess {
namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
constexpr double kCellM = 1.0;              // bucket size: a crop of a ~1 m object visits ~9
constexpr int64_t kMaxCells = int64_t(1) << 22;  // coarser cells beyond (a 2 km square hall)

bool finite(const float* p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

// The finite target points bucketed by x-y cell (CSR); inside a cell, in increasing index,
// whatever the thread count, so crops and their thinning are reproducible.
class XYBuckets {
 public:
  XYBuckets(const PointsFRef& target, int threads) : target_(target) {
    const int64_t m = target.rows();
    if (m >= int64_t(std::numeric_limits<uint32_t>::max()))
      throw std::invalid_argument("align_objects: at most 2^32 - 2 target points");
    const int nt = threadCount(threads);
    const double kInf = std::numeric_limits<double>::infinity();
    double lo[2] = {kInf, kInf}, hi[2] = {-kInf, -kInf};
#pragma omp parallel num_threads(nt)
    {
      double tlo[2] = {lo[0], lo[1]}, thi[2] = {hi[0], hi[1]};
#pragma omp for schedule(static) nowait
      for (int64_t j = 0; j < m; ++j) {
        const float* p = target.row(j).data();
        if (!finite(p)) continue;
        for (int a = 0; a < 2; ++a) tlo[a] = std::min(tlo[a], double(p[a]));
        for (int a = 0; a < 2; ++a) thi[a] = std::max(thi[a], double(p[a]));
      }
#pragma omp critical
      for (int a = 0; a < 2; ++a) lo[a] = std::min(lo[a], tlo[a]), hi[a] = std::max(hi[a], thi[a]);
    }
    if (!(lo[0] <= hi[0])) return;  // no finite point: no cells
    x0_ = lo[0], y0_ = lo[1];
    cell_ = kCellM;
    while (cells(hi[0] - lo[0]) * cells(hi[1] - lo[1]) > kMaxCells) cell_ *= 2;
    nx_ = cells(hi[0] - lo[0]), ny_ = cells(hi[1] - lo[1]);
    const int64_t nc = nx_ * ny_;
    // Two passes over the same static chunks: count per chunk and cell, then fill in order.
    std::vector<std::vector<int64_t>> counts(nt, std::vector<int64_t>(nc, 0));
    auto chunk = [&](int t) { return std::make_pair(m * t / nt, m * (t + 1) / nt); };
#pragma omp parallel for num_threads(nt) schedule(static, 1)
    for (int t = 0; t < nt; ++t) {
      const auto [b, e] = chunk(t);
      for (int64_t j = b; j < e; ++j) {
        const float* p = target.row(j).data();
        if (finite(p)) ++counts[t][cellOf(p)];
      }
    }
    start_.assign(nc + 1, 0);
    int64_t next = 0;
    for (int64_t c = 0; c < nc; ++c) {
      start_[c] = next;
      for (int t = 0; t < nt; ++t) {  // counts become each chunk's first slot in the cell
        const int64_t n = counts[t][c];
        counts[t][c] = next;
        next += n;
      }
    }
    start_[nc] = next;
    index_.resize(next);
#pragma omp parallel for num_threads(nt) schedule(static, 1)
    for (int t = 0; t < nt; ++t) {
      const auto [b, e] = chunk(t);
      for (int64_t j = b; j < e; ++j) {
        const float* p = target.row(j).data();
        if (finite(p)) index_[counts[t][cellOf(p)]++] = uint32_t(j);
      }
    }
  }

  // Indices of the finite target points inside the closed box [lo, hi].
  std::vector<uint32_t> crop(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) const {
    std::vector<uint32_t> out;
    if (nx_ == 0) return out;
    const int64_t ix0 = clampCell((lo.x() - x0_) / cell_, nx_);
    const int64_t ix1 = clampCell((hi.x() - x0_) / cell_, nx_);
    const int64_t iy0 = clampCell((lo.y() - y0_) / cell_, ny_);
    const int64_t iy1 = clampCell((hi.y() - y0_) / cell_, ny_);
    for (int64_t iy = iy0; iy <= iy1; ++iy)
      for (int64_t ix = ix0; ix <= ix1; ++ix) {
        const int64_t c = iy * nx_ + ix;
        for (int64_t s = start_[c]; s < start_[c + 1]; ++s) {
          const float* p = target_.row(index_[s]).data();
          if (p[0] >= lo.x() && p[0] <= hi.x() && p[1] >= lo.y() && p[1] <= hi.y() &&
              p[2] >= lo.z() && p[2] <= hi.z())
            out.push_back(index_[s]);
        }
      }
    return out;
  }

 private:
  int64_t cells(double extent) const { return int64_t(std::floor(extent / cell_)) + 1; }
  static int64_t clampCell(double u, int64_t n) {
    return std::clamp<int64_t>(int64_t(std::floor(std::clamp(u, -1.0, double(n)))), 0, n - 1);
  }
  int64_t cellOf(const float* p) const {
    const int64_t ix = std::min<int64_t>(int64_t((p[0] - x0_) / cell_), nx_ - 1);
    const int64_t iy = std::min<int64_t>(int64_t((p[1] - y0_) / cell_), ny_ - 1);
    return iy * nx_ + ix;
  }

  const PointsFRef& target_;
  double x0_ = 0, y0_ = 0, cell_ = kCellM;
  int64_t nx_ = 0, ny_ = 0;
  std::vector<int64_t> start_;
  std::vector<uint32_t> index_;
};

void check(const PointsFRef& source, const std::vector<int64_t>& offsets,
           const PointsRef& origins, const AlignParams& p) {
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
}

struct Fit {
  Eigen::Matrix4d transform;
  double fitness;
  bool converged;
};

// Object k (source rows b..e-1, origin o) aligned to the crop `idx`, which is thinned in place.
Fit alignOne(int64_t k, const PointsFRef& source, int64_t b, int64_t e, const Eigen::Vector3d& o,
             const PointsFRef& target, std::vector<uint32_t>& idx, const AlignParams& p) {
  if (int64_t(idx.size()) > p.max_target_points) {
    // Partial Fisher-Yates with the object's own seed: a uniform sample, reproducible.
    std::mt19937_64 rng{uint64_t(k)};
    for (int64_t i = 0; i < p.max_target_points; ++i) {
      std::uniform_int_distribution<int64_t> pick(i, int64_t(idx.size()) - 1);
      std::swap(idx[i], idx[pick(rng)]);
    }
    idx.resize(p.max_target_points);
    std::sort(idx.begin(), idx.end());  // back in memory order, for the tree build
  }
  // Centred on the origin, so that ICP's rotation is about the object's pivot.
  auto src = pcl::make_shared<Cloud>();
  auto tgt = pcl::make_shared<Cloud>();
  src->points.reserve(e - b);
  for (int64_t j = b; j < e; ++j) {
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
  return {t.cast<double>(), f == std::numeric_limits<double>::max() ? kInf : f, converged};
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
  // std::vector<bool> packs bits: threads must not write neighbouring objects' flags into it.
  std::vector<char> converged(k, 0);
  if (k == 0) return r;
  const XYBuckets buckets(target, params.threads);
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
  }
  r.converged.assign(converged.begin(), converged.end());
  return r;
}

}  // namespace ess
