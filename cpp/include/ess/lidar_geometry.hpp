#pragma once
// The simulated LiDAR's point arithmetic (ess.sim.lidar): its rays turned to the robot's
// heading, the points along the rays, and a cloud moved from the pose it was measured at to
// the pose the robot believes it has. The arithmetic is that of the numpy code these
// replace, term for term and in its order (lidar_geometry.cpp is built without fused
// multiply-add), so a mission's clouds stay the same bit for bit; numpy took ~20 ms a cloud
// for it.
#include <cstdint>
#include <vector>

#include "ess/types.hpp"

namespace ess {

// v turned by the angle of cosine c and sine s: (c·x − s·y, s·x + c·y, z).
Points rotateYaw(const PointsRef& v, double c, double s);

// rotateYaw(rotateYaw(p − from, c1, s1), c2, s2) + to, row by row: the points seen from
// `from` at one heading, placed as if seen from `to` at another.
Points reframe(const PointsRef& p, const Eigen::Vector3d& from, double c1, double s1, double c2,
               double s2, const Eigen::Vector3d& to);

// The points origin + d·r of the rays whose range r lies in [min_range, max_range] (NaN does
// not), in order, and that mask (keep, one per range). Ray i runs along directions' row
// rows[i], or row i when rows is null; rows must be valid rows.
Points rayPoints(const Eigen::Vector3d& origin, const PointsRef& directions, const int64_t* rows,
                 const double* ranges, size_t n, double min_range, double max_range,
                 std::vector<uint8_t>& keep);

}  // namespace ess
