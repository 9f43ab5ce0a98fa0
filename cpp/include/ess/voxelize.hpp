#pragma once
// Mesh voxelizer: the OctoMap keys of every voxel a triangle mesh passes through.
#include <cstdint>

#include "ess/types.hpp"

namespace ess {

using Faces = Eigen::Matrix<int64_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
using FacesRef = Eigen::Ref<const Faces>;

// Unique keys (sorted by x, then y, then z) of the finest-depth OctoMap voxels that the
// triangles intersect: key = floor(coord * (1 / resolution)) + 32768, as OcTree::coordToKey
// with the same resolution (keys.hpp). Each candidate voxel of a triangle is confirmed by the
// exact Akenine-Möller separating-axis triangle–box test.
//
// Voxels are half-open like coordToKey's floor: a triangle lying exactly on a voxel face
// (e.g. the plane z = k * resolution) belongs to the voxel above it (key k) only, never to
// both. Implemented by testing the closed box shifted down by 1e-9 voxel, so only triangles
// within 1e-9 voxel below a face can be assigned differently than their points would be.
//
// Throws std::invalid_argument on a face index out of range, a non-finite vertex, a
// resolution <= 0, or a vertex outside OctoMap's key range (±32768 voxels).
Keys voxelizeTriangles(const PointsRef& vertices, const FacesRef& faces, double resolution);

}  // namespace ess
