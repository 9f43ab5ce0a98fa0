#pragma once
// Clearance: per voxel, the chessboard distance (in voxels, capped at 255) to the nearest
// blocking voxel. From a voxel of clearance c a ray may jump (c - 1) voxels along every axis
// without passing a blocking one: that is how the dense traversal crosses empty air.
#include <array>
#include <cstdint>
#include <vector>

namespace ess {

// states: (nx, ny, nz) voxel states, x fastest. Occupied voxels always block; unknown ones
// when unknown_blocks; the space around the grid when outside_blocks.
std::vector<uint8_t> chessboardClearance(const std::vector<int8_t>& states,
                                         const std::array<int, 3>& dims, bool unknown_blocks,
                                         bool outside_blocks);

}  // namespace ess
