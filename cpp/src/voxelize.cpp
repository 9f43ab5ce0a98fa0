// Triangle-mesh voxelization: per triangle, candidate voxels column by column along the
// normal's dominant axis, each confirmed by the Akenine-Möller triangle–box SAT.
#include "ess/voxelize.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "ess/keys.hpp"

namespace ess {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kShift = 1e-9;  // boxes are [k - kShift, k + 1 - kShift] (voxel units)

// A triangle in voxel units, relative to an integer base so that the SAT arithmetic works
// on small numbers.
struct Triangle {
  Vec3 p[3];
  Vec3 e[3];
  Vec3 n;
  double n_rad;  // 0.5 * |n|_1, the box's projected radius on the normal
};

// Akenine-Möller, "Fast 3D triangle-box overlap testing" (2001), for a cube of half-size 0.5
// centred at c. Touching counts as overlapping.
bool overlaps(const Triangle& t, const Vec3& c) {
  const Vec3 v[3] = {t.p[0] - c, t.p[1] - c, t.p[2] - c};
  for (int a = 0; a < 3; ++a) {  // the box's face normals
    if (std::min({v[0][a], v[1][a], v[2][a]}) > 0.5) return false;
    if (std::max({v[0][a], v[1][a], v[2][a]}) < -0.5) return false;
  }
  if (std::abs(t.n.dot(v[0])) > t.n_rad) return false;  // the triangle's plane
  for (int a = 0; a < 3; ++a) {                         // the 9 edge × axis directions
    for (int j = 0; j < 3; ++j) {
      Vec3 axis = Vec3::Zero();
      axis[(a + 1) % 3] = -t.e[j][(a + 2) % 3];
      axis[(a + 2) % 3] = t.e[j][(a + 1) % 3];
      const double p0 = axis.dot(v[0]), p1 = axis.dot(v[1]), p2 = axis.dot(v[2]);
      const double rad = 0.5 * axis.cwiseAbs().sum();
      if (std::min({p0, p1, p2}) > rad || std::max({p0, p1, p2}) < -rad) return false;
    }
  }
  return true;
}

// Voxel (x, y, z) above the base in voxel units: key = floor(units) + kKeyCenter (keys.hpp).
uint64_t pack(const Eigen::Vector3i& base, int x, int y, int z) {
  return packKey(octomap::OcTreeKey(base[0] + x + kKeyCenter, base[1] + y + kKeyCenter,
                                    base[2] + z + kKeyCenter));
}

void voxelizeOne(const Vec3 (&q)[3], std::vector<uint64_t>& out) {
  const Eigen::Vector3i base = q[0].array().floor().cast<int>();
  Triangle t;
  for (int i = 0; i < 3; ++i) t.p[i] = q[i] - base.cast<double>();
  for (int i = 0; i < 3; ++i) t.e[i] = t.p[(i + 1) % 3] - t.p[i];
  t.n = t.e[0].cross(t.e[1]);
  t.n_rad = 0.5 * t.n.cwiseAbs().sum();
  const Vec3 lo_c = t.p[0].cwiseMin(t.p[1]).cwiseMin(t.p[2]);
  const Vec3 hi_c = t.p[0].cwiseMax(t.p[1]).cwiseMax(t.p[2]);
  const Eigen::Vector3i lo = (lo_c.array() + kShift).floor().cast<int>();
  const Eigen::Vector3i hi = (hi_c.array() + kShift).floor().cast<int>();
  auto test = [&](int x, int y, int z) {
    if (overlaps(t, Vec3(x + 0.5 - kShift, y + 0.5 - kShift, z + 0.5 - kShift)))
      out.push_back(pack(base, x, y, z));
  };
  int w;
  const double nmax = t.n.cwiseAbs().maxCoeff(&w);
  const double scale = t.e[0].squaredNorm() + t.e[1].squaredNorm() + t.e[2].squaredNorm();
  if (!(nmax > 1e-12 * scale)) {  // degenerate (a segment or a point): the whole key box
    for (int x = lo[0]; x <= hi[0]; ++x)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int z = lo[2]; z <= hi[2]; ++z) test(x, y, z);
    return;
  }
  // Along the dominant axis w the plane crosses each (u, v) column over a short w range:
  // its extremes at the column's 4 corners, so only those few boxes get the full test.
  const int u = (w + 1) % 3, v = (w + 2) % 3;
  const double d = t.n.dot(t.p[0]);
  int k[3];
  for (k[u] = lo[u]; k[u] <= hi[u]; ++k[u]) {
    for (k[v] = lo[v]; k[v] <= hi[v]; ++k[v]) {
      double w_min = INFINITY, w_max = -INFINITY;
      for (int cu = 0; cu < 2; ++cu) {
        for (int cv = 0; cv < 2; ++cv) {
          const double pu = k[u] + cu - kShift, pv = k[v] + cv - kShift;
          const double pw = (d - t.n[u] * pu - t.n[v] * pv) / t.n[w];
          w_min = std::min(w_min, pw);
          w_max = std::max(w_max, pw);
        }
      }
      const int w_lo = std::max(lo[w], int(std::floor(w_min + kShift - 1e-6)));
      const int w_hi = std::min(hi[w], int(std::floor(w_max + kShift + 1e-6)));
      for (k[w] = w_lo; k[w] <= w_hi; ++k[w]) test(k[0], k[1], k[2]);
    }
  }
}

}  // namespace

Keys voxelizeTriangles(const PointsRef& vertices, const FacesRef& faces, double resolution) {
  if (!(resolution > 0.0)) throw std::invalid_argument("resolution must be > 0");
  const int64_t nv = vertices.rows();
  // Voxel units exactly as coordToKey computes them (keys.hpp); one voxel of margin at the top
  // for the shifted boxes.
  const KeySpace keys(resolution);
  for (int64_t i = 0; i < nv; ++i) {
    for (int a = 0; a < 3; ++a) {
      const double s = keys.toUnits(vertices(i, a));
      if (!std::isfinite(s) || s < -kKeyCenter || s >= kKeyCenter - 1)
        throw std::invalid_argument("vertex " + std::to_string(i) +
                                    " is not finite or outside OctoMap's key range");
    }
  }
  for (int64_t f = 0; f < faces.rows(); ++f)
    for (int a = 0; a < 3; ++a)
      if (faces(f, a) < 0 || faces(f, a) >= nv)
        throw std::invalid_argument("face " + std::to_string(f) +
                                    " has a vertex index out of "
                                    "range [0, " +
                                    std::to_string(nv) + ")");

  std::vector<std::vector<uint64_t>> parts;
#pragma omp parallel
  {
    std::vector<uint64_t> local;
#pragma omp for schedule(dynamic, 256) nowait
    for (int64_t f = 0; f < faces.rows(); ++f) {
      Vec3 q[3];
      for (int i = 0; i < 3; ++i)
        for (int a = 0; a < 3; ++a) q[i][a] = keys.toUnits(vertices(faces(f, i), a));
      voxelizeOne(q, local);
    }
    std::sort(local.begin(), local.end());  // each thread dedups its own share in parallel
    local.erase(std::unique(local.begin(), local.end()), local.end());
#pragma omp critical
    parts.push_back(std::move(local));
  }
  std::vector<uint64_t> all, merged;
  for (auto& part : parts) {
    merged.resize(all.size() + part.size());
    std::merge(all.begin(), all.end(), part.begin(), part.end(), merged.begin());
    merged.erase(std::unique(merged.begin(), merged.end()), merged.end());
    all.swap(merged);
  }
  Keys out(Eigen::Index(all.size()), 3);
  for (size_t i = 0; i < all.size(); ++i) {
    const octomap::OcTreeKey k = unpackKey(all[i]);
    out(i, 0) = k[0], out(i, 1) = k[1], out(i, 2) = k[2];
  }
  return out;
}

}  // namespace ess
