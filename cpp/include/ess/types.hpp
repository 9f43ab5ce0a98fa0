#pragma once
// Array types shared by the core and its bindings: (N,3) row-major, as numpy lays them out.
#include <Eigen/Core>
#include <cstdint>

namespace ess {

using Points = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using PointsRef = Eigen::Ref<const Points>;
using Keys = Eigen::Matrix<int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
// Measured clouds are float32 (PCL's precision): tens of millions of points at half the memory.
using PointsF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using PointsFRef = Eigen::Ref<const PointsF>;

// Voxel states as the Python side sees them.
enum VoxelState : int8_t { kUnknown = -1, kFree = 0, kOccupied = 1 };

}  // namespace ess
