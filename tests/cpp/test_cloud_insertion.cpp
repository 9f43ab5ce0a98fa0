// insertPointCloudParallel against OctoMap's own insertPointCloud: the same leaves with the
// same log-odds, bit for bit, whatever path a voxel takes (new, existing, pruned, clamped).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <tuple>

#include "ess/dense_grid.hpp"
#include "ess/leaf_updates.hpp"
#include "ess/nbs.hpp"
#include "ess/occupancy_map.hpp"

using ess::OccupancyMap;
using ess::Points;

namespace {

using Leaves = std::map<std::tuple<int, int, int, unsigned>, float>;

Leaves leaves(const OccupancyMap& map) {
  Leaves out;
  const octomap::OcTree& tree = map.tree();
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const octomap::OcTreeKey k = it.getKey();
    out[{k[0], k[1], k[2], it.getDepth()}] = it->getLogOdds();
  }
  return out;
}

// A room-like cloud: points on the walls of a box around the origin, plus scattered clutter.
Points roomCloud(std::mt19937& rng, const Eigen::Vector3d& origin, int n) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Points cloud(n, 3);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d d(u(rng), u(rng), 0.4 * u(rng));
    if (i % 5 == 0) {
      d *= 3.0;  // clutter inside the room
    } else {
      d /= d.cwiseAbs().cwiseQuotient(Eigen::Vector3d(6.0, 4.0, 1.5)).maxCoeff();
    }
    cloud.row(i) = (origin + d).transpose();
  }
  return cloud;
}

void expectSameLeaves(const OccupancyMap& a, const OccupancyMap& b) {
  // the node counts too: threads create nodes without OctoMap's count, added up after
  EXPECT_EQ(a.tree().size(), b.tree().size());
  EXPECT_EQ(b.tree().size(), b.tree().calcNumNodes());
  const Leaves la = leaves(a), lb = leaves(b);
  ASSERT_EQ(la.size(), lb.size());
  size_t differ = 0;
  for (const auto& [key, value] : la) {
    const auto it = lb.find(key);
    if (it == lb.end() || it->second != value) ++differ;
  }
  EXPECT_EQ(differ, 0u);
}

}  // namespace

TEST(CloudInsertion, EqualsOctomapOverManyCloudsAndThreadCounts) {
  for (int threads : {1, 2, 3}) {
    std::mt19937 rng(7);
    OccupancyMap reference(0.1), parallel(0.1);
    Eigen::Vector3d origin(0.33, -0.21, 1.07);
    // Twelve clouds from nearby origins: existing voxels climb to the clamping bounds and
    // stay there, new ones appear at the edges, and some free voxels turn occupied.
    for (int c = 0; c < 12; ++c) {
      Points cloud = roomCloud(rng, origin, 6000);
      cloud(c, 0) = std::numeric_limits<double>::quiet_NaN();
      EXPECT_EQ(reference.insertPointCloud(cloud, origin, 5.0, true), 1u);
      EXPECT_EQ(parallel.insertPointCloudParallel(cloud, origin, 5.0, threads).dropped, 1u);
      origin += Eigen::Vector3d(0.37, 0.11, 0.0);
    }
    expectSameLeaves(reference, parallel);
    EXPECT_GT(leaves(reference).size(), 50000u);
  }
}

TEST(CloudInsertion, EqualsOctomapOnAPrunedTree) {
  std::mt19937 rng(11);
  OccupancyMap reference(0.1), parallel(0.1);
  const Eigen::Vector3d origin(0.05, 0.05, 0.05);
  for (int c = 0; c < 6; ++c) {  // free space clamped everywhere: prunable
    const Points cloud = roomCloud(rng, origin, 4000);
    reference.insertPointCloud(cloud, origin, -1.0, false);
    parallel.insertPointCloud(cloud, origin, -1.0, false);
  }
  reference.tree().prune();
  parallel.tree().prune();
  const size_t pruned = parallel.tree().size();
  // Voxels inside pruned nodes are expanded by OctoMap's updateNode, as it would.
  const Points cloud = roomCloud(rng, origin + Eigen::Vector3d(0.5, 0.3, 0.0), 4000);
  reference.insertPointCloud(cloud, origin, -1.0, true);
  parallel.insertPointCloudParallel(cloud, origin, -1.0, 2);
  EXPECT_GT(parallel.tree().size(), pruned);
  expectSameLeaves(reference, parallel);
}

TEST(CloudInsertion, HugeBoxFallsBackToSortedKeys) {
  // End points kilometres apart: the box of keys would need > 2^30 bits.
  Points cloud(4, 3);
  cloud << 2500.0, 1.0, 2.0, -2500.0, -3.0, 40.0, 3.0, 2400.0, -30.0, -7.0, -2450.0, 1.0;
  OccupancyMap reference(0.1), parallel(0.1);
  const Eigen::Vector3d origin(0.0, 0.0, 0.0);
  reference.insertPointCloud(cloud, origin, -1.0, true);
  parallel.insertPointCloudParallel(cloud, origin, -1.0, 2);
  expectSameLeaves(reference, parallel);
  EXPECT_EQ(parallel.occupiedCenters().rows(), 4);
}

// The bitsets are the map's scratch, zeroed as they are read: clouds whose boxes grow, shrink,
// span several words per column (a tall box) or are too large to keep leave nothing behind.
TEST(CloudInsertion, ScratchCarriesNothingFromCloudToCloud) {
  std::mt19937 rng(13);
  OccupancyMap reference(0.1), parallel(0.1);
  const Eigen::Vector3d origin(0.41, 0.27, 1.03);
  Points tall = roomCloud(rng, origin, 3000);
  tall.col(2) *= 12.0;  // ~ 36 m of z: 5 words per column
  Points far(200, 3);   // 200 m x 200 m: more words than the scratch keeps
  std::uniform_real_distribution<double> u(-100.0, 100.0);
  for (int i = 0; i < far.rows(); ++i) far.row(i) << u(rng), u(rng), origin.z() + 0.05 * u(rng);
  for (const Points* cloud : {&tall, &far, &tall, &far}) {
    for (int c = 0; c < 2; ++c) {
      const Points room = roomCloud(rng, origin, 3000);
      reference.insertPointCloud(room, origin, -1.0, true);
      parallel.insertPointCloudParallel(room, origin, -1.0, 2);
    }
    reference.insertPointCloud(*cloud, origin, -1.0, true);
    parallel.insertPointCloudParallel(*cloud, origin, -1.0, 2);
    expectSameLeaves(reference, parallel);
  }
}

TEST(CloudInsertion, PointsBeyondMaxRangeOnlyFreeSpace) {
  Points cloud(2, 3);
  cloud << 9.05, 0.05, 0.05, 2.05, 0.05, 0.05;
  OccupancyMap reference(0.1), parallel(0.1);
  const Eigen::Vector3d origin(0.05, 0.05, 0.05);
  reference.insertPointCloud(cloud, origin, 4.0, true);
  parallel.insertPointCloudParallel(cloud, origin, 4.0, 2);
  expectSameLeaves(reference, parallel);
  EXPECT_EQ(parallel.occupiedCenters().rows(), 1);  // only the point within range
}

TEST(CloudInsertion, EmptyCloudChangesNothing) {
  OccupancyMap map(0.1);
  EXPECT_EQ(map.insertPointCloudParallel(Points(0, 3), Eigen::Vector3d::Zero(), 5.0, 2).dropped,
            0u);
  EXPECT_EQ(map.numLeafNodes(), 0u);
}

namespace {

// A wall at x = 6 seen from the origin, and (only in the first cloud) a solid block in front
// of it: the block's voxels clamp to occupied and prune into coarser nodes.
Points wallCloud(bool with_block) {
  std::vector<Eigen::Vector3d> pts;
  for (double y = -3.0; y <= 3.0; y += 0.05)
    for (double z = -1.0; z <= 2.0; z += 0.05) pts.emplace_back(6.03, y, z);
  if (with_block)
    for (double x = 3.2 + 0.025; x < 4.0; x += 0.05)
      for (double y = 0.0 + 0.025; y < 0.8; y += 0.05)
        for (double z = 0.0 + 0.025; z < 0.8; z += 0.05) pts.emplace_back(x, y, z);
  Points cloud(pts.size(), 3);
  for (size_t i = 0; i < pts.size(); ++i) cloud.row(i) = pts[i].transpose();
  return cloud;
}

}  // namespace

TEST(CloudInsertion, EraseEqualsTheEraserThenOctomapsInsertion) {
  const Eigen::Vector3d origin(0.05, 0.35, 0.45);
  for (const bool prune : {false, true}) {
    OccupancyMap reference(0.1), combined(0.1);
    for (int c = 0; c < 8; ++c) {  // the block is seen often enough to clamp
      reference.insertPointCloud(wallCloud(true), origin, 10.0, false);
      combined.insertPointCloud(wallCloud(true), origin, 10.0, false);
    }
    if (prune) {
      reference.tree().prune();
      combined.tree().prune();
    }
    // The block has left: the next cloud sees the wall through where it stood.
    const Points cloud = wallCloud(false);
    const size_t erased = ess::eraseAlongRays(reference, origin, cloud, 10.0, 1);
    reference.insertPointCloud(cloud, origin, 10.0, true);
    const ess::InsertStats stats = combined.insertPointCloudParallel(cloud, origin, 10.0, 2, true);
    EXPECT_EQ(stats.erased, erased);
    EXPECT_GT(erased, 100u);  // most of the block's 512 voxels lie behind other rays' paths
    expectSameLeaves(reference, combined);
  }
}

// A voxel exactly at the occupancy threshold is occupied (OctoMap's isNodeOccupied: >=), so
// the eraser sets it free, in the reference as in the insertion's own eraser.
TEST(CloudInsertion, EraseTakesAVoxelAtTheThresholdAsOccupied) {
  const Eigen::Vector3d origin(0.05, 0.35, 0.45);
  OccupancyMap reference(0.1), combined(0.1);
  for (OccupancyMap* map : {&reference, &combined}) {
    map->insertPointCloud(wallCloud(true), origin, 10.0, true);  // lazy: leaves, not pruned
    const float threshold = map->tree().getOccupancyThresLog();
    for (auto it = map->tree().begin_leafs(), end = map->tree().end_leafs(); it != end; ++it)
      if (it.getX() > 3.1 && it.getX() < 4.1 && it->getLogOdds() > 0) it->setLogOdds(threshold);
  }
  const Points cloud = wallCloud(false);
  const size_t erased = ess::eraseAlongRays(reference, origin, cloud, 10.0, 1);
  reference.insertPointCloud(cloud, origin, 10.0, true);
  const ess::InsertStats stats = combined.insertPointCloudParallel(cloud, origin, 10.0, 2, true);
  EXPECT_GT(erased, 100u);
  EXPECT_EQ(stats.erased, erased);
  expectSameLeaves(reference, combined);
}

// The saturation mask (saturated_free.hpp): voxels at the clamping minimum are skipped, and
// the map still equals OctoMap's at every step, also when clamped-free voxels turn occupied.
TEST(CloudInsertion, SaturatedFreeVoxelsAreSkippedExactly) {
  std::mt19937 rng(5);
  OccupancyMap reference(0.1), parallel(0.1);
  const Eigen::Vector3d origin(0.21, 0.13, 0.52);
  size_t skipped = 0;
  for (int c = 0; c < 10; ++c) {  // five misses clamp a voxel: later clouds skip most voxels
    const Points cloud = roomCloud(rng, origin, 3000);
    reference.insertPointCloud(cloud, origin, -1.0, true);
    skipped = parallel.insertPointCloudParallel(cloud, origin, -1.0, 2).skipped;
  }
  expectSameLeaves(reference, parallel);
  EXPECT_GT(parallel.saturatedBlocks(), 0u);
  EXPECT_GT(skipped, 10000u);
  // Points in the clamped air: those voxels are hit (out of the mask), then missed again.
  Points inside(200, 3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < inside.rows(); ++i)
    inside.row(i) =
        (origin + Eigen::Vector3d(1.5 * u(rng), 1.5 * u(rng), 0.3 * u(rng))).transpose();
  reference.insertPointCloud(inside, origin, -1.0, true);
  parallel.insertPointCloudParallel(inside, origin, -1.0, 2);
  expectSameLeaves(reference, parallel);
  for (int c = 0; c < 3; ++c) {
    const Points cloud = roomCloud(rng, origin, 3000);
    reference.insertPointCloud(cloud, origin, -1.0, true);
    parallel.insertPointCloudParallel(cloud, origin, -1.0, 2);
  }
  expectSameLeaves(reference, parallel);
}

// Writes the mask cannot follow drop it: a clamped-free voxel set occupied from outside is
// updated again by the next miss, as OctoMap would.
TEST(CloudInsertion, WritesFromOutsideDropTheSaturationMask) {
  std::mt19937 rng(9);
  OccupancyMap reference(0.1), parallel(0.1);
  const Eigen::Vector3d origin(0.21, 0.13, 0.52);
  for (int c = 0; c < 8; ++c) {
    const Points cloud = roomCloud(rng, origin, 4000);
    reference.insertPointCloud(cloud, origin, -1.0, true);
    parallel.insertPointCloudParallel(cloud, origin, -1.0, 2);
  }
  ASSERT_GT(parallel.saturatedBlocks(), 0u);
  Points air(3, 3);
  air << 1.05, 0.15, 0.55, -1.25, 0.45, 0.45, 0.55, -0.95, 0.65;
  reference.setOccupied(air);
  parallel.setOccupied(air);
  EXPECT_EQ(parallel.saturatedBlocks(), 0u);
  const Points cloud = roomCloud(rng, origin, 4000);
  reference.insertPointCloud(cloud, origin, -1.0, true);
  parallel.insertPointCloudParallel(cloud, origin, -1.0, 2);
  expectSameLeaves(reference, parallel);
  EXPECT_GT(parallel.saturatedBlocks(), 0u);
  (void)parallel.tree();  // write access from outside
  EXPECT_EQ(parallel.saturatedBlocks(), 0u);
}

namespace {

// A snapshot that followed the map's changes equals a fresh one, box and states.
void expectSameGrid(const ess::DenseGrid& followed, const OccupancyMap& map) {
  const ess::DenseGrid fresh = ess::DenseGrid::fromMap(map, 1, false);
  EXPECT_EQ(followed.minKey(), fresh.minKey());
  ASSERT_EQ(followed.dims(), fresh.dims());
  EXPECT_TRUE(followed.data() == fresh.data());
}

}  // namespace

// The changes an insertion reports (new voxels, free <-> occupied, erased) keep a DenseGrid
// equal to a fresh fromMap, from an empty map on, on new, existing and pruned voxels.
TEST(CloudInsertion, ChangesKeepASnapshotEqualToAFreshOne) {
  for (int threads : {1, 2}) {
    std::mt19937 rng(17);
    OccupancyMap map(0.1);
    ess::DenseGrid grid = ess::DenseGrid::fromMap(map);  // empty: no box yet
    std::vector<uint64_t> changes;
    Eigen::Vector3d origin(0.33, -0.21, 1.07);
    size_t changed = 0;
    for (int c = 0; c < 12; ++c) {
      Points cloud = roomCloud(rng, origin, 6000);
      if (c % 4 == 3) cloud.topRows(1500) = roomCloud(rng, origin, 1500) * 0.5;  // things move
      map.insertPointCloudParallel(cloud, origin, 5.0, threads, c % 3 == 2, &changes);
      grid.applyChanges(changes);
      EXPECT_FALSE(grid.hasClearance());
      expectSameGrid(grid, map);
      changed += changes.size();
      origin += Eigen::Vector3d(0.37, 0.11, 0.0);
    }
    EXPECT_GT(changed, 50000u);
    // A pruned tree: erased voxels inside pruned occupied nodes, free ones expanded.
    OccupancyMap walls(0.1);
    const Eigen::Vector3d eye(0.05, 0.35, 0.45);
    for (int c = 0; c < 8; ++c) walls.insertPointCloud(wallCloud(true), eye, 10.0, false);
    walls.tree().prune();
    ess::DenseGrid followed = ess::DenseGrid::fromMap(walls);
    const ess::InsertStats stats =
        walls.insertPointCloudParallel(wallCloud(false), eye, 10.0, threads, true, &changes);
    EXPECT_GT(stats.erased, 100u);
    size_t to_free = 0;
    for (const uint64_t ch : changes) to_free += (ch & ess::kChangedToOccupied) == 0;
    EXPECT_GE(to_free, stats.erased);  // every erased voxel, and the new free ones
    followed.applyChanges(changes);
    expectSameGrid(followed, walls);
  }
}
