// ess::updateInnerOccupancy: the same tree as OctoMap's updateInnerOccupancy, node for node.
#include <gtest/gtest.h>

#include <random>
#include <string>

#include "ess/inner_occupancy.hpp"
#include "ess/occupancy_map.hpp"

using ess::OccupancyMap;
using ess::Points;

namespace {

Points randomCloud(int n, unsigned seed, double half) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-half, half);
  Points p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), 0.3 * u(rng);
  return p;
}

// Two maps given the same lazily inserted clouds (their inner nodes stale).
void twoStaleMaps(OccupancyMap& a, OccupancyMap& b, double half) {
  for (unsigned c = 0; c < 4; ++c) {
    const Points cloud = randomCloud(4000, 30 + c, half);
    const Eigen::Vector3d origin(0.4 * c, -0.2 * c, 0.3);
    a.insertPointCloud(cloud, origin, -1.0, true);
    b.insertPointCloud(cloud, origin, -1.0, true);
  }
}

}  // namespace

TEST(InnerOccupancy, EqualsOctomapsOwnOnStaleTrees) {
  for (int threads : {1, 2, 3}) {
    OccupancyMap octomap_way(0.1), ours(0.1);
    twoStaleMaps(octomap_way, ours, 8.0);
    ASSERT_EQ(octomap_way.toBytes(), ours.toBytes());
    octomap_way.tree().updateInnerOccupancy();
    const std::string stale = ours.toBytes();
    ess::updateInnerOccupancy(ours.tree(), threads);
    EXPECT_NE(ours.toBytes(), stale);  // there was something to update
    EXPECT_EQ(ours.toBytes(), octomap_way.toBytes()) << threads << " threads";
  }
}

TEST(InnerOccupancy, SmallAndEmptyTrees) {
  OccupancyMap empty(0.1);
  ess::updateInnerOccupancy(empty.tree(), 2);  // no root: nothing to do
  EXPECT_EQ(empty.tree().size(), 0u);
  // A cloud within a few voxels: few subtrees at the split depth, most threads idle.
  OccupancyMap octomap_way(0.1), ours(0.1);
  twoStaleMaps(octomap_way, ours, 0.3);
  octomap_way.tree().updateInnerOccupancy();
  ess::updateInnerOccupancy(ours.tree(), 4);
  EXPECT_EQ(ours.toBytes(), octomap_way.toBytes());
  // The nodes above the split depth are updated too, up to the root.
  const auto* root = ours.tree().getRoot();
  ASSERT_NE(root, nullptr);
  EXPECT_FLOAT_EQ(root->getLogOdds(), root->getMaxChildLogOdds());
}
