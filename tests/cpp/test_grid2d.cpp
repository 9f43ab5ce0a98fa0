// Grid2D on small hand-checked grids: projection, inflation, reachability, Dijkstra, rays.
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <set>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/grid2d.hpp"
#include "ess/occupancy_map.hpp"

using ess::Cells;
using ess::Grid2D;

namespace {

constexpr uint8_t F = Grid2D::kFreeCell, O = Grid2D::kOccupiedCell, U = Grid2D::kUnknownCell;

// rows[y][x], so the literal reads as the grid seen with y growing downwards.
Grid2D makeGrid(const std::vector<std::vector<uint8_t>>& rows, double res = 1.0) {
  Grid2D g(int(rows[0].size()), int(rows.size()), res, 0.0, 0.0);
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) g.set(x, y, rows[y][x]);
  return g;
}

std::vector<std::vector<uint8_t>> rowsOf(const Grid2D& g) {
  std::vector<std::vector<uint8_t>> rows(g.height(), std::vector<uint8_t>(g.width()));
  for (int y = 0; y < g.height(); ++y)
    for (int x = 0; x < g.width(); ++x) rows[y][x] = g.at(x, y);
  return rows;
}

std::vector<std::pair<int, int>> pairsOf(const Cells& c) {
  std::vector<std::pair<int, int>> out;
  for (int i = 0; i < c.rows(); ++i) out.emplace_back(c(i, 0), c(i, 1));
  return out;
}

using Pairs = std::vector<std::pair<int, int>>;

}  // namespace

TEST(Grid2D, ProjectionPrunedNodeAndBandBounds) {
  octomap::OcTree tree(0.1);
  // A free 4x4x4 block at the origin: aligned on 4 keys, so it prunes to one depth-14 leaf
  // whose lowest layer (z 0-0.1) lies below the band.
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k)
        tree.updateNode(0.05 + 0.1 * i, 0.05 + 0.1 * j, 0.05 + 0.1 * k, false);
  tree.updateNode(0.15, 0.15, 0.45, true);   // occupied above the free block: wins
  tree.updateNode(0.55, 0.05, 0.95, true);   // centre 0.95 > 0.9: outside the band
  tree.updateNode(0.55, 0.05, 0.85, false);  // centre 0.85: top layer inside
  tree.updateNode(0.65, 0.05, 0.05, true);   // below the band: only widens the footprint
  tree.updateNode(0.75, 0.35, 0.85, true);   // top layer, occupied
  tree.updateNode(0.75, 0.15, 0.15, false);  // bottom layer (centre 0.15), free
  tree.prune();
  bool pruned = false;
  for (auto it = tree.begin_leafs(); it != tree.end_leafs(); ++it) pruned |= it.getDepth() < 16;
  ASSERT_TRUE(pruned);

  const Grid2D g = Grid2D::fromOcTree(tree, 0.1, 0.9);
  EXPECT_EQ(g.width(), 8);
  EXPECT_EQ(g.height(), 4);
  EXPECT_DOUBLE_EQ(g.originX(), 0.0);
  EXPECT_DOUBLE_EQ(g.originY(), 0.0);
  EXPECT_DOUBLE_EQ(g.resolution(), 0.1);
  const std::vector<std::vector<uint8_t>> expected = {
      {F, F, F, F, U, F, U, U},
      {F, O, F, F, U, U, U, F},
      {F, F, F, F, U, U, U, U},
      {F, F, F, F, U, U, U, O},
  };
  EXPECT_EQ(rowsOf(g), expected);
  // A band holding only the block's lowest layer still sees the pruned node.
  EXPECT_EQ(Grid2D::fromOcTree(tree, 0.0, 0.06).count(F), 16u);
}

TEST(Grid2D, ProjectionNegativeOriginAndWorldCells) {
  octomap::OcTree tree(0.2);
  tree.updateNode(-0.5, -0.1, 0.5, true);  // key floor(-2.5) = -3 -> x from -0.6
  tree.updateNode(0.3, 0.1, 0.5, false);
  const Grid2D g = Grid2D::fromOcTree(tree, 0.1, 0.9);
  EXPECT_EQ(g.width(), 5);
  EXPECT_EQ(g.height(), 2);
  EXPECT_NEAR(g.originX(), -0.6, 1e-12);
  EXPECT_NEAR(g.originY(), -0.2, 1e-12);
  EXPECT_EQ(g.worldToCell(-0.5, -0.1), Eigen::Vector2i(0, 0));
  EXPECT_EQ(g.at(0, 0), O);
  EXPECT_EQ(g.worldToCell(0.3, 0.1), Eigen::Vector2i(4, 1));
  EXPECT_EQ(g.at(4, 1), F);
  EXPECT_TRUE(g.cellToWorld(4, 1).isApprox(Eigen::Vector2d(0.3, 0.1)));
  EXPECT_EQ(Grid2D::fromOcTree(octomap::OcTree(0.1)).size(), 0u);
}

TEST(Grid2D, InflationDiskExact) {
  Grid2D g(7, 7, 0.5, 0.0, 0.0, F);
  g.set(3, 3, O);
  g.set(6, 0, O);
  g.set(0, 6, U);
  const Grid2D a = g.inflated(1.0);  // 2 cells: 13-cell disk, clipped at the corner
  const std::vector<std::vector<uint8_t>> expected = {
      {F, F, F, F, O, O, O}, {F, F, F, O, F, O, O}, {F, F, O, O, O, F, O}, {F, O, O, O, O, O, F},
      {F, F, O, O, O, F, F}, {F, F, F, O, F, F, F}, {U, F, F, F, F, F, F},
  };
  EXPECT_EQ(rowsOf(a), expected);
  auto with_unknown = expected;
  for (auto [x, y] : Pairs{{0, 6}, {1, 6}, {2, 6}, {0, 5}, {1, 5}, {0, 4}}) with_unknown[y][x] = O;
  EXPECT_EQ(rowsOf(g.inflated(1.0, true)), with_unknown);
  EXPECT_EQ(rowsOf(g.inflated(0.0)), rowsOf(g));
}

TEST(Grid2D, ReachabilityWallAndDiagonals) {
  Grid2D g(7, 5, 1.0, 0.0, 0.0, F);
  for (int y = 0; y < 5; ++y) g.set(3, y, O);
  std::vector<uint8_t> m = g.reachable(0, 0);
  EXPECT_EQ(std::count(m.begin(), m.end(), 1), 15);
  EXPECT_EQ(m[g.index(2, 4)], 1);
  EXPECT_EQ(m[g.index(4, 0)], 0);
  g.set(3, 2, F);
  m = g.reachable(0, 0);
  EXPECT_EQ(std::count(m.begin(), m.end(), 1), 31);
  // 8-connected: a diagonal between two occupied cells connects.
  const Grid2D d = makeGrid({{F, O, F}, {O, F, F}});
  m = d.reachable(0, 0);
  EXPECT_EQ(std::count(m.begin(), m.end(), 1), 4);
  m = g.reachable(3, 0);  // an occupied start reaches nothing
  EXPECT_EQ(std::count(m.begin(), m.end(), 1), 0);
}

TEST(Grid2D, DijkstraExactDistancesAndPath) {
  Grid2D open(8, 4, 1.0, 0.0, 0.0, F);
  const std::vector<double> d = open.distancesFrom(0, 0);
  EXPECT_NEAR(d[open.index(5, 2)], 3 + 2 * std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(d[open.index(7, 3)], 4 + 3 * std::sqrt(2.0), 1e-12);

  Grid2D g(5, 5, 1.0, 0.0, 0.0, F);  // wall at x = 2, gap at y = 4
  for (int y = 0; y < 4; ++y) g.set(2, y, O);
  g.set(4, 4, O);
  g.set(3, 4, O);
  g.set(4, 3, O);
  Grid2D closed = g;
  closed.set(2, 4, O);
  EXPECT_TRUE(std::isinf(closed.distancesFrom(0, 0)[g.index(4, 0)]));
  EXPECT_EQ(closed.shortestPath(0, 0, 4, 0).rows(), 0);

  const double want = 4 + 4 * std::sqrt(2.0);
  EXPECT_NEAR(g.distancesFrom(0, 0)[g.index(4, 0)], want, 1e-12);
  const Cells path = g.shortestPath(0, 0, 4, 0);
  ASSERT_GE(path.rows(), 2);
  EXPECT_EQ(pairsOf(path).front(), std::make_pair(0, 0));
  EXPECT_EQ(pairsOf(path).back(), std::make_pair(4, 0));
  double length = 0;
  for (int i = 0; i < path.rows(); ++i) {
    EXPECT_TRUE(g.isFree(path(i, 0), path(i, 1)));
    if (i == 0) continue;
    const int dx = std::abs(path(i, 0) - path(i - 1, 0));
    const int dy = std::abs(path(i, 1) - path(i - 1, 1));
    ASSERT_TRUE(dx <= 1 && dy <= 1 && dx + dy > 0);
    length += dx + dy == 2 ? std::sqrt(2.0) : 1.0;
  }
  EXPECT_NEAR(length, want, 1e-12);
  const Pairs cells_on_path = pairsOf(path);
  EXPECT_TRUE(std::count(cells_on_path.begin(), cells_on_path.end(), std::make_pair(2, 4)));
  EXPECT_TRUE(std::isinf(g.distancesFrom(2, 0)[g.index(0, 0)]));  // occupied source

  Cells cells(4, 2);
  cells << 0, 0, 4, 0, 1, 3, 2, 0;  // the last one is occupied
  const Eigen::MatrixXd m = g.pairwiseDistances(cells);
  EXPECT_NEAR(m(0, 1), want, 1e-12);
  EXPECT_EQ(m(0, 1), m(1, 0));
  EXPECT_NEAR(m(0, 2), g.distancesFrom(0, 0)[g.index(1, 3)], 1e-12);
  EXPECT_NEAR(m(1, 2), g.distancesFrom(4, 0)[g.index(1, 3)], 1e-12);
  EXPECT_TRUE(std::isinf(m(3, 0)) && std::isinf(m(0, 3)));
  for (int i = 0; i < 4; ++i) EXPECT_EQ(m(i, i), 0.0);
}

TEST(Geometry, BresenhamAllOctants) {
  const Pairs base = {{0, 0}, {1, 0}, {2, 1}, {3, 1}, {4, 2}, {5, 2}};
  for (int sx : {1, -1}) {
    for (int sy : {1, -1}) {
      Pairs flat, steep;
      for (auto [x, y] : base) {
        flat.emplace_back(sx * x, sy * y);
        steep.emplace_back(sx * y, sy * x);
      }
      EXPECT_EQ(pairsOf(ess::bresenhamLine(0, 0, 5 * sx, 2 * sy)), flat);
      EXPECT_EQ(pairsOf(ess::bresenhamLine(0, 0, 2 * sx, 5 * sy)), steep);
    }
  }
  EXPECT_EQ(pairsOf(ess::bresenhamLine(0, 0, 4, 2)),
            (Pairs{{0, 0}, {1, 1}, {2, 1}, {3, 2}, {4, 2}}));  // a tie at the middle
  EXPECT_EQ(pairsOf(ess::bresenhamLine(3, 4, 3, 4)), (Pairs{{3, 4}}));
  EXPECT_EQ(pairsOf(ess::bresenhamLine(2, 1, 2, -2)), (Pairs{{2, 1}, {2, 0}, {2, -1}, {2, -2}}));
  EXPECT_EQ(pairsOf(ess::bresenhamLine(1, 1, 4, 4)), (Pairs{{1, 1}, {2, 2}, {3, 3}, {4, 4}}));
}

TEST(Geometry, CirclePoints) {
  EXPECT_EQ(pairsOf(ess::circlePointsAngle(2, 45)),
            (Pairs{{-2, 0}, {-2, -2}, {0, -2}, {1, -2}, {2, 0}, {1, 1}, {0, 2}, {-2, 1}}));
  EXPECT_EQ(pairsOf(ess::circlePointsAngle(1, 90)), (Pairs{{-1, 0}, {0, -1}, {1, 0}, {0, 1}}));
  // floor() of a unit circle at 1°: the quadrant interiors fall on 3 cells, (0,0) included.
  EXPECT_EQ(ess::circlePointsAngle(1, 1).rows(), 6);
  EXPECT_LE(ess::circlePointsAngle(50, 0.5).rows(), 720);
  EXPECT_THROW(ess::circlePointsAngle(5, 0), std::invalid_argument);

  EXPECT_EQ(ess::circlePointsBresenham(2).rows(), 12);
  EXPECT_EQ(ess::circlePointsBresenham(5).rows(), 28);
  EXPECT_EQ(pairsOf(ess::circlePointsBresenham(1)), (Pairs{{-1, 0}, {0, -1}, {1, 0}, {0, 1}}));
  for (int r : {3, 10, 37}) {
    const auto pts = pairsOf(ess::circlePointsBresenham(r));
    const std::set<std::pair<int, int>> set(pts.begin(), pts.end());
    EXPECT_EQ(set.size(), pts.size());
    for (auto [x, y] : pts) {
      for (auto m : Pairs{{-x, y}, {x, -y}, {y, x}, {-y, -x}}) EXPECT_TRUE(set.count(m));
      EXPECT_LT(std::abs(std::hypot(x, y) - r), 0.5);
    }
  }
}

TEST(Geometry, RayOffsets) {
  Cells ends(2, 2);
  ends << 2, 0, 0, -3;
  const ess::RayOffsets rays = ess::rayOffsets(ends);
  EXPECT_EQ(rays.numRays(), 2u);
  EXPECT_EQ(rays.starts, (std::vector<int64_t>{0, 3, 7}));
  EXPECT_EQ(pairsOf(rays.offsets),
            (Pairs{{0, 0}, {1, 0}, {2, 0}, {0, 0}, {0, -1}, {0, -2}, {0, -3}}));
}

TEST(Grid2D, VisitedCellsMinRangeExact) {
  Grid2D g(7, 1, 0.1, 0.0, 0.0, F);
  g.set(5, 0, O);
  const ess::RayOffsets rays = ess::rayOffsets(ess::circlePointsAngle(3, 90));
  using V = std::vector<int64_t>;
  EXPECT_EQ(g.visitedCells(2, 0, rays, 0.0), (V{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(g.visitedCells(2, 0, rays, 0.3), (V{0, 1, 2, 3, 4, 5}));  // at, not closer
  EXPECT_EQ(g.visitedCells(2, 0, rays, 0.35), (V{0, 1, 2}));          // that ray is dropped
  // Near cells on rays whose obstacle is beyond the minimum range are kept.
  EXPECT_EQ(g.visitedCells(2, 0, rays, 0.25), (V{0, 1, 2, 3, 4, 5}));
  // A ray that ends before the obstacle keeps all its cells.
  EXPECT_EQ(g.visitedCells(1, 0, rays, 10.0), (V{0, 1, 2, 3, 4}));
}

TEST(Grid2D, VisitedCellsBehindWall) {
  Grid2D g(11, 11, 0.1, 0.0, 0.0, F);
  for (int y = 0; y < 11; ++y) g.set(7, y, O);
  const ess::RayOffsets rays = ess::rayOffsets(ess::circlePointsAngle(8, 1));
  const std::vector<int64_t> cells = g.visitedCells(5, 5, rays, 0.0);
  EXPECT_TRUE(std::is_sorted(cells.begin(), cells.end()));
  EXPECT_EQ(std::adjacent_find(cells.begin(), cells.end()), cells.end());
  std::set<int64_t> set(cells.begin(), cells.end());
  for (int64_t c : cells) EXPECT_LE(c % 11, 7);
  for (auto [x, y] : Pairs{{5, 5}, {6, 5}, {7, 5}, {0, 5}, {5, 0}, {7, 3}})
    EXPECT_TRUE(set.count(g.index(x, y))) << x << "," << y;

  g.set(6, 5, O);  // 0.1 m from the SP
  const std::vector<int64_t> near = g.visitedCells(5, 5, rays, 0.15);
  EXPECT_FALSE(std::count(near.begin(), near.end(), g.index(6, 5)));
  EXPECT_TRUE(std::count(near.begin(), near.end(), g.index(5, 5)));
  const std::vector<int64_t> seen = g.visitedCells(5, 5, rays, 0.05);
  EXPECT_TRUE(std::count(seen.begin(), seen.end(), g.index(6, 5)));

  Cells pos(2, 2);
  pos << 5, 5, 2, 8;
  const auto batch = g.visitedCellsBatch(pos, rays, 0.15);
  EXPECT_EQ(batch[0], near);
  EXPECT_EQ(batch[1], g.visitedCells(2, 8, rays, 0.15));
  EXPECT_TRUE(g.visitedCells(-1, 0, rays, 0.0).empty());
}

// The projection of a DenseGrid snapshot equals the tree's: cells, origin and size, for
// pruned nodes, bands that cut leaves, bands outside the map, any padding, an empty map.
TEST(Grid2D, ProjectionOfADenseSnapshotEqualsTheTrees) {
  auto tree = std::make_unique<octomap::OcTree>(0.1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.3, 2.1), uz(-0.4, 1.7);
  for (int i = 0; i < 4000; ++i) tree->updateNode(u(rng), u(rng), uz(rng), i % 3 == 0);
  for (int i = 0; i < 4; ++i)  // an aligned free block that prunes
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k)
        for (int r = 0; r < 3; ++r)
          tree->updateNode(-3.15 + 0.1 * i, 0.05 + 0.1 * j, 0.05 + 0.1 * k, false);
  tree->prune();
  const ess::OccupancyMap map(std::move(tree));
  for (const int padding : {0, 1, 3}) {
    const ess::DenseGrid dense = ess::DenseGrid::fromMap(map, padding, false);
    for (const auto& [lo, hi] : std::vector<std::pair<double, double>>{
             {0.1, 0.9}, {0.0, 0.06}, {0.33, 0.41}, {-0.4, 1.7}, {5.0, 6.0}}) {
      const Grid2D a = Grid2D::fromOcTree(map.tree(), lo, hi);
      const Grid2D b = Grid2D::fromDenseGrid(dense, lo, hi);
      ASSERT_EQ(a.width(), b.width());
      ASSERT_EQ(a.height(), b.height());
      EXPECT_DOUBLE_EQ(a.originX(), b.originX());
      EXPECT_DOUBLE_EQ(a.originY(), b.originY());
      EXPECT_EQ(rowsOf(a), rowsOf(b)) << "band " << lo << ".." << hi << " padding " << padding;
    }
  }
  const ess::OccupancyMap empty(0.1);
  EXPECT_EQ(Grid2D::fromDenseGrid(ess::DenseGrid::fromMap(empty), 0.1, 0.9).size(), 0u);
}
