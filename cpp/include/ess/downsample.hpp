#pragma once
// Voxel downsampling to centroids, the hot half of ess.pointcloud.downsample: every LiDAR cloud
// (a quarter of a million points) is thinned this way before it enters a model.
#include <cstdint>
#include <vector>

#include "ess/types.hpp"

namespace ess {

// One point per cell of a plain grid of edge `voxel` (cell = floor(p / voxel) per axis, not
// OctoMap's keys): the centroid of the cell's points, summed in input order in double, cells
// in ascending (x, y, z) order. Rows that are not finite are dropped first. The result equals
// ess.pointcloud.downsample(points, voxel, "centroid") bit for bit. voxel must be > 0.
Points voxelCentroids(const PointsRef& points, double voxel);

// Rows, ascending, of the first finite point of each cell (the same cells): what
// ess.pointcloud.first_per_voxel returns, for the TLS scans thinned before they are stored.
std::vector<int64_t> firstPerVoxel(const PointsRef& points, double voxel);

}  // namespace ess
