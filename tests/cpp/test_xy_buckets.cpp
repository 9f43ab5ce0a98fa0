// ess::XYBuckets: every finite point once, in its own cell, in increasing order, the same on
// any thread count; crops equal to a brute-force box test.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "ess/xy_buckets.hpp"

namespace {

ess::PointsF randomCloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-7.3f, 12.1f);
  ess::PointsF p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng) / 2, u(rng) / 4;
  p.row(5) << std::numeric_limits<float>::quiet_NaN(), 0, 0;
  p.row(9) << 0, 0, std::numeric_limits<float>::infinity();
  return p;
}

TEST(XYBuckets, EveryFinitePointOnceInItsCellInOrder) {
  const ess::PointsF p = randomCloud(50000, 1);
  const ess::XYBuckets b(p, 1.0, 2);
  ASSERT_EQ(b.index().size(), size_t(p.rows() - 2));
  std::vector<int> seen(p.rows(), 0);
  for (int64_t c = 0; c < b.cellCount(); ++c) {
    for (int64_t s = b.start(c); s < b.start(c + 1); ++s) {
      ++seen[b.index()[s]];
      if (s > b.start(c)) EXPECT_LT(b.index()[s - 1], b.index()[s]);
    }
    // A cell's points lie within 1 m of each other in x and in y.
    float lo[2] = {1e9f, 1e9f}, hi[2] = {-1e9f, -1e9f};
    for (int64_t s = b.start(c); s < b.start(c + 1); ++s)
      for (int a = 0; a < 2; ++a)
        lo[a] = std::min(lo[a], p(b.index()[s], a)), hi[a] = std::max(hi[a], p(b.index()[s], a));
    if (b.start(c + 1) > b.start(c)) EXPECT_LE(std::max(hi[0] - lo[0], hi[1] - lo[1]), 1.0f);
  }
  for (int i = 0; i < p.rows(); ++i) EXPECT_EQ(seen[i], (i == 5 || i == 9) ? 0 : 1) << i;
  const ess::XYBuckets one(p, 1.0, 1);
  EXPECT_EQ(one.index(), b.index());
}

TEST(XYBuckets, CropsMatchABruteForceBoxTest) {
  const ess::PointsF p = randomCloud(30000, 2);
  const ess::XYBuckets b(p, 0.7, 0);
  const Eigen::Vector3d boxes[3][2] = {{{-1.0, -0.5, -0.2}, {2.5, 1.5, 1.0}},
                                       {{-20, -20, -20}, {20, 20, 20}},  // all of it
                                       {{30, 30, 0}, {31, 31, 1}}};      // none of it
  for (const auto& box : boxes) {
    const std::vector<uint32_t> got = b.crop(box[0], box[1]);
    size_t want = 0;
    for (int i = 0; i < p.rows(); ++i) {
      const Eigen::Vector3d q = p.row(i).cast<double>().transpose();
      want += q.allFinite() && (q.array() >= box[0].array()).all() &&
              (q.array() <= box[1].array()).all();
    }
    EXPECT_EQ(got.size(), want);
  }
}

TEST(XYBuckets, EmptyAndNonFiniteCloudsHaveNoCells) {
  EXPECT_EQ(ess::XYBuckets(ess::PointsF(0, 3), 1.0, 0).cellCount(), 0);
  ess::PointsF nan(2, 3);
  nan.setConstant(std::numeric_limits<float>::quiet_NaN());
  const ess::XYBuckets b(nan, 1.0, 0);
  EXPECT_EQ(b.cellCount(), 0);
  EXPECT_TRUE(b.crop(Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1)).empty());
  EXPECT_THROW(ess::XYBuckets(nan, 0.0, 0), std::invalid_argument);
}

}  // namespace
