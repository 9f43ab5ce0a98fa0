#pragma once
// The tree half of the parallel cloud insertion (cloud_insertion.cpp): one hit or miss for
// each of a cloud's distinct keys, as OctoMap's updateNode(key, hit, lazy_eval = true) would
// give them, spread over threads.
#include <octomap/OcTree.h>

#include <cstdint>
#include <vector>

namespace ess {

// Keys come tile by tile: kTile x kTile columns of z, aligned to multiples of kTile in x and
// y, so that a tile holds whole subtrees below depth 16 - 4 (and whole 16^3 mask blocks).
constexpr uint64_t kTile = 16;

// Packed keys (keys.hpp) in parts, one per thread that read them out, taken as one sequence.
using KeyParts = std::vector<std::vector<uint64_t>>;

// A voxel whose state (free / occupied by isNodeOccupied, or unknown) an update changed: its
// packed key, bit 48 set when it is now occupied (an update never makes a voxel unknown).
// What a snapshot of the tree (DenseGrid::applyChanges) needs to follow the tree.
constexpr uint64_t kChangedToOccupied = uint64_t(1) << 48;
inline uint64_t packChange(uint64_t key, bool occupied) {
  return key | (occupied ? kChangedToOccupied : 0);
}

// One hit (or miss) for every key: distinct keys, in tile order when `tiled` (else any order,
// and new voxels are made serially). erase (misses only): an occupied voxel is set free at
// once (the dynamic-object eraser, §3.4.3). Keys of voxels that end at the clamping minimum
// are added to `saturated` (misses only). Returns how many voxels were erased. The tree's
// inner nodes are left stale (lazy_eval). changes (when not null): every voxel whose state
// changed is appended (packChange), in no particular order.
size_t applyUpdates(octomap::OcTree& tree, const KeyParts& keys, bool tiled, bool hit, bool erase,
                    int threads, std::vector<uint64_t>& saturated,
                    std::vector<uint64_t>* changes = nullptr);

}  // namespace ess
