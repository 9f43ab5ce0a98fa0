#pragma once
// Per-object ICP: the estimated 6D pose error of each object (§3.6.2).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ess/types.hpp"

namespace ess {

struct AlignParams {
  // The crop of the target around an object: the axis-aligned box of its source points grown
  // by this on every side; it bounds the error ICP can find.
  double crop_margin_m = 0.5;
  // ICP's maximum correspondence distance, stage by stage (coarse to fine, each stage starting
  // from the previous stage's transform): the coarse stages pull in shifts of a few decimetres,
  // the last one keeps the final fit to the object's own surface. Must be non-empty, all > 0.
  std::vector<double> correspondence_schedule_m = {0.5, 0.1, 0.03};
  int max_iterations = 50;               // per stage
  double transformation_epsilon = 1e-8;  // PCL's convergence test, per stage
  // Crops with fewer target points are not aligned (converged false, identity transform).
  int64_t min_target_points = 50;
  // Crops with more target points are thinned to this many by a random sample drawn with a
  // fixed seed per object (the object's index), so that results are reproducible and do not
  // depend on the thread count.
  int64_t max_target_points = 200000;
  // Objects with more source points are thinned the same way (another seed per object): ICP's
  // cost grows with the source, while 20 000 points pin a cabinet-sized object to well under a
  // millimetre. The fitness is over the kept points.
  int64_t max_source_points = 20000;
  // A source point is an inlier when, aligned, it has a crop point within this (> 0): the
  // evidence that the object was seen where ICP put it. Counted over all its source points.
  double inlier_m = 0.02;
  int threads = 0;  // <= 0: all
};

struct AlignResult {
  // Per object, ABOUT ITS ORIGIN o: a source point p maps to R (p - o) + o + t, so t is the
  // object's position error and R its rotation error. Identity when not aligned.
  std::vector<Eigen::Matrix4d> transforms;
  // PCL's getFitnessScore with the last stage's correspondence distance: the mean squared
  // distance (m²) of the aligned source points to their nearest target points within it;
  // NaN when not aligned, +inf when no aligned point has a target point that close.
  std::vector<double> fitness;
  std::vector<int64_t> target_points;  // finite target points in the crop, before thinning
  // Source points (all of the object's, not only the thinned sample) that, aligned, have a
  // point of the (thinned) crop within inlier_m; 0 when not aligned. Counted on the crop's
  // own k-d tree, so no search over the whole gathered cloud is needed.
  std::vector<int64_t> inliers;
  std::vector<bool> converged;  // every stage converged (PCL's hasConverged)
};

// Aligns each object's reference points into the target cloud cropped around them.
//   source  (N,3): all objects' reference points (at their digital-twin poses), grouped by
//           object: object k owns rows offsets[k] .. offsets[k+1]-1.
//   offsets (K+1): non-decreasing CSR ranges, offsets[0] = 0, offsets[K] = N.
//   origins (K,3): each object's pivot (its twin pose position); ICP runs on points centred
//           on it, which keeps the rotation well conditioned.
//   target  (M,3): the gathered cloud; non-finite points are ignored. It is bucketed once
//           into an x-y grid of ~1 m cells, so each crop visits only the cells it overlaps.
// An object with an empty source or fewer than min_target_points crop points is not aligned.
// Objects run in parallel (one ICP per thread, dynamic schedule).
// Throws std::invalid_argument on malformed offsets, a size mismatch, a non-finite source
// point or origin, or bad parameters.
AlignResult alignObjects(const PointsFRef& source, const std::vector<int64_t>& offsets,
                         const PointsRef& origins, const PointsFRef& target,
                         const AlignParams& params);

}  // namespace ess
