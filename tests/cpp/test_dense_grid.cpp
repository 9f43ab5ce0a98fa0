// DenseGrid traversal against OctoMap's own castRay / computeRayKeys on real maps.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/keys.hpp"
#include "ess/occupancy_map.hpp"

using ess::DenseGrid;
using ess::OccupancyMap;

namespace {

// Smallest gap, over the traversal, between the two smallest tMax values relative to tDelta:
// a gap of (almost) zero means the ray passes a voxel edge or corner exactly, where the step
// order is a tie that float rounding may break either way.
double minTieGap(const octomap::point3d& origin, const octomap::point3d& dir, double res,
                 int steps) {
  const octomap::point3d d = dir.normalized();
  const ess::KeySpace keys(res);
  double t_max[3], t_delta[3];
  for (int i = 0; i < 3; ++i) {
    if (d(i) == 0.0f) {
      t_max[i] = t_delta[i] = 1e300;
      continue;
    }
    const double k = keys.coordToKeyUnchecked(origin(i)) - ess::kKeyCenter;
    const double border = (k + (d(i) > 0 ? 1.0 : 0.0)) * res;
    t_max[i] = (border - origin(i)) / d(i);
    t_delta[i] = res / std::fabs(d(i));
  }
  double gap = 1e300;
  for (int s = 0; s < steps; ++s) {
    int a = 0;
    for (int i = 1; i < 3; ++i)
      if (t_max[i] < t_max[a]) a = i;
    for (int i = 0; i < 3; ++i)
      if (i != a) gap = std::min(gap, std::fabs(t_max[i] - t_max[a]) / res);
    t_max[a] += t_delta[a];
  }
  return gap;
}

void compareOnMap(const std::string& name, int n_rays) {
  const std::string path = std::string(ESS_DATA_DIR) + "/real/octomap/" + name;
  if (!std::ifstream(path).good()) GTEST_SKIP() << "real data absent: " << path;
  const OccupancyMap map = OccupancyMap::read(path);
  const DenseGrid grid = DenseGrid::fromMap(map);
  const ess::Points free = map.freeCenters();
  ASSERT_GT(free.rows(), 1000);
  const double res = map.resolution();
  std::mt19937 rng(42);
  std::uniform_int_distribution<Eigen::Index> pick(0, free.rows() - 1);
  std::normal_distribution<float> normal;
  std::uniform_real_distribution<float> jitter(-0.5f * float(res), 0.5f * float(res));
  int mismatches = 0, ties = 0, hits = 0, ray_key_mismatches = 0;
  // Every fourth ray starts outside the map's box (up to 3 m out), to cover rays entering it.
  const auto [lo, hi] = map.bounds();
  std::uniform_real_distribution<float> ux(float(lo.x()) - 3, float(hi.x()) + 3),
      uy(float(lo.y()) - 3, float(hi.y()) + 3), uz(float(lo.z()) - 3, float(hi.z()) + 3);
  for (int r = 0; r < n_rays; ++r) {
    const auto c = free.row(pick(rng));
    const octomap::point3d origin =
        r % 4 == 3 ? octomap::point3d(ux(rng), uy(rng), uz(rng))
                   : octomap::point3d(float(c(0)) + jitter(rng), float(c(1)) + jitter(rng),
                                      float(c(2)) + jitter(rng));
    const octomap::point3d dir(normal(rng), normal(rng), normal(rng));
    const bool ignore_unknown = (r % 2) == 1;
    octomap::point3d end_tree, end_grid;
    const bool hit_tree = map.tree().castRay(origin, dir, end_tree, ignore_unknown, 20.0);
    const bool hit_grid = grid.castRay(origin, dir, end_grid, ignore_unknown, 20.0);
    hits += hit_tree;
    const bool same = hit_tree == hit_grid && (!hit_tree || (end_tree - end_grid).norm() < 1e-6);
    if (!same) {
      ++mismatches;
      if (minTieGap(origin, dir, res, 2000) < 1e-9) ++ties;
    }
    // computeRayKeys over a segment of the same ray.
    const octomap::point3d seg_end = origin + dir.normalized() * 7.3f;
    octomap::KeyRay a, b;
    map.tree().computeRayKeys(origin, seg_end, a);
    grid.computeRayKeys(origin, seg_end, b);
    bool keys_same = a.size() == b.size();
    for (auto ia = a.begin(), ib = b.begin(); keys_same && ia != a.end(); ++ia, ++ib)
      keys_same = *ia == *ib;
    ray_key_mismatches += !keys_same;
  }
  std::printf("[ %s ] rays %d hits %d mismatches %d (corner ties %d) ray-key mismatches %d\n",
              name.c_str(), n_rays, hits, mismatches, ties, ray_key_mismatches);
  EXPECT_GT(hits, n_rays / 10);
  EXPECT_EQ(mismatches - ties, 0);
  EXPECT_LT(ties, n_rays / 1000);
  EXPECT_EQ(ray_key_mismatches, 0);
}

}  // namespace

TEST(DenseGrid, SameHitsAsCastRayOnGeb079) { compareOnMap("geb079.bt", 20000); }
TEST(DenseGrid, SameHitsAsCastRayOnFr078) { compareOnMap("fr_078_tidyup.bt", 20000); }

TEST(DenseGrid, SnapshotCountsMatchTheMap) {
  OccupancyMap map(0.1);
  ess::Points cloud(3, 3);
  cloud << 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0;
  map.insertPointCloud(cloud, Eigen::Vector3d::Zero());
  const DenseGrid grid = DenseGrid::fromMap(map, 2);
  EXPECT_EQ(grid.count(ess::kOccupied), size_t(map.occupiedCenters().rows()));
  EXPECT_EQ(grid.count(ess::kFree), size_t(map.freeCenters().rows()));
  for (int d = 0; d < 3; ++d) EXPECT_EQ(grid.dims()[d], 11 + 4);  // -0.05..1.05 plus padding
}

// The snapshot's box is the leaves' box found by OctoMap's own leaf iterator (plus padding),
// and its occupied centres are the map's, as float32 coordinates, in another order.
void compareBoxAndCentres(const std::string& name) {
  const std::string path = std::string(ESS_DATA_DIR) + "/real/octomap/" + name;
  if (!std::ifstream(path).good()) GTEST_SKIP() << "real data absent: " << path;
  const OccupancyMap map = OccupancyMap::read(path);
  const octomap::OcTree& tree = map.tree();
  int lo[3] = {65535, 65535, 65535}, hi[3] = {-1, -1, -1};
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const int span = 1 << (tree.getTreeDepth() - it.getDepth());
    for (int d = 0; d < 3; ++d) {
      const int first = int(it.getKey()[d]) & ~(span - 1);
      lo[d] = std::min(lo[d], first), hi[d] = std::max(hi[d], first + span - 1);
    }
  }
  const DenseGrid grid = DenseGrid::fromMap(map, 1);
  for (int d = 0; d < 3; ++d) {
    EXPECT_EQ(int(grid.minKey()[d]), lo[d] - 1);
    EXPECT_EQ(grid.dims()[d], hi[d] - lo[d] + 3);
  }
  auto sorted = [](const ess::Points& p) {
    std::vector<std::array<float, 3>> rows(p.rows());
    for (Eigen::Index i = 0; i < p.rows(); ++i)
      rows[i] = {float(p(i, 0)), float(p(i, 1)), float(p(i, 2))};
    std::sort(rows.begin(), rows.end());
    return rows;
  };
  const ess::Points from_grid = grid.centers(ess::kOccupied);
  ASSERT_GT(from_grid.rows(), 1000);
  for (Eigen::Index i = 0; i < from_grid.rows(); ++i)  // float32 values, held as double
    for (int d = 0; d < 3; ++d) ASSERT_EQ(double(float(from_grid(i, d))), from_grid(i, d));
  EXPECT_EQ(sorted(from_grid), sorted(map.occupiedCenters()));
}

TEST(DenseGrid, BoxAndOccupiedCentresAsTheMapsOnGeb079) { compareBoxAndCentres("geb079.bt"); }
TEST(DenseGrid, BoxAndOccupiedCentresAsTheMapsOnFr078) { compareBoxAndCentres("fr_078_tidyup.bt"); }

TEST(DenseGrid, RayThroughUnknownStopsUnlessIgnored) {
  OccupancyMap map(0.1);
  ess::Points wall(1, 3);
  wall << 2.05, 0.05, 0.05;
  map.setOccupied(wall);
  ess::Points start(1, 3);
  start << 0.05, 0.05, 0.05;
  map.setFree(start);
  const DenseGrid grid = DenseGrid::fromMap(map);
  octomap::point3d end;
  const octomap::point3d origin(0.05f, 0.05f, 0.05f), dir(1, 0, 0);
  EXPECT_FALSE(grid.castRay(origin, dir, end, false, -1));
  ASSERT_TRUE(grid.castRay(origin, dir, end, true, -1));
  EXPECT_NEAR(end.x(), 2.05, 1e-6);
  EXPECT_FALSE(grid.castRay(origin, dir, end, true, 1.5));  // the wall is beyond max range
  EXPECT_FALSE(grid.castRay(origin, octomap::point3d(-1, 0, 0), end, true, -1));  // leaves the grid
}
