// ess::packPointKeys against KeySpace + packKey point by point, and its unchecked edges.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "ess/point_keys.hpp"

namespace {

using PointsD = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

TEST(PackPointKeys, EqualsKeySpaceAndPackKeyOnBordersAndAtRandom) {
  const double res = 0.1;
  const ess::KeySpace space(res);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  PointsD p(2000, 3);
  for (int i = 0; i < 1000; ++i) p.row(i) << u(rng), u(rng), u(rng);
  for (int i = 1000; i < 2000; ++i) {  // voxel borders, where a rounding slip changes the key
    const double b = (i - 1500) * res;
    p.row(i) << b, std::nextafter(b, -1e9), std::nextafter(b, 1e9);
  }
  std::vector<int64_t> out(p.rows());
  ess::packPointKeys<double>(p, res, out.data(), 2);
  for (int i = 0; i < p.rows(); ++i) {
    octomap::OcTreeKey k;
    ASSERT_TRUE(space.coordToKeyChecked(p(i, 0), p(i, 1), p(i, 2), k));
    EXPECT_EQ(uint64_t(out[i]), ess::packKey(k)) << i;
  }
}

TEST(PackPointKeys, FloatPointsAreWidenedAndNonFiniteGetTheMinimumKey) {
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> p(2, 3);
  p << 0.3f, -0.05f, 1.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f;
  std::vector<int64_t> out(2);
  ess::packPointKeys<float>(p, 0.1, out.data(), 1);
  const ess::KeySpace space(0.1);
  const uint64_t kx = space.coordToKeyUnchecked(double(0.3f));
  const uint64_t ky = space.coordToKeyUnchecked(double(-0.05f));
  const uint64_t kz = space.coordToKeyUnchecked(1.0);
  EXPECT_EQ(uint64_t(out[0]), (kx << 32) | (ky << 16) | kz);
  // NaN x: key INT64_MIN, shifted out of the word by 32 as numpy's int64 shift does.
  EXPECT_EQ(out[1], int64_t((uint64_t(32768) << 16) | uint64_t(32768)));
}

}  // namespace
