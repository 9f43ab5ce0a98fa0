// Reverse (TLS) and forward visibility on a hand-made scene: a wall behind an occluder.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "ess/dense_grid.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/visibility.hpp"

namespace {

struct Scene {
  ess::OccupancyMap map{0.1};
  ess::Points targets;
  Scene() {
    std::vector<Eigen::Vector3d> pts;
    for (int j = -20; j < 20; ++j)  // wall at x = 3.05, y and z in [-2, 2)
      for (int k = -20; k < 20; ++k) pts.emplace_back(3.05, 0.1 * j + 0.05, 0.1 * k + 0.05);
    for (int j = -2; j < 2; ++j)  // occluder 0.4 x 0.4 m at x = 1.55, centred on the axis
      for (int k = -2; k < 2; ++k) pts.emplace_back(1.55, 0.1 * j + 0.05, 0.1 * k + 0.05);
    pts.emplace_back(0.05, 0.25, 0.35);   // too close for a 0.6 m minimum range
    pts.emplace_back(0.05, 0.05, -1.55);  // straight below the scanner
    targets.resize(pts.size(), 3);
    for (size_t i = 0; i < pts.size(); ++i) targets.row(i) = pts[i];
    map.setOccupied(targets);
  }
  int index(double x, double y, double z) const {
    for (Eigen::Index i = 0; i < targets.rows(); ++i)
      if ((targets.row(i) - Eigen::RowVector3d(x, y, z)).norm() < 1e-6) return int(i);
    return -1;
  }
};

// The one SP of these tests: near the scene's origin, off the voxel centres.
ess::Points scanningPosition() {
  ess::Points sp(1, 3);
  sp << 0.03, 0.02, 0.01;
  return sp;
}

bool contains(const std::vector<int64_t>& v, int i) {
  return std::binary_search(v.begin(), v.end(), int64_t(i));
}

}  // namespace

TEST(Visibility, OccluderHidesTheWallBehindIt) {
  Scene s;
  const ess::DenseGrid grid = ess::DenseGrid::fromMap(s.map);
  const ess::Points sp = scanningPosition();
  ess::VisibilityParams p;
  p.min_range = 0.6;
  p.nadir_exclusion_deg = 30.0;
  const auto dense = ess::visibleTargets(grid, sp, s.targets, p)[0];
  const auto ref = ess::visibleTargets(grid, sp, s.targets, p, &s.map)[0];
  EXPECT_EQ(dense, ref);
  EXPECT_TRUE(contains(dense, s.index(1.55, 0.05, 0.05)));    // occluder's front
  EXPECT_FALSE(contains(dense, s.index(3.05, 0.05, 0.05)));   // wall right behind it
  EXPECT_TRUE(contains(dense, s.index(3.05, 1.55, 0.05)));    // wall off to the side
  EXPECT_FALSE(contains(dense, s.index(0.05, 0.25, 0.35)));   // nearer than min range
  EXPECT_FALSE(contains(dense, s.index(0.05, 0.05, -1.55)));  // in the nadir cone
  // The wall's shadow: the occluder (0.4 m at 1.5 m) covers about 0.8 m of the wall at 3 m.
  int hidden = 0;
  for (int j = -20; j < 20; ++j) hidden += !contains(dense, s.index(3.05, 0.1 * j + 0.05, 0.05));
  EXPECT_GE(hidden, 7);
  EXPECT_LE(hidden, 10);
  p.nadir_exclusion_deg = 0.0;
  EXPECT_TRUE(contains(ess::visibleTargets(grid, sp, s.targets, p)[0], s.index(0.05, 0.05, -1.55)));
}

TEST(Visibility, ForwardRaysSeeASubsetOfTheReverseSet) {
  Scene s;
  const ess::DenseGrid grid = ess::DenseGrid::fromMap(s.map);
  const ess::Points sp = scanningPosition();
  ess::VisibilityParams p;
  const auto reverse = ess::visibleTargets(grid, sp, s.targets, p)[0];
  const ess::Points dirs = ess::sphereDirections(0.5, 0.5, 180.0);
  const auto forward = ess::forwardVisibleTargets(grid, sp, s.targets, dirs, p)[0];
  ASSERT_GT(forward.size(), 100u);
  std::vector<int64_t> extra;
  std::set_difference(forward.begin(), forward.end(), reverse.begin(), reverse.end(),
                      std::back_inserter(extra));
  EXPECT_LE(extra.size(), forward.size() / 50);  // only rays through exact edges differ
}

TEST(Visibility, SphereDirectionsAreUnitAndCoverTheFieldOfView) {
  const ess::Points d = ess::sphereDirections(1.0, 1.0, 150.0);
  EXPECT_EQ(d.rows(), 1 + 150 * 360);  // the zenith once, then 150 rings of 360
  for (Eigen::Index i = 0; i < d.rows(); ++i) ASSERT_NEAR(d.row(i).norm(), 1.0, 1e-12);
  EXPECT_NEAR(d.col(2).minCoeff(), std::cos(150.0 * M_PI / 180.0), 1e-9);
}
