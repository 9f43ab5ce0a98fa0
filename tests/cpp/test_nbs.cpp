// NBS core on hand-made scenes: gain of candidates, approximated static scan, eraser.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/nbs.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/visibility.hpp"

namespace {

ess::Points rows(const std::vector<Eigen::Vector3d>& v) {
  ess::Points p(v.size(), 3);
  for (size_t i = 0; i < v.size(); ++i) p.row(i) = v[i];
  return p;
}

ess::Points one(double x, double y, double z) { return rows({{x, y, z}}); }

// Centre of voxel (i, j, k) at 0.1 m.
Eigen::Vector3d vox(int i, int j, int k) {
  return {0.1 * i + 0.05, 0.1 * j + 0.05, 0.1 * k + 0.05};
}

int8_t stateAt(const ess::OccupancyMap& m, double x, double y, double z) {
  return m.states(one(x, y, z))[0];
}

// A free room x, y in [0, 4), z in [0, 2.5) at 0.1 m, closed by occupied walls, floor and
// ceiling, except a doorway in the wall x = 4.05 (y in [1.5, 2.5), z in [0, 2)) left unknown.
struct Room {
  ess::OccupancyMap map{0.1};
  std::vector<Eigen::Vector3d> door;
  explicit Room(bool door_open = true) {
    std::vector<Eigen::Vector3d> air, walls;
    for (int i = -1; i <= 40; ++i)
      for (int j = -1; j <= 40; ++j)
        for (int k = -1; k <= 25; ++k) {
          const Eigen::Vector3d c = vox(i, j, k);
          const bool inside = i >= 0 && i < 40 && j >= 0 && j < 40 && k >= 0 && k < 25;
          if (inside) {
            air.push_back(c);
          } else if (door_open && i == 40 && j >= 15 && j < 25 && k >= 0 && k < 20) {
            door.push_back(c);
          } else {
            walls.push_back(c);
          }
        }
    map.setFree(rows(air));
    map.setOccupied(rows(walls));
  }
};

const ess::Points& dirs() {
  static const ess::Points d = ess::sphereDirections(0.5, 0.5, 180.0);
  return d;
}

int64_t gainAt(const ess::DenseGrid& g, double x, double y, double z, double min_range,
               double max_range, double z_min, double z_max) {
  return ess::gains(g, one(x, y, z), dirs(), min_range, max_range, z_min, z_max)[0];
}

}  // namespace

TEST(NbsGain, CountsTheDoorwayVoxelsInTheBand) {
  Room room;
  const ess::DenseGrid g = ess::DenseGrid::fromMap(room.map);
  EXPECT_EQ(gainAt(g, 1.02, 2.03, 1.01, 0.6, 60.0, -10.0, 10.0), 200);  // 10 x 20 doorway
  EXPECT_EQ(gainAt(g, 1.02, 2.03, 1.01, 0.6, 60.0, 0.5, 1.5), 100);     // rows 0.55 .. 1.45
  EXPECT_EQ(gainAt(g, 1.02, 2.03, 1.01, 0.6, 60.0, 2.1, 5.0), 0);       // band above the door
  EXPECT_EQ(gainAt(g, 1.02, 2.03, 1.01, 0.6, 2.5, -10.0, 10.0), 0);     // door beyond max range
}

TEST(NbsGain, ARegionCountsOnlyTheVoxelsOverItsSetCells) {
  // The doorway (x = 4.0..4.1 m, y = 1.5..2.5 m) under a mask split at y = 2.0 m; the mask
  // covers only x < 2 m, so the door's column beyond it takes the mask's edge cells.
  Room room;
  const ess::DenseGrid g = ess::DenseGrid::fromMap(room.map);
  std::vector<uint8_t> south(20 * 40, 0), north(20 * 40, 0);  // 20 x 40 cells of 0.1 m
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 20; ++x) (y < 20 ? south : north)[y * 20 + x] = 1;
  ess::PlaneMask mask;
  mask.width = 20, mask.height = 40, mask.resolution = 0.1;
  const auto gain = [&](const std::vector<uint8_t>& cells) {
    mask.cells = cells.data();
    return ess::gains(g, one(1.02, 2.03, 1.01), dirs(), 0.6, 60.0, -10.0, 10.0, 0, &mask)[0];
  };
  EXPECT_EQ(gain(south), 100);  // door rows j = 15..19
  EXPECT_EQ(gain(north), 100);  // j = 20..24
  std::vector<uint8_t> none(20 * 40, 0);
  EXPECT_EQ(gain(none), 0);
  mask.resolution = 0;
  EXPECT_THROW(gain(south), std::invalid_argument);
}

TEST(NbsGain, MinimumRangeDropsNearVoxelsAndTheirRaysStop) {
  Room room;
  const ess::DenseGrid g = ess::DenseGrid::fromMap(room.map);
  const Eigen::Vector3d c(1.02, 2.03, 1.01);
  int64_t expected = 0;  // door voxels are the first unknown of their rays, near or not
  for (const auto& d : room.door) expected += (d - c).norm() >= 3.2;
  ASSERT_GT(expected, 0);
  ASSERT_LT(expected, 200);
  EXPECT_EQ(gainAt(g, c.x(), c.y(), c.z(), 3.2, 60.0, -10.0, 10.0), expected);
}

TEST(NbsGain, ClosedRoomHasNoGain) {
  Room closed(false);  // everything around the room is unknown, but the walls stop every ray
  const ess::DenseGrid g = ess::DenseGrid::fromMap(closed.map);
  EXPECT_EQ(gainAt(g, 1.02, 2.03, 1.01, 0.0, 60.0, -10.0, 10.0), 0);
}

TEST(NbsGain, BandCutMatchesFullRaysAndThreadsAgree) {
  Room room;
  std::vector<Eigen::Vector3d> holes;  // unknown pockets in the room's air and its ceiling
  for (int i = 0; i < 60; ++i)
    holes.emplace_back(0.05 + 0.1 * ((i * 7) % 40), 0.05 + 0.1 * ((i * 13) % 40),
                       0.05 + 0.1 * ((i * 5) % 26));
  for (const auto& h : holes) room.map.tree().deleteNode(h.x(), h.y(), h.z());
  const ess::DenseGrid g = ess::DenseGrid::fromMap(room.map);
  const ess::Points cands = rows({{1.02, 2.03, 1.01}, {3.3, 0.7, 0.2}, {2.2, 3.1, 2.3}});
  const ess::Points d = ess::sphereDirections(1.0, 1.0, 180.0);
  const double zmin = 0.5, zmax = 1.5, rmin = 0.6, rmax = 3.5;
  for (Eigen::Index c = 0; c < cands.rows(); ++c) {
    // Reference: every ray at full length, the same test on its stopping voxel.
    const octomap::point3d o(cands(c, 0), cands(c, 1), cands(c, 2));
    std::vector<uint64_t> keys;
    for (Eigen::Index r = 0; r < d.rows(); ++r) {
      octomap::point3d end;
      if (g.castRay(o, octomap::point3d(d(r, 0), d(r, 1), d(r, 2)), end, false, rmax)) continue;
      octomap::OcTreeKey k;
      g.coordToKeyChecked(end, k);
      const double dist = (end - o).norm();
      if (g.state(k) == ess::kUnknown && end.z() >= zmin && end.z() <= zmax && dist >= rmin &&
          dist <= rmax)
        keys.push_back(ess::packKey(k));
    }
    std::sort(keys.begin(), keys.end());
    const int64_t ref = std::unique(keys.begin(), keys.end()) - keys.begin();
    EXPECT_EQ(ess::gains(g, cands.row(c), d, rmin, rmax, zmin, zmax, 2)[0], ref) << "SPC " << c;
  }
  EXPECT_EQ(ess::gains(g, cands, d, rmin, rmax, zmin, zmax, 1),
            ess::gains(g, cands, d, rmin, rmax, zmin, zmax, 2));
  EXPECT_GT(ess::gains(g, cands, d, rmin, rmax, zmin, zmax, 2)[1], 0);
}

TEST(NbsApproximateStatic, VisibleFaceOccupiedAirFreeBackUnknown) {
  // Dynamic model: a 0.5 m box at x in [2, 2.5) standing on a floor at z = -0.05.
  ess::OccupancyMap dynamic(0.1), stat(0.1);
  std::vector<Eigen::Vector3d> occ;
  for (int i = 20; i < 25; ++i)
    for (int j = -3; j < 2; ++j)
      for (int k = 0; k < 5; ++k) occ.push_back(vox(i, j, k));
  for (int i = -30; i < 30; ++i)
    for (int j = -30; j < 30; ++j) occ.push_back(vox(i, j, -1));
  const ess::Points centres = rows(occ);
  dynamic.setOccupied(centres);
  stat.setOccupied(one(1.05, -0.05, 0.25));  // occupied in the static model only (stale)
  const ess::DenseGrid g = ess::DenseGrid::fromMap(dynamic);
  const Eigen::Vector3d sp(0.03, -0.04, 0.27);
  const ess::ApproxStats s = ess::approximateStatic(stat, g, centres, sp, 0.6, 60.0, 30.0);
  EXPECT_GT(s.visible, 25u);  // the box's front face and part of the floor
  EXPECT_EQ(s.newly_occupied, s.visible);
  EXPECT_GT(s.newly_free, 0u);
  for (int j = -3; j < 2; ++j)
    for (int k = 0; k < 5; ++k) {
      EXPECT_EQ(stat.states(rows({vox(20, j, k)}))[0], ess::kOccupied);  // front
      EXPECT_EQ(stat.states(rows({vox(24, j, k)}))[0], ess::kUnknown);   // back
    }
  EXPECT_EQ(stateAt(stat, 1.55, -0.05, 0.25), ess::kFree);     // air in front of the box
  EXPECT_EQ(stateAt(stat, 3.05, -0.05, 0.25), ess::kUnknown);  // behind it
  EXPECT_EQ(stateAt(stat, 1.05, -0.05, 0.25), ess::kFree);     // the rays cross it: freed
  for (const int8_t st : stat.states(centres)) ASSERT_NE(st, ess::kFree);  // no surface carved
  // The same scan again adds nothing.
  const ess::ApproxStats again = ess::approximateStatic(stat, g, centres, sp, 0.6, 60.0, 30.0);
  EXPECT_EQ(again.visible, s.visible);
  EXPECT_EQ(again.newly_occupied, 0u);
  EXPECT_EQ(again.newly_free, 0u);
}

TEST(NbsApproximateStatic, BlockWritesMatchVoxelByVoxelReference) {
  // Pillars and a floor seen from above them; the static map already knows a pruned free
  // block and a few occupied voxels in the rays' way.
  ess::OccupancyMap dynamic(0.1), stat(0.1), ref(0.1);
  std::vector<Eigen::Vector3d> occ, known_free, known_occ;
  for (int i = -25; i < 25; ++i)
    for (int j = -25; j < 25; ++j) {
      occ.push_back(vox(i, j, -1));
      if ((i + 25) % 9 == 4 && (j + 25) % 7 == 3)
        for (int k = 0; k < 12; ++k) occ.push_back(vox(i, j, k));
    }
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j)
      for (int k = 0; k < 8; ++k) known_free.push_back(vox(i, j, k + 8));
  for (int i = 0; i < 5; ++i) known_occ.emplace_back(0.3 * i + 0.55, 0.05, 1.25);
  const ess::Points centres = rows(occ);
  dynamic.setOccupied(centres);
  for (auto* m : {&stat, &ref}) {
    m->setFree(rows(known_free));
    m->setOccupied(rows(known_occ));
  }
  const ess::DenseGrid g = ess::DenseGrid::fromMap(dynamic);
  const Eigen::Vector3d sp(0.13, 0.07, 1.52);
  const ess::ApproxStats s = ess::approximateStatic(stat, g, centres, sp, 0.6, 60.0, 30.0, 2);
  // Reference: the same visible set, every ray's voxels written one by one.
  ess::VisibilityParams p{0.6, 60.0, 30.0};
  const auto vis = ess::visibleTargets(g, rows({sp}), centres, p)[0];
  ASSERT_EQ(s.visible, vis.size());
  std::vector<Eigen::Vector3d> air, seen;
  const octomap::point3d o(sp.x(), sp.y(), sp.z());
  for (const int64_t i : vis) {
    seen.push_back(centres.row(i));
    octomap::KeyRay ray;
    g.computeRayKeys(o, octomap::point3d(centres(i, 0), centres(i, 1), centres(i, 2)), ray);
    for (const auto& k : ray) {
      const octomap::point3d c = g.keyToCoord(k);
      if (g.state(k) != ess::kOccupied && stateAt(ref, c.x(), c.y(), c.z()) != ess::kFree)
        air.emplace_back(c.x(), c.y(), c.z());
    }
  }
  ref.setOccupied(rows(seen));
  size_t before = ref.freeCenters().rows();
  ref.setFree(rows(air));
  EXPECT_EQ(s.newly_free, ref.freeCenters().rows() - before);
  EXPECT_GT(s.newly_free, 10000u);
  std::vector<Eigen::Vector3d> box;  // every voxel of the scene and a margin around it
  for (int i = -30; i < 30; ++i)
    for (int j = -30; j < 30; ++j)
      for (int k = -3; k < 25; ++k) box.push_back(vox(i, j, k));
  EXPECT_EQ(stat.states(rows(box)), ref.states(rows(box)));
  // The stale occupied voxels in the rays' way are freed; none of the dynamic model's.
  const auto known = stat.states(rows(known_occ));
  EXPECT_GE(std::count(known.begin(), known.end(), int8_t(ess::kFree)), 2);
  for (const int8_t st : stat.states(centres)) ASSERT_NE(st, ess::kFree);
}

TEST(NbsEraser, RemovesThePersonInFrontOfTheWallOnly) {
  ess::OccupancyMap dynamic(0.1);
  std::vector<Eigen::Vector3d> wall, person, behind;
  for (int j = -20; j < 20; ++j)
    for (int k = -20; k < 20; ++k) wall.push_back(vox(40, j, k));
  for (int i = 20; i < 23; ++i)
    for (int j = -2; j < 2; ++j)
      for (int k = -5; k < 5; ++k) person.push_back(vox(i, j, k));
  for (int j = -2; j < 2; ++j) behind.push_back(vox(50, j, 0));
  for (const auto* v : {&wall, &person, &behind}) dynamic.setOccupied(rows(*v));
  std::vector<Eigen::Vector3d> cloud;  // the wall re-observed, points 5 cm apart
  for (int j = -40; j < 40; ++j)
    for (int k = -40; k < 40; ++k) cloud.emplace_back(4.01, 0.05 * j + 0.025, 0.05 * k + 0.025);
  const Eigen::Vector3d origin(0.05, 0.05, 0.05);
  EXPECT_EQ(ess::eraseAlongRays(dynamic, origin, rows(cloud), 1.5), 0u);  // cut before the person
  cloud.emplace_back(2.05, 0.05, 0.05);  // one person voxel is measured again: it stays
  EXPECT_EQ(ess::eraseAlongRays(dynamic, origin, rows(cloud), 30.0), person.size() - 1);
  for (const auto& p : person) {
    const bool kept = (p - Eigen::Vector3d(2.05, 0.05, 0.05)).norm() < 1e-9;
    EXPECT_EQ(stateAt(dynamic, p.x(), p.y(), p.z()), kept ? ess::kOccupied : ess::kFree);
  }
  for (const int8_t st : dynamic.states(rows(wall))) ASSERT_EQ(st, ess::kOccupied);
  for (const int8_t st : dynamic.states(rows(behind))) ASSERT_EQ(st, ess::kOccupied);
  EXPECT_EQ(ess::eraseAlongRays(dynamic, origin, rows(cloud), 30.0), 0u);  // nothing left
}
