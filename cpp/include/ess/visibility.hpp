#pragma once
// 3D visibility of §3.3.3: which model voxels a scanner at a position would see.
#include <cstdint>
#include <vector>

#include "ess/dense_grid.hpp"
#include "ess/types.hpp"

namespace ess {

class OccupancyMap;

struct VisibilityParams {
  double min_range = 0.6;   // m; nearer voxels are not measured
  double max_range = 60.0;  // m
  // Half-angle of the cone straight down that the scanner cannot see (BLK360: 300° vertical
  // field of view leaves 30° around the nadir); 0 = sees everything.
  double nadir_exclusion_deg = 0.0;
};

// The TLS special case (reverse visibility): for every target voxel within range, is the line
// between it and the position free? Rays go from the position to the centres of the target's
// exposed faces that look towards it (see visibility.cpp); the target is visible when it is
// the first occupied voxel one of them meets. Returns sorted target indices per position. With
// `reference` set, OctoMap's castRay on that map is used instead of the dense traversal (for
// comparison).
std::vector<std::vector<int64_t>> visibleTargets(const DenseGrid& grid, const PointsRef& positions,
                                                 const PointsRef& targets,
                                                 const VisibilityParams& params,
                                                 const OccupancyMap* reference = nullptr,
                                                 int threads = 0);

// Forward visibility: rays from the position in the directions given (unit vectors, e.g. a
// sphere sampled at the scanner's angular step); the first occupied voxel each ray hits,
// when it is a target, is visible. Returns sorted unique target indices per position.
std::vector<std::vector<int64_t>> forwardVisibleTargets(
    const DenseGrid& grid, const PointsRef& positions, const PointsRef& targets,
    const PointsRef& directions, const VisibilityParams& params, int threads = 0);

// Unit directions of a spherical scan: azimuth in [-180°, 180°) at h_step, polar angle from
// the zenith in [0°, v_max] at v_step (Eqs. 3.3–3.5).
Points sphereDirections(double h_step_deg, double v_step_deg, double v_max_deg);

}  // namespace ess
