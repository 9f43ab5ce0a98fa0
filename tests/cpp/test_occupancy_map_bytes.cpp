// OccupancyMap::toBytes / fromBytes: a checkpointed map goes on exactly as the original.
#include <gtest/gtest.h>

#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

#include "ess/occupancy_map.hpp"

using ess::OccupancyMap;
using ess::Points;

namespace {

Points randomCloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-4.0, 4.0);
  Points p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), 0.5 * u(rng);
  return p;
}

}  // namespace

TEST(OccupancyMapBytes, RoundTripKeepsEveryNodeAndGoesOnIdentically) {
  OccupancyMap map(0.1);
  // Lazy insertion leaves inner nodes stale: the copy must carry them as they are.
  map.insertPointCloudParallel(randomCloud(3000, 1), Eigen::Vector3d(0.0, 0.0, 0.2), 6.0, 2);
  const std::string bytes = map.toBytes();
  OccupancyMap copy = OccupancyMap::fromBytes(bytes);
  EXPECT_EQ(copy.toBytes(), bytes);
  EXPECT_EQ(copy.numLeafNodes(), map.numLeafNodes());
  EXPECT_DOUBLE_EQ(copy.resolution(), 0.1);

  // The next cloud, into both: still the same map, bit for bit.
  const Points next = randomCloud(3000, 2);
  map.insertPointCloudParallel(next, Eigen::Vector3d(1.0, -1.0, 0.2), 6.0, 2, true);
  copy.insertPointCloudParallel(next, Eigen::Vector3d(1.0, -1.0, 0.2), 6.0, 2, true);
  map.updateInner();
  copy.updateInner();
  EXPECT_EQ(copy.toBytes(), map.toBytes());
  EXPECT_EQ(copy.states(next), map.states(next));
}

TEST(OccupancyMapBytes, NodeStreamIsOctoMapsOwn) {
  OccupancyMap map(0.1);
  map.insertPointCloud(randomCloud(2000, 4), Eigen::Vector3d(0.0, 0.0, 0.2));
  std::ostringstream octomap_stream(std::ios::binary);
  map.tree().writeData(octomap_stream);
  const std::string ours = map.toBytes();
  const std::string theirs = octomap_stream.str();
  ASSERT_GT(ours.size(), theirs.size());
  EXPECT_EQ(ours.substr(ours.size() - theirs.size()), theirs);  // after the header
}

TEST(OccupancyMapBytes, EmptyMapRoundTrips) {
  OccupancyMap empty(0.05);
  OccupancyMap copy = OccupancyMap::fromBytes(empty.toBytes());
  EXPECT_EQ(copy.numLeafNodes(), 0u);
  EXPECT_DOUBLE_EQ(copy.resolution(), 0.05);
}

TEST(OccupancyMapBytes, ForeignOrTruncatedBytesThrow) {
  OccupancyMap map(0.1);
  map.insertPointCloud(randomCloud(500, 3), Eigen::Vector3d::Zero());
  const std::string bytes = map.toBytes();
  EXPECT_THROW(OccupancyMap::fromBytes("not a map"), std::runtime_error);
  EXPECT_THROW(OccupancyMap::fromBytes(bytes.substr(0, bytes.size() / 2)), std::runtime_error);
}
