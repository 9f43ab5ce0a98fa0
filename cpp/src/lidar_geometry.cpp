#include "ess/lidar_geometry.hpp"

namespace ess {

Points rotateYaw(const PointsRef& v, double c, double s) {
  Points out(v.rows(), 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const double x = v(i, 0), y = v(i, 1);
    out(i, 0) = c * x - s * y;
    out(i, 1) = s * x + c * y;
    out(i, 2) = v(i, 2);
  }
  return out;
}

Points reframe(const PointsRef& p, const Eigen::Vector3d& from, double c1, double s1, double c2,
               double s2, const Eigen::Vector3d& to) {
  Points out(p.rows(), 3);
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const double x = p(i, 0) - from.x(), y = p(i, 1) - from.y(), z = p(i, 2) - from.z();
    const double x1 = c1 * x - s1 * y, y1 = s1 * x + c1 * y;
    out(i, 0) = (c2 * x1 - s2 * y1) + to.x();
    out(i, 1) = (s2 * x1 + c2 * y1) + to.y();
    out(i, 2) = z + to.z();
  }
  return out;
}

Points rayPoints(const Eigen::Vector3d& origin, const PointsRef& directions, const int64_t* rows,
                 const double* ranges, size_t n, double min_range, double max_range,
                 std::vector<uint8_t>& keep) {
  keep.resize(n);
  size_t kept = 0;
  for (size_t i = 0; i < n; ++i) {
    keep[i] = ranges[i] >= min_range && ranges[i] <= max_range;
    kept += keep[i];
  }
  Points out(Eigen::Index(kept), 3);
  Eigen::Index j = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!keep[i]) continue;
    const Eigen::Index row = rows ? Eigen::Index(rows[i]) : Eigen::Index(i);
    for (int a = 0; a < 3; ++a) out(j, a) = origin[a] + directions(row, a) * ranges[i];
    ++j;
  }
  return out;
}

}  // namespace ess
