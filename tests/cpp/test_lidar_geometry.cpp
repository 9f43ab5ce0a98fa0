// The simulated LiDAR's point arithmetic (lidar_geometry.hpp); its equality with the numpy
// formulas, bit for bit, is tested from Python (test_sim_sensors.py).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "ess/lidar_geometry.hpp"

using ess::Points;

TEST(LidarGeometry, RotateYawTurnsAboutZ) {
  Points v(2, 3);
  v << 1.0, 0.0, 0.5, 0.0, 2.0, -1.0;
  const Points quarter = ess::rotateYaw(v, 0.0, 1.0);  // +90°: x -> y, y -> -x
  EXPECT_DOUBLE_EQ(quarter(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(quarter(0, 1), 1.0);
  EXPECT_DOUBLE_EQ(quarter(0, 2), 0.5);
  EXPECT_DOUBLE_EQ(quarter(1, 0), -2.0);
  EXPECT_DOUBLE_EQ(quarter(1, 1), 0.0);
  EXPECT_DOUBLE_EQ(quarter(1, 2), -1.0);
  EXPECT_EQ(ess::rotateYaw(Points(0, 3), 1.0, 0.0).rows(), 0);
}

TEST(LidarGeometry, ReframeMovesPointsWithTheSensor) {
  Points p(1, 3);
  p << 3.0, 1.0, 2.0;  // 2 m ahead of a sensor at (1, 1, 0) looking along +x
  const Eigen::Vector3d from(1.0, 1.0, 0.0), to(5.0, -2.0, 0.5);
  // seen from a sensor at `to` looking along +y: 2 m ahead of it, along +y
  const Points moved = ess::reframe(p, from, 1.0, -0.0, 0.0, 1.0, to);
  EXPECT_NEAR(moved(0, 0), 5.0, 1e-15);
  EXPECT_NEAR(moved(0, 1), 0.0, 1e-15);
  EXPECT_NEAR(moved(0, 2), 2.5, 1e-15);
}

TEST(LidarGeometry, RayPointsKeepRangesInTheWindowOnly) {
  Points dirs(3, 3);
  dirs << 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0;
  const Eigen::Vector3d origin(1.0, 2.0, 3.0);
  const int64_t rows[4] = {2, 0, 1, 2};
  const double ranges[4] = {5.0, 0.1, std::numeric_limits<double>::quiet_NaN(), 10.0};
  std::vector<uint8_t> keep;
  const Points pts = ess::rayPoints(origin, dirs, rows, ranges, 4, 0.5, 10.0, keep);
  EXPECT_EQ(keep, (std::vector<uint8_t>{1, 0, 0, 1}));  // too near, NaN: dropped; 10 m: kept
  ASSERT_EQ(pts.rows(), 2);
  EXPECT_EQ(pts.row(0), Eigen::RowVector3d(1.0, 2.0, 8.0));
  EXPECT_EQ(pts.row(1), Eigen::RowVector3d(1.0, 2.0, 13.0));
  const Points direct = ess::rayPoints(origin, dirs, nullptr, ranges, 3, 0.0, 100.0, keep);
  EXPECT_EQ(keep, (std::vector<uint8_t>{1, 1, 0}));
  EXPECT_EQ(direct.row(0), Eigen::RowVector3d(6.0, 2.0, 3.0));
  EXPECT_EQ(direct.row(1), Eigen::RowVector3d(1.0, 2.1, 3.0));
}
