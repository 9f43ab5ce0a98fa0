// The ray walker against OctoMap: its computeRayKeys walk (DenseGrid::computeRayKeys, the one
// markRay uses too) against OcTree::computeRayKeys key by key, and its castRay walk against
// OcTree::castRay, on random rays and on rays built to hit exact ties (voxel centres and
// corners, diagonal and lattice directions), at several resolutions. Then DenseGrid::castRay,
// clearance jumps included, against OcTree::castRay on a synthetic room (the real maps are in
// test_dense_grid.cpp, skipped without the data).
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/keys.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/ray_walker.hpp"

using ess::KeySpace;
using ess::RayWalker;

namespace {

const double kResolutions[] = {0.1, 0.05, 0.02, 0.25};

// Rays from random points, voxel centres and voxel corners, along random, axis-aligned,
// diagonal and small-lattice directions; about half of them meet exact ties.
struct RayMaker {
  std::mt19937 rng;
  double res;
  RayMaker(unsigned seed, double r) : rng(seed), res(r) {}

  float coord() {
    std::uniform_int_distribution<int> cell(-60, 60), kind(0, 2);
    std::uniform_real_distribution<double> u(-6.0, 6.0);
    switch (kind(rng)) {
      case 0:
        return float(u(rng));
      case 1:
        return float((cell(rng) + 0.5) * res);  // a centre
      default:
        return float(cell(rng) * res);  // a border
    }
  }
  octomap::point3d origin() { return octomap::point3d(coord(), coord(), coord()); }
  octomap::point3d direction() {
    std::uniform_int_distribution<int> kind(0, 3), small(-3, 3);
    std::normal_distribution<float> normal;
    octomap::point3d d;
    do {
      if (kind(rng) == 0)
        d = octomap::point3d(normal(rng), normal(rng), normal(rng));
      else
        d = octomap::point3d(float(small(rng)), float(small(rng)), float(small(rng)));
    } while (d.norm() == 0.0);
    return d;
  }
};

// The first n voxels after the origin's of castRay's walk, by the walker.
std::vector<octomap::OcTreeKey> castWalk(const KeySpace& keys, const octomap::point3d& origin,
                                         const octomap::point3d& direction, int n) {
  octomap::OcTreeKey key;
  if (!keys.coordToKeyChecked(origin, key)) return {};
  RayWalker w =
      RayWalker::start<ess::HalfVoxel::kDouble>(keys, origin, direction.normalized(), key);
  std::vector<octomap::OcTreeKey> out;
  for (int i = 0; i < n; ++i) {
    w.advance([&](auto d, double) { key[d] += w.step[d]; });
    out.push_back(key);
  }
  return out;
}

}  // namespace

TEST(RayWalker, ComputeRayKeysAsOcTree) {
  for (const double res : kResolutions) {
    const octomap::OcTree tree(res);
    const ess::DenseGrid grid(res, octomap::OcTreeKey(1, 1, 1), {0, 0, 0});  // geometry only
    RayMaker make(3, res);
    int mismatches = 0, keys_total = 0;
    for (int r = 0; r < 20000; ++r) {
      const octomap::point3d origin = make.origin();
      // Ends at another centre or border (ties at the end), or along a direction.
      const octomap::point3d end =
          r % 2 ? make.origin() : origin + make.direction().normalized() * float(r % 7 + 0.3);
      octomap::KeyRay a, b;
      const bool ok_a = tree.computeRayKeys(origin, end, a);
      const bool ok_b = grid.computeRayKeys(origin, end, b);
      bool same = ok_a == ok_b && a.size() == b.size();
      for (auto ia = a.begin(), ib = b.begin(); same && ia != a.end(); ++ia, ++ib)
        same = *ia == *ib;
      mismatches += !same;
      keys_total += int(a.size());
    }
    std::printf("[ %g ] rays 20000 keys %d mismatches %d\n", res, keys_total, mismatches);
    EXPECT_EQ(mismatches, 0) << "resolution " << res;
    EXPECT_GT(keys_total, 20000 * 10);
  }
}

// castRay with unknown space ignored stops at the first occupied voxel of its walk: with one
// voxel occupied, n steps along the walker's walk, OctoMap must stop exactly there.
TEST(RayWalker, CastRayWalkAsOcTree) {
  for (const double res : kResolutions) {
    RayMaker make(5, res);
    std::uniform_int_distribution<int> steps(1, 80);
    int mismatches = 0;
    for (int r = 0; r < 10000; ++r) {
      const octomap::point3d origin = make.origin(), dir = make.direction();
      const int n = steps(make.rng);
      const std::vector<octomap::OcTreeKey> walk = castWalk(KeySpace(res), origin, dir, n);
      ASSERT_EQ(int(walk.size()), n);
      octomap::OcTree tree(res);
      tree.updateNode(walk.back(), true);
      octomap::point3d end;
      const bool hit = tree.castRay(origin, dir, end, true, (n + 2) * res * 2.0);
      mismatches += !hit || tree.coordToKey(end) != walk.back();
    }
    std::printf("[ %g ] rays 10000 mismatches %d\n", res, mismatches);
    EXPECT_EQ(mismatches, 0) << "resolution " << res;
  }
}

// From a voxel centre along (1, 1, 0) every border is an exact tie of x and y: OctoMap steps
// the later axis (y) first.
TEST(RayWalker, TiesGoToTheLaterAxis) {
  const double res = 0.1;
  const KeySpace keys(res);
  const octomap::point3d origin(0.05f, 0.05f, 0.05f), dir(1.f, 1.f, 0.f);
  const std::vector<octomap::OcTreeKey> walk = castWalk(keys, origin, dir, 4);
  const int c = ess::kKeyCenter;
  EXPECT_EQ(walk[0], octomap::OcTreeKey(c, c + 1, c));
  EXPECT_EQ(walk[1], octomap::OcTreeKey(c + 1, c + 1, c));
  EXPECT_EQ(walk[2], octomap::OcTreeKey(c + 1, c + 2, c));
  EXPECT_EQ(walk[3], octomap::OcTreeKey(c + 2, c + 2, c));
  const octomap::OcTree tree(res);
  octomap::KeyRay ray;
  tree.computeRayKeys(origin, origin + dir * 0.3f, ray);
  ASSERT_GE(ray.size(), 3u);
  EXPECT_EQ(*(ray.begin() + 1), walk[0]);
  EXPECT_EQ(*(ray.begin() + 2), walk[1]);
}

// A 6 x 6 x 3 m room at 0.1 m: free inside, walls, floor and roof occupied, with occupied and
// unknown blocks scattered inside; wide free space, so the grid's castRay jumps.
TEST(RayWalker, DenseGridCastRayAsOcTreeInARoom) {
  const double res = 0.1;
  auto tree = std::make_unique<octomap::OcTree>(res);
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> at(-25, 25), at_z(-5, 15);
  struct Block {
    int x, y, z;
  };
  std::vector<Block> solid, unknown;
  for (int i = 0; i < 20; ++i) solid.push_back({at(rng), at(rng), at_z(rng)});
  for (int i = 0; i < 10; ++i) unknown.push_back({at(rng), at(rng), at_z(rng)});
  auto inBlock = [](const std::vector<Block>& blocks, int x, int y, int z) {
    for (const Block& b : blocks)
      if (x >= b.x && x < b.x + 3 && y >= b.y && y < b.y + 3 && z >= b.z && z < b.z + 3)
        return true;
    return false;
  };
  const int c = ess::kKeyCenter;
  for (int x = -30; x <= 30; ++x)
    for (int y = -30; y <= 30; ++y)
      for (int z = -10; z <= 20; ++z) {
        const bool shell = std::abs(x) == 30 || std::abs(y) == 30 || z == -10 || z == 20;
        if (!shell && inBlock(unknown, x, y, z)) continue;
        const bool occupied = shell || inBlock(solid, x, y, z);
        tree->updateNode(octomap::OcTreeKey(c + x, c + y, c + z), occupied, true);
      }
  tree->updateInnerOccupancy();
  const ess::OccupancyMap map(std::move(tree));
  const ess::DenseGrid grid = ess::DenseGrid::fromMap(map);
  std::uniform_real_distribution<float> inside(-2.9f, 2.9f), inside_z(-0.9f, 1.9f), out(-5.f, 5.f);
  std::normal_distribution<float> normal;
  int mismatches = 0, hits = 0;
  for (int r = 0; r < 20000; ++r) {
    // Every fourth ray from outside the room (ignoring unknown space: rays that enter the grid).
    const bool outside = r % 4 == 3, ignore_unknown = outside || r % 2 == 1;
    const octomap::point3d origin = outside
                                        ? octomap::point3d(out(rng), out(rng), out(rng))
                                        : octomap::point3d(inside(rng), inside(rng), inside_z(rng));
    const octomap::point3d dir(normal(rng), normal(rng), normal(rng));
    const double max_range = r % 3 == 0 ? -1.0 : 4.0;
    octomap::point3d end_tree, end_grid;
    const bool hit_tree = map.tree().castRay(origin, dir, end_tree, ignore_unknown, max_range);
    const bool hit_grid = grid.castRay(origin, dir, end_grid, ignore_unknown, max_range);
    hits += hit_tree;
    mismatches += hit_tree != hit_grid || (hit_tree && !(end_tree == end_grid));
  }
  std::printf("rays 20000 hits %d mismatches %d\n", hits, mismatches);
  EXPECT_GT(hits, 10000);
  EXPECT_EQ(mismatches, 0);
}
