#pragma once
// Turns about the vertical axis for the simulated LiDAR (ess.sim.lidar): its rays turned to
// the robot's heading, and a cloud moved from the pose it was measured at to the pose the
// robot believes it has. The arithmetic is that of the numpy code these replace, term for
// term and in its order (this file is built without fused multiply-add), so a mission's
// clouds stay the same bit for bit; numpy took 10 ms a cloud for it.
#include "ess/types.hpp"

namespace ess {

// v turned by the angle of cosine c and sine s: (c·x − s·y, s·x + c·y, z).
Points rotateYaw(const PointsRef& v, double c, double s);

// rotateYaw(rotateYaw(p − from, c1, s1), c2, s2) + to, row by row: the points seen from
// `from` at one heading, placed as if seen from `to` at another.
Points reframe(const PointsRef& p, const Eigen::Vector3d& from, double c1, double s1, double c2,
               double s2, const Eigen::Vector3d& to);

}  // namespace ess
