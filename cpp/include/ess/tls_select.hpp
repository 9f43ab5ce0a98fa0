#pragma once
// The reference points a reverse TLS scan returns before thinning (ess.sim.tls, mode
// 'reverse'): those in the visible voxels, inside the scanner's range and elevation window.
//
// The arithmetic is numpy's, so that the selection is the one the Python formula gives, bit
// for bit: d = double(point) - origin, r = sqrt((dx² + dy²) + dz²) (no fused multiply-add),
// el = degrees(asin(clamp(dz / max(r, 1e-12), -1, 1))). The range test is then exact; asin is
// not correctly rounded (numpy may use a SIMD asin that differs from libm's by an ulp), so a
// point whose elevation lies within `margin_deg` of a window edge is returned as `borderline`
// and the caller decides it with its own formula.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ess/strided.hpp"

namespace ess {

using IndexRef = Eigen::Ref<const Eigen::Matrix<int64_t, Eigen::Dynamic, 1>>;

struct TlsWindow {
  double min_range = 0.6;   // m
  double max_range = 60.0;  // m
  double v_min_deg = -90.0;
  double v_max_deg = 90.0;
  double margin_deg = 1e-9;  // elevations this close to an edge are `borderline`
};

struct TlsCandidates {
  std::vector<int64_t> index;       // ascending indices of the selected points
  std::vector<double> range;        // their r
  std::vector<int64_t> borderline;  // positions in `index` whose elevation is near an edge
};

// Points i with seen[voxel[i]] (voxel -1: never) and min_range <= r <= max_range and
// v_min <= el <= v_max (borderline ones included, see above). `visible`: the visible voxel
// indices (any order, duplicates allowed) among n_voxels; throws std::invalid_argument for one
// outside 0..n_voxels-1 or for voxel/points of different lengths. Runs on `threads` threads
// (<= 0: all); the result does not depend on their number.
template <typename Scalar>
TlsCandidates selectTlsCandidates(const StridedPointsRef<Scalar>& points,
                                  const StridedIndexRef& voxel, const IndexRef& visible,
                                  int64_t n_voxels, const Eigen::Vector3d& origin,
                                  const TlsWindow& window, int threads = 0);

using RangesRef = Eigen::Ref<const Eigen::VectorXd>;

// The thinning that follows the selection: candidate k (index[k], range[k]) is kept when
// uniform[k] < 1 / ((r² · a_h) · a_v) / reference_density (TlsModel.density_at over ρ_ref, in
// numpy's order of operations). Returns the kept (index, range), borderline empty. Throws
// std::invalid_argument unless index, range and uniform have one entry per candidate.
TlsCandidates thinTlsCandidates(const IndexRef& index, const RangesRef& range,
                                const RangesRef& uniform, double a_h, double a_v,
                                double reference_density);

// The scan's points from the kept candidates: with `measured` (one measured range per
// candidate, its noise added), the point o + (d / r) · measured of each whose measured range
// lies in [min_range, max_range]; without (nullptr), o + d itself; d = double(point) - o as
// in selectTlsCandidates. Writes rows (x, y, z) to `out` and the object ids to `ids` for the
// points kept (both with room for index.size()), returns their number. Throws
// std::invalid_argument for an index outside the points or mismatched lengths.
template <typename Scalar>
int64_t tlsPoints(const StridedPointsRef<Scalar>& points, const StridedIndexRef& object_ids,
                  const IndexRef& index, const RangesRef& range, const RangesRef* measured,
                  const Eigen::Vector3d& origin, double min_range, double max_range, double* out,
                  int32_t* ids);

}  // namespace ess
