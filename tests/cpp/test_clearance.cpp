// Chessboard clearance against brute force, and the traversal staying right when it is stale.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <random>

#include "ess/clearance.hpp"
#include "ess/dense_grid.hpp"

namespace {

int bruteForce(const std::vector<int8_t>& s, const std::array<int, 3>& n, int x, int y, int z,
               bool unknown_blocks, bool outside_blocks) {
  int best = 255;
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        const int8_t v = s[i + n[0] * (j + n[1] * k)];
        if (v == ess::kOccupied || (unknown_blocks && v == ess::kUnknown))
          best = std::min(best, std::max({std::abs(i - x), std::abs(j - y), std::abs(k - z)}));
      }
  if (outside_blocks)  // the nearest voxel just outside the grid
    best = std::min({best, x + 1, y + 1, z + 1, n[0] - x, n[1] - y, n[2] - z});
  return best;
}

}  // namespace

TEST(Clearance, EqualsBruteForceChessboardDistance) {
  const std::array<int, 3> n{19, 14, 11};
  std::mt19937 rng(5);
  std::discrete_distribution<int> pick({2, 95, 3});  // unknown, free, occupied
  std::vector<int8_t> states(n[0] * n[1] * n[2]);
  for (auto& v : states) v = int8_t(pick(rng) - 1);
  for (const bool unknown_blocks : {false, true})
    for (const bool outside_blocks : {false, true}) {
      const auto c = ess::chessboardClearance(states, n, unknown_blocks, outside_blocks);
      for (int z = 0; z < n[2]; ++z)
        for (int y = 0; y < n[1]; ++y)
          for (int x = 0; x < n[0]; ++x)
            ASSERT_EQ(c[x + n[0] * (y + n[1] * z)],
                      bruteForce(states, n, x, y, z, unknown_blocks, outside_blocks))
                << x << "," << y << "," << z << " unknown_blocks " << unknown_blocks;
    }
}

TEST(Clearance, StaleFieldAfterSetIsNotTrusted) {
  // A free corridor along x with a far wall; then a new obstacle right in front of the origin.
  ess::DenseGrid grid(0.1, octomap::OcTreeKey(32760, 32760, 32760), {80, 9, 9});
  for (int x = 0; x < 80; ++x)
    for (int y = 0; y < 9; ++y)
      for (int z = 0; z < 9; ++z)
        grid.set(octomap::OcTreeKey(32760 + x, 32760 + y, 32760 + z), x == 79 ? 1 : 0);
  grid.refreshClearance();
  const octomap::point3d origin(-0.75f, -0.35f, -0.35f), dir(1, 0.01f, 0.02f);
  octomap::point3d end;
  ASSERT_TRUE(grid.castRay(origin, dir, end, false));
  EXPECT_NEAR(end.x(), (79 - 8 + 0.5) * 0.1, 1e-5);
  grid.set(octomap::OcTreeKey(32790, 32764, 32764), 1);  // stale clearance from here on
  ASSERT_TRUE(grid.castRay(origin, octomap::point3d(1, 0, 0), end, false));
  EXPECT_NEAR(end.x(), (30 - 8 + 0.5) * 0.1, 1e-5);
  grid.refreshClearance();
  ASSERT_TRUE(grid.castRay(origin, octomap::point3d(1, 0, 0), end, false));
  EXPECT_NEAR(end.x(), (30 - 8 + 0.5) * 0.1, 1e-5);
}
