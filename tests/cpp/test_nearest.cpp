// ess::nearestDistances against brute force on random data, and its edge cases.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "ess/nearest.hpp"

namespace {

ess::PointsF randomPoints(int n, std::mt19937& rng, float lo = -5.0f, float hi = 5.0f) {
  std::uniform_real_distribution<float> u(lo, hi);
  ess::PointsF p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

float bruteForce(const ess::PointsF& cloud, const Eigen::RowVector3f& q) {
  float best = std::numeric_limits<float>::infinity();
  for (int j = 0; j < cloud.rows(); ++j) {
    if (!cloud.row(j).allFinite()) continue;
    best = std::min(best, (cloud.row(j) - q).norm());
  }
  return best;
}

TEST(NearestDistances, MatchBruteForce) {
  std::mt19937 rng(7);
  const ess::PointsF cloud = randomPoints(3000, rng);
  // Queries partly inside the cloud's box, partly far outside it.
  ess::PointsF queries(600, 3);
  queries << randomPoints(400, rng), randomPoints(200, rng, -20.0f, 20.0f);
  const std::vector<float> d = ess::nearestDistances(queries, cloud, 2);
  ASSERT_EQ(d.size(), 600u);
  for (int i = 0; i < queries.rows(); ++i)
    EXPECT_NEAR(d[i], bruteForce(cloud, queries.row(i)), 1e-5f * (1.0f + d[i])) << "query " << i;
}

TEST(NearestDistances, BoundedSearchIsTheNearestWithinTheRadiusElseInfinity) {
  std::mt19937 rng(11);
  const ess::PointsF cloud = randomPoints(3000, rng);
  ess::PointsF queries(600, 3);
  queries << randomPoints(400, rng), randomPoints(200, rng, -20.0f, 20.0f);
  const float radius = 0.4f;
  const std::vector<float> d = ess::nearestDistances(queries, cloud, 2, radius);
  int inside = 0;
  for (int i = 0; i < queries.rows(); ++i) {
    const float truth = bruteForce(cloud, queries.row(i));
    if (truth < radius * 0.999f) {
      ++inside;
      EXPECT_NEAR(d[i], truth, 1e-5f * (1.0f + truth)) << "query " << i;
    } else if (truth > radius * 1.001f) {
      EXPECT_TRUE(std::isinf(d[i])) << "query " << i;
    }
  }
  EXPECT_GT(inside, 100);  // about half the queries inside the box have one that close
  EXPECT_THROW(ess::nearestDistances(queries, cloud, 1, 0.0f), std::invalid_argument);
}

TEST(NearestDistances, SameOnOneAndTwoThreads) {
  std::mt19937 rng(11);
  const ess::PointsF cloud = randomPoints(20000, rng);
  const ess::PointsF queries = randomPoints(20000, rng);
  EXPECT_EQ(ess::nearestDistances(queries, cloud, 1), ess::nearestDistances(queries, cloud, 2));
}

TEST(NearestDistances, QueryOnACloudPointIsZero) {
  std::mt19937 rng(3);
  const ess::PointsF cloud = randomPoints(500, rng);
  const std::vector<float> d = ess::nearestDistances(cloud, cloud, 0);
  for (float x : d) EXPECT_EQ(x, 0.0f);
}

TEST(NearestDistances, EmptyCloudGivesInfinity) {
  ess::PointsF queries(2, 3);
  queries << 0, 0, 0, 1, 2, 3;
  const std::vector<float> d = ess::nearestDistances(queries, ess::PointsF(0, 3), 0);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(std::isinf(d[0]) && d[0] > 0);
  EXPECT_TRUE(std::isinf(d[1]) && d[1] > 0);
}

TEST(NearestDistances, NonFiniteQueryIsNaNAndNonFiniteCloudPointsAreSkipped) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  ess::PointsF cloud(3, 3);
  cloud << nan, 0, 0, 1, 0, 0, 0, inf, 0;
  ess::PointsF queries(3, 3);
  queries << 0, 0, 0, nan, 0, 0, 0, 0, -inf;
  const std::vector<float> d = ess::nearestDistances(queries, cloud, 0);
  EXPECT_FLOAT_EQ(d[0], 1.0f);  // the only finite cloud point is (1, 0, 0)
  EXPECT_TRUE(std::isnan(d[1]));
  EXPECT_TRUE(std::isnan(d[2]));
  // A cloud of non-finite points only is empty.
  const std::vector<float> e = ess::nearestDistances(queries.topRows(1), cloud.row(0), 0);
  EXPECT_TRUE(std::isinf(e[0]));
}

TEST(NearestDistances, NoQueries) {
  std::mt19937 rng(5);
  EXPECT_TRUE(ess::nearestDistances(ess::PointsF(0, 3), randomPoints(10, rng), 0).empty());
}

}  // namespace
