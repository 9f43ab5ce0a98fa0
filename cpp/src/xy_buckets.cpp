// x-y buckets: two passes over the same static chunks of points (count per chunk and cell,
// then fill), so the fill is parallel and its order deterministic.
#include "ess/xy_buckets.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "ess/parallel.hpp"

namespace ess {
namespace {

constexpr int64_t kMaxCells = int64_t(1) << 22;  // 32 MB of starts; a 2 km square at 1 m

bool finite(const float* p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

int64_t clampCell(double u, int64_t n) {
  return std::clamp<int64_t>(int64_t(std::floor(std::clamp(u, -1.0, double(n)))), 0, n - 1);
}

}  // namespace

XYBuckets::XYBuckets(const PointsFRef& points, double cell_m, int threads)
    : data_(points.data()), stride_(points.outerStride()) {
  const int64_t m = points.rows();
  if (m >= int64_t(std::numeric_limits<uint32_t>::max()))
    throw std::invalid_argument("at most 2^32 - 2 points can be bucketed");
  if (!(cell_m > 0)) throw std::invalid_argument("bucket cell size must be > 0");
  const int nt = threadCount(threads);
  const double kInf = std::numeric_limits<double>::infinity();
  double lo[2] = {kInf, kInf}, hi[2] = {-kInf, -kInf};
#pragma omp parallel num_threads(nt)
  {
    double tlo[2] = {kInf, kInf}, thi[2] = {-kInf, -kInf};
#pragma omp for schedule(static) nowait
    for (int64_t j = 0; j < m; ++j) {
      const float* p = points.row(j).data();
      if (!finite(p)) continue;
      for (int a = 0; a < 2; ++a) tlo[a] = std::min(tlo[a], double(p[a]));
      for (int a = 0; a < 2; ++a) thi[a] = std::max(thi[a], double(p[a]));
    }
#pragma omp critical
    for (int a = 0; a < 2; ++a) lo[a] = std::min(lo[a], tlo[a]), hi[a] = std::max(hi[a], thi[a]);
  }
  if (!(lo[0] <= hi[0])) return;  // no finite point: no cells
  x0_ = lo[0], y0_ = lo[1];
  cell_ = cell_m;
  while (cells(hi[0] - lo[0]) * cells(hi[1] - lo[1]) > kMaxCells) cell_ *= 2;
  nx_ = cells(hi[0] - lo[0]), ny_ = cells(hi[1] - lo[1]);
  const int64_t nc = nx_ * ny_;
  std::vector<std::vector<int64_t>> counts(nt, std::vector<int64_t>(nc, 0));
  auto chunk = [&](int t) { return std::make_pair(m * t / nt, m * (t + 1) / nt); };
#pragma omp parallel for num_threads(nt) schedule(static, 1)
  for (int t = 0; t < nt; ++t) {
    const auto [b, e] = chunk(t);
    for (int64_t j = b; j < e; ++j) {
      const float* p = points.row(j).data();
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
      const float* p = points.row(j).data();
      if (finite(p)) index_[counts[t][cellOf(p)]++] = uint32_t(j);
    }
  }
}

std::vector<uint32_t> XYBuckets::crop(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) const {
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
        const float* p = row(index_[s]);
        if (p[0] >= lo.x() && p[0] <= hi.x() && p[1] >= lo.y() && p[1] <= hi.y() &&
            p[2] >= lo.z() && p[2] <= hi.z())
          out.push_back(index_[s]);
      }
    }
  return out;
}

int64_t XYBuckets::cells(double extent) const { return int64_t(std::floor(extent / cell_)) + 1; }

int64_t XYBuckets::cellOf(const float* p) const {
  const int64_t ix = std::min<int64_t>(int64_t((p[0] - x0_) / cell_), nx_ - 1);
  const int64_t iy = std::min<int64_t>(int64_t((p[1] - y0_) / cell_), ny_ - 1);
  return iy * nx_ + ix;
}

}  // namespace ess
