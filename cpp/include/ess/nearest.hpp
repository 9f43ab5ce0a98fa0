#pragma once
// Nearest-neighbour distances from query points to a cloud (the density metric, §3.6.2).
#include <limits>
#include <vector>

#include "ess/types.hpp"

namespace ess {

// out[i] = Euclidean distance from queries[i] to the nearest finite point of `cloud`, by a
// PCL KdTreeFLANN (exact search) built once over the cloud; the queries run in parallel on
// `threads` threads (<= 0: all). `out` holds queries.rows() floats.
//
// max_distance (> 0): a query with no cloud point this close gets +inf. The search then
// ends within that radius, which matters: an unbounded search from a query far from every
// point (a surface no scan saw) visits most of the tree — 30× slower on a 5-scan mission.
//
// An empty cloud (or one without finite points) gives +inf for every query; a non-finite
// query gives NaN. Non-finite cloud points are skipped. Throws std::invalid_argument for
// 2^32 - 1 queries or more (their order is kept in 32-bit indices).
//
// Memory: the tree holds the finite cloud points three times over (the PCL cloud, FLANN's
// copy and its reordered copy, ~40 B per point: ~1.2 GB for 30 M points); the queries are
// read in place, in the order of an x-y bucketing of them (4 B per query).
void nearestDistances(const PointsFRef& queries, const PointsFRef& cloud, float* out,
                      int threads = 0, float max_distance = std::numeric_limits<float>::infinity());

std::vector<float> nearestDistances(const PointsFRef& queries, const PointsFRef& cloud,
                                    int threads = 0,
                                    float max_distance = std::numeric_limits<float>::infinity());

}  // namespace ess
