// Reverse TLS selection: one pass over the reference points in their order (see tls_select.hpp).
// Compiled with -ffp-contract=off (cpp/CMakeLists.txt): r must be numpy's r to the last bit.
#include "ess/tls_select.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "ess/parallel.hpp"

namespace ess {

namespace {

constexpr double kDegreesPerRadian = 180.0 / 3.14159265358979323846;  // numpy's degrees
constexpr int64_t kBlock = 1 << 16;  // points per work item: small enough to balance threads

}  // namespace

template <typename Scalar>
TlsCandidates selectTlsCandidates(const StridedPointsRef<Scalar>& points,
                                  const StridedIndexRef& voxel, const IndexRef& visible,
                                  int64_t n_voxels, const Eigen::Vector3d& origin,
                                  const TlsWindow& window, int threads) {
  const int64_t n = points.rows();
  if (voxel.size() != n)
    throw std::invalid_argument("voxel has " + std::to_string(voxel.size()) + " entries for " +
                                std::to_string(n) + " points");
  std::vector<uint8_t> seen(size_t(n_voxels) + 1, 0);  // seen[v + 1]: voxel -1 is never seen
  for (Eigen::Index k = 0; k < visible.size(); ++k) {
    const int64_t v = visible[k];
    if (v < 0 || v >= n_voxels)
      throw std::invalid_argument("visible voxel " + std::to_string(v) + " outside 0.." +
                                  std::to_string(n_voxels - 1));
    seen[size_t(v) + 1] = 1;
  }
  const int64_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<TlsCandidates> parts(size_t(std::max<int64_t>(blocks, 0)));
  const double lo = window.v_min_deg, hi = window.v_max_deg, m = window.margin_deg;

#pragma omp parallel for schedule(dynamic, 4) num_threads(threadCount(threads))
  for (int64_t b = 0; b < blocks; ++b) {
    TlsCandidates& out = parts[size_t(b)];
    const int64_t end = std::min(n, (b + 1) * kBlock);
    for (int64_t i = b * kBlock; i < end; ++i) {
      const int32_t v = voxel(i);
      if (v < -1 || v >= n_voxels || !seen[size_t(int64_t(v) + 1)]) continue;
      const double dx = double(points(i, 0)) - origin[0];
      const double dy = double(points(i, 1)) - origin[1];
      const double dz = double(points(i, 2)) - origin[2];
      const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
      if (!(r >= window.min_range && r <= window.max_range)) continue;
      const double s = std::clamp(dz / std::max(r, 1e-12), -1.0, 1.0);
      const double el = std::asin(s) * kDegreesPerRadian;
      const bool near_edge = std::abs(el - lo) <= m || std::abs(el - hi) <= m;
      if (!near_edge && !(el >= lo && el <= hi)) continue;
      if (near_edge) out.borderline.push_back(int64_t(out.index.size()));
      out.index.push_back(i);
      out.range.push_back(r);
    }
  }
  TlsCandidates all;
  size_t total = 0;
  for (const auto& p : parts) total += p.index.size();
  all.index.reserve(total);
  all.range.reserve(total);
  for (auto& p : parts) {
    for (int64_t k : p.borderline) all.borderline.push_back(int64_t(all.index.size()) + k);
    all.index.insert(all.index.end(), p.index.begin(), p.index.end());
    all.range.insert(all.range.end(), p.range.begin(), p.range.end());
    p = TlsCandidates();  // release as we go: the parts hold the whole result once more
  }
  return all;
}

TlsCandidates thinTlsCandidates(const IndexRef& index, const RangesRef& range,
                                const RangesRef& uniform, double a_h, double a_v,
                                double reference_density) {
  if (range.size() != index.size() || uniform.size() != index.size())
    throw std::invalid_argument(std::to_string(uniform.size()) + " draws and " +
                                std::to_string(range.size()) + " ranges for " +
                                std::to_string(index.size()) + " candidates");
  TlsCandidates kept;
  for (Eigen::Index k = 0; k < index.size(); ++k) {
    const double r = range[k];
    const double density = 1.0 / (r * r * a_h * a_v);  // ((r² · a_h) · a_v), as numpy
    if (uniform[k] < density / reference_density) {
      kept.index.push_back(index[k]);
      kept.range.push_back(r);
    }
  }
  return kept;
}

template <typename Scalar>
int64_t tlsPoints(const StridedPointsRef<Scalar>& points, const StridedIndexRef& object_ids,
                  const IndexRef& index, const RangesRef& range, const RangesRef* measured,
                  const Eigen::Vector3d& origin, double min_range, double max_range, double* out,
                  int32_t* ids) {
  if (object_ids.size() != points.rows() || range.size() != index.size() ||
      (measured != nullptr && measured->size() != index.size()))
    throw std::invalid_argument("tlsPoints: mismatched lengths");
  int64_t n = 0;
  for (Eigen::Index k = 0; k < index.size(); ++k) {
    const int64_t i = index[k];
    if (i < 0 || i >= points.rows())
      throw std::invalid_argument("point index " + std::to_string(i) + " out of range");
    const double m = measured != nullptr ? (*measured)[k] : 0.0;
    if (measured != nullptr && !(m >= min_range && m <= max_range)) continue;
    double* p = out + 3 * n;
    for (int a = 0; a < 3; ++a) {
      const double d = double(points(i, a)) - origin[a];
      p[a] = measured != nullptr ? origin[a] + d / range[k] * m : origin[a] + d;  // numpy's
    }
    ids[n++] = object_ids(i);
  }
  return n;
}

template int64_t tlsPoints<float>(const StridedPointsRef<float>&, const StridedIndexRef&,
                                  const IndexRef&, const RangesRef&, const RangesRef*,
                                  const Eigen::Vector3d&, double, double, double*, int32_t*);
template int64_t tlsPoints<double>(const StridedPointsRef<double>&, const StridedIndexRef&,
                                   const IndexRef&, const RangesRef&, const RangesRef*,
                                   const Eigen::Vector3d&, double, double, double*, int32_t*);

template TlsCandidates selectTlsCandidates<float>(const StridedPointsRef<float>&,
                                                  const StridedIndexRef&, const IndexRef&, int64_t,
                                                  const Eigen::Vector3d&, const TlsWindow&, int);
template TlsCandidates selectTlsCandidates<double>(const StridedPointsRef<double>&,
                                                   const StridedIndexRef&, const IndexRef&, int64_t,
                                                   const Eigen::Vector3d&, const TlsWindow&, int);

}  // namespace ess
