// SurfelField: rays end on the voxel's plane, go on past a voxel the surface only clips, and
// fall back to the centroid or the entry face.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/surface_rays.hpp"

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

ess::Points rows(const std::vector<Eigen::Vector3d>& v) {
  ess::Points p(v.size(), 3);
  for (size_t i = 0; i < v.size(); ++i) p.row(i) = v[i].transpose();
  return p;
}

struct Cast {
  bool hit;
  double range;
  Eigen::Vector3d end;
};

Cast castOne(const ess::SurfelField& f, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  uint8_t hit = 0;
  double range = kNaN, end[3];
  f.castRays(o, rows({d}), 20.0, 3, 1, &hit, &range, end);
  return {hit != 0, range, Eigen::Vector3d(end[0], end[1], end[2])};
}

}  // namespace

TEST(SurfelField, RaysEndOnThePlaneCentroidOrEntryFace) {
  // Three voxels at x in [1.0, 1.1): a plane x = 1.07, two points with centroid x = 1.02,
  // no points at all.
  const std::vector<Eigen::Vector3d> centres = {
      {1.05, 0.05, 0.05}, {1.05, 1.05, 0.05}, {1.05, 2.05, 0.05}};
  ess::OccupancyMap map(0.1);
  map.setOccupied(rows(centres));
  const ess::DenseGrid grid = ess::DenseGrid::fromMap(map);
  const ess::Points centroids = rows({{1.07, 0.05, 0.05}, {1.02, 1.05, 0.05}, {kNaN, kNaN, kNaN}});
  const ess::Points normals = rows({{-1.0, 0.0, 0.0}, {kNaN, kNaN, kNaN}, {kNaN, kNaN, kNaN}});
  const ess::SurfelField field(grid, rows(centres), centroids, normals);
  const Eigen::Vector3d x(1.0, 0.0, 0.0);
  EXPECT_NEAR(castOne(field, {0.0, 0.05, 0.05}, x).range, 1.07, 1e-6);
  EXPECT_NEAR(castOne(field, {0.0, 1.05, 0.05}, x).range, 1.02, 1e-6);
  EXPECT_NEAR(castOne(field, {0.0, 2.05, 0.05}, x).range, 1.00, 1e-6);
  EXPECT_FALSE(castOne(field, {0.0, 5.05, 0.05}, x).hit);
  // A slanted ray still meets the plane x = 1.07, at the distance that takes.
  const Eigen::Vector3d slant = Eigen::Vector3d(1.0, 0.0, 0.02).normalized();
  EXPECT_NEAR(castOne(field, {0.0, 0.05, 0.04}, slant).range, 1.07 / slant.x(), 1e-6);
}

TEST(SurfelField, GoesOnPastAVoxelTheSurfaceOnlyClips) {
  // Two voxels one behind the other; the first one's plane lies beyond it along the ray
  // (its surface clips another corner), so the ray ends on the second one's plane.
  const std::vector<Eigen::Vector3d> centres = {{1.05, 0.05, 0.05}, {1.15, 0.05, 0.05}};
  ess::OccupancyMap map(0.1);
  map.setOccupied(rows(centres));
  const ess::DenseGrid grid = ess::DenseGrid::fromMap(map);
  const ess::Points centroids = rows({{1.5, 0.05, 0.05}, {1.13, 0.05, 0.05}});
  const ess::Points normals = rows({{1.0, 0.0, 0.0}, {1.0, 0.0, 0.0}});
  const ess::SurfelField field(grid, rows(centres), centroids, normals);
  const Cast c = castOne(field, {0.0, 0.05, 0.05}, {1.0, 0.0, 0.0});
  EXPECT_TRUE(c.hit);
  EXPECT_NEAR(c.range, 1.13, 1e-6);
  EXPECT_NEAR(c.end.x(), 1.15, 1e-6);  // the voxel it ended in
}
