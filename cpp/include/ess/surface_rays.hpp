#pragma once
// Rays that end on the surface inside a voxel rather than on its face: a plane (surfel) per
// occupied voxel of a DenseGrid, fitted to the voxel's reference points (ess.sim.surfels).
#include <cstdint>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/types.hpp"

namespace ess {

class SurfelField {
 public:
  // centres: occupied voxel centres; centroids, normals: one row each, NaN where the voxel
  // has no point (centroid) or too few for a plane (normal). The grid must outlive this.
  SurfelField(const DenseGrid& grid, const PointsRef& centres, const PointsRef& centroids,
              const PointsRef& normals);

  // For each direction from `origin`: hit, range to the surface, and the centre of the voxel
  // the ray ended in. A ray ends on its first occupied voxel's plane (clipped to the ray's
  // chord through the voxel); when the plane lies beyond the voxel along the ray (the surface
  // only clips a corner) it goes on, up to `max_continue` further voxels; without a plane it
  // ends level with the centroid, without points at the voxel's entry face.
  void castRays(const Eigen::Vector3d& origin, const PointsRef& directions, double max_range,
                int max_continue, int threads, uint8_t* hit, double* range, double* end) const;

 private:
  const DenseGrid& grid_;
  std::vector<int32_t> row_;  // per grid voxel: its row in centroid_/normal_, -1 none
  Points centroid_, normal_;
};

}  // namespace ess
