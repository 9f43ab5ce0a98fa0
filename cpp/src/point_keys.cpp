// Packed keys of points (see point_keys.hpp).
#include "ess/point_keys.hpp"

#include <cmath>

#include "ess/parallel.hpp"

namespace ess {

namespace {

inline uint64_t axisKey(double coord, const KeySpace& space) {
  const double scaled = std::floor(space.toUnits(coord)) + double(kKeyCenter);
  if (!(std::abs(scaled) < 4611686018427387904.0)) return uint64_t(INT64_MIN);  // 2^62
  return uint64_t(int64_t(scaled));
}

}  // namespace

template <typename Scalar>
void packPointKeys(const StridedPointsRef<Scalar>& points, double resolution, int64_t* out,
                   int threads) {
  const KeySpace space(resolution);
  const int64_t n = points.rows();
#pragma omp parallel for schedule(static) num_threads(threadCount(threads))
  for (int64_t i = 0; i < n; ++i) {
    const uint64_t kx = axisKey(double(points(i, 0)), space);
    const uint64_t ky = axisKey(double(points(i, 1)), space);
    const uint64_t kz = axisKey(double(points(i, 2)), space);
    out[i] = int64_t((kx << 32) | (ky << 16) | kz);  // numpy's int64 shifts and or, bit for bit
  }
}

template void packPointKeys<float>(const StridedPointsRef<float>&, double, int64_t*, int);
template void packPointKeys<double>(const StridedPointsRef<double>&, double, int64_t*, int);

}  // namespace ess
