// The 2D ray geometry of §3.3.2: Bresenham lines, circle end points, precomputed ray offsets.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_set>

#include "ess/grid2d.hpp"

namespace ess {
namespace {

Cells toCells(const std::vector<int32_t>& xy) {
  Cells cells(xy.size() / 2, 2);
  std::copy(xy.begin(), xy.end(), cells.data());
  return cells;
}

}  // namespace

Cells bresenhamLine(int x0, int y0, int x1, int y1) {
  // Integer all-octant form: err tracks both axes, so no octant switch is needed.
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  Cells cells(std::max(dx, -dy) + 1, 2);
  int err = dx + dy;
  for (int i = 0;; ++i) {
    cells(i, 0) = x0;
    cells(i, 1) = y0;
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    if (e2 >= dy) err += dy, x0 += sx;
    if (e2 <= dx) err += dx, y0 += sy;
  }
  return cells;
}

Cells circlePointsAngle(double radius, double step_deg) {
  if (!(step_deg > 0.0) || !(radius >= 0.0)) throw std::invalid_argument("step must be > 0");
  // The tolerance keeps exact lattice values (R sin 180° = -1e-16 R) in their own cell.
  const double tol = 1e-9 * std::max(1.0, radius);
  std::vector<int32_t> xy;
  std::unordered_set<int64_t> seen;
  for (int64_t i = 0;; ++i) {
    const double deg = -180.0 + double(i) * step_deg;
    if (deg >= 180.0 - 1e-9) break;
    const double theta = deg * M_PI / 180.0;
    const int32_t x = int32_t(std::floor(radius * std::cos(theta) + tol));
    const int32_t y = int32_t(std::floor(radius * std::sin(theta) + tol));
    if (seen.insert((int64_t(x) << 32) ^ uint32_t(y)).second) xy.insert(xy.end(), {x, y});
  }
  return toCells(xy);
}

Cells circlePointsBresenham(int radius) {
  if (radius < 0) throw std::invalid_argument("radius must be >= 0");
  std::vector<std::pair<int, int>> pts;
  for (int x = 0, y = radius, d = 1 - radius; x <= y;) {  // octant 0 <= x <= y
    for (int s : {1, -1})
      for (int t : {1, -1}) pts.insert(pts.end(), {{s * x, t * y}, {s * y, t * x}});
    ++x;
    if (d < 0) {
      d += 2 * x + 1;
    } else {
      --y;
      d += 2 * (x - y) + 1;
    }
  }
  auto angle = [](const std::pair<int, int>& p) {
    const double a = std::atan2(double(p.second), double(p.first));
    return a >= M_PI ? -M_PI : a;  // start at -180° as the angle-increment version
  };
  std::sort(pts.begin(), pts.end(), [&](const auto& a, const auto& b) {
    return angle(a) < angle(b) || (angle(a) == angle(b) && a < b);
  });
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  std::vector<int32_t> xy;
  for (const auto& p : pts) xy.insert(xy.end(), {p.first, p.second});
  return toCells(xy);
}

RayOffsets rayOffsets(const CellsRef& endpoints) {
  RayOffsets rays;
  std::vector<int32_t> xy;
  for (Eigen::Index i = 0; i < endpoints.rows(); ++i) {
    const Cells line = bresenhamLine(0, 0, endpoints(i, 0), endpoints(i, 1));
    xy.insert(xy.end(), line.data(), line.data() + line.size());
    rays.starts.push_back(int64_t(xy.size() / 2));
  }
  rays.offsets = toCells(xy);
  return rays;
}

}  // namespace ess
