// The mesh voxelizer against hand-counted voxel sets and OctoMap's own coordToKey.
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>
#include <random>
#include <set>
#include <tuple>

#include "ess/keys.hpp"
#include "ess/voxelize.hpp"

using ess::Faces;
using ess::Keys;
using ess::Points;
using Key = std::tuple<int, int, int>;

namespace {

std::set<Key> keySet(const Keys& k) {
  std::set<Key> s;
  for (int i = 0; i < k.rows(); ++i) s.emplace(k(i, 0), k(i, 1), k(i, 2));
  return s;
}

// Axis-aligned box [lo, hi] as 12 triangles.
void box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, Points& v, Faces& f) {
  v.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    v.row(i) << (i & 1 ? hi : lo).x(), (i & 2 ? hi : lo).y(), (i & 4 ? hi : lo).z();
  f.resize(12, 3);
  f << 0, 1, 3, 0, 3, 2, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4, 1,
      3, 7, 1, 7, 5;
}

Keys oneTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                 double res) {
  Points v(3, 3);
  v << a.transpose(), b.transpose(), c.transpose();
  Faces f(1, 3);
  f << 0, 1, 2;
  return ess::voxelizeTriangles(v, f, res);
}

}  // namespace

TEST(Voxelize, UnitCubeSurface) {
  Points v;
  Faces f;
  // [0,1]^3 at 0.25: faces x = 0 and x = 1 fall in key layers 0 and 4 (floor, as coordToKey),
  // so the surface is the shell of a 5x5x5 block: 125 - 27 voxels.
  box({0, 0, 0}, {1, 1, 1}, v, f);
  const Keys k = ess::voxelizeTriangles(v, f, 0.25);
  EXPECT_EQ(k.rows(), 98);
  for (int i = 0; i < k.rows(); ++i) {
    const Eigen::Array3i r = k.row(i).transpose().array() - ess::kKeyCenter;
    EXPECT_TRUE((r >= 0).all() && (r <= 4).all());
    EXPECT_TRUE((r == 0).any() || (r == 4).any());
  }
  box({0.05, 0.05, 0.05}, {0.95, 0.95, 0.95}, v, f);  // off the boundaries: 4^3 - 2^3
  EXPECT_EQ(ess::voxelizeTriangles(v, f, 0.25).rows(), 56);
  box({-1.1, 0.1, 0.1}, {-0.1, 1.1, 1.1}, v, f);  // negative keys: layers -5 .. -1
  const Keys neg = ess::voxelizeTriangles(v, f, 0.25);
  EXPECT_EQ(neg.rows(), 98);
  EXPECT_EQ(neg.col(0).minCoeff(), ess::kKeyCenter - 5);
}

TEST(Voxelize, TriangleOnVoxelFaceGoesAbove) {
  // In the plane z = 0.5 = 2 voxels of 0.25: only key layer 2 ([0.5, 0.75)), never layer 1.
  // The footprint x, y >= 0.1, x + y <= 0.9 touches 10 cells of 0.25 (hand-counted).
  const Keys k = oneTriangle({0.1, 0.1, 0.5}, {0.8, 0.1, 0.5}, {0.1, 0.8, 0.5}, 0.25);
  EXPECT_EQ(k.rows(), 10);
  EXPECT_TRUE((k.col(2).array() == 32770).all());
  octomap::OcTree tree(0.25);
  EXPECT_EQ(tree.coordToKey(0.5), 32770);
  // The same in the plane x = 0.25 (dominant axis x): layer 1 only.
  const Keys kx = oneTriangle({0.25, 0.1, 0.1}, {0.25, 0.8, 0.1}, {0.25, 0.1, 0.8}, 0.25);
  EXPECT_EQ(kx.rows(), 10);
  EXPECT_TRUE((kx.col(0).array() == 32769).all());
}

TEST(Voxelize, LargeTiltedTriangleConnectedAndNearPlane) {
  const double res = 0.1;
  const Eigen::Vector3d a(0.03, 0.07, 0.11), b(9.1, 0.5, 3.3), c(2.2, 8.7, 6.4);
  const Keys k = oneTriangle(a, b, c, res);
  ASSERT_GT(k.rows(), 1000);
  const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
  const std::set<Key> set = keySet(k);
  const ess::KeySpace keys(res);
  for (int i = 0; i < k.rows(); ++i) {
    const Eigen::Vector3d centre(keys.keyToCoord(octomap::key_type(k(i, 0))),
                                 keys.keyToCoord(octomap::key_type(k(i, 1))),
                                 keys.keyToCoord(octomap::key_type(k(i, 2))));
    EXPECT_LE(std::abs(n.dot(centre - a)), std::sqrt(3.0) / 2 * res + 1e-12);
  }
  // 26-connected: a flood fill from the first voxel reaches all of them.
  std::set<Key> seen{*set.begin()};
  std::vector<Key> stack{*set.begin()};
  while (!stack.empty()) {
    auto [x, y, z] = stack.back();
    stack.pop_back();
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const Key q{x + dx, y + dy, z + dz};
          if (set.count(q) && seen.insert(q).second) stack.push_back(q);
        }
  }
  EXPECT_EQ(seen.size(), set.size());
  // Every point of the triangle lies in a returned voxel, keyed exactly as OctoMap does.
  octomap::OcTree tree(res);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 20000; ++i) {
    double s = u(rng), t = u(rng);
    if (s + t > 1) s = 1 - s, t = 1 - t;
    const Eigen::Vector3d p = a + s * (b - a) + t * (c - a);
    const octomap::OcTreeKey key = tree.coordToKey(p.x(), p.y(), p.z());
    EXPECT_TRUE(set.count({key[0], key[1], key[2]}));
  }
}

TEST(Voxelize, HallFloorTwoTriangles) {
  Points v(4, 3);
  v << 0.05, 0.05, 0.02, 49.95, 0.05, 0.02, 49.95, 33.95, 0.02, 0.05, 33.95, 0.02;
  Faces f(2, 3);
  f << 0, 1, 2, 0, 2, 3;
  const auto t0 = std::chrono::steady_clock::now();
  const Keys k = ess::voxelizeTriangles(v, f, 0.1);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(k.rows(), 500 * 340);
  EXPECT_TRUE((k.col(2).array() == ess::kKeyCenter).all());
  EXPECT_LT(s, 2.0);
}

TEST(Voxelize, DegenerateAndErrors) {
  // A zero-area triangle (a segment along x) still marks the voxels the segment crosses.
  const Keys seg = oneTriangle({0.05, 0.05, 0.05}, {0.95, 0.05, 0.05}, {0.5, 0.05, 0.05}, 0.1);
  EXPECT_EQ(seg.rows(), 10);
  Points v(3, 3);
  v.setZero();
  Faces f(1, 3);
  f << 0, 1, 3;
  EXPECT_THROW(ess::voxelizeTriangles(v, f, 0.1), std::invalid_argument);
  f << 0, 1, 2;
  EXPECT_THROW(ess::voxelizeTriangles(v, f, 0.0), std::invalid_argument);
  v(1, 0) = 1e6;
  EXPECT_THROW(ess::voxelizeTriangles(v, f, 0.1), std::invalid_argument);
  EXPECT_EQ(ess::voxelizeTriangles(Points(0, 3), Faces(0, 3), 0.1).rows(), 0);
}
