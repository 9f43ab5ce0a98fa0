#pragma once
// OctoMap's key arithmetic at depth 16, the only copy of it in the core. Every voxel key and
// voxel centre the core computes without a tree at hand comes from here, so that DenseGrid,
// the ray walks, the voxelizer and the 2D projection agree with the OcTree voxel for voxel.
//
// The contract is OcTreeBaseImpl's (octomap 1.9, tree depth 16, tree_max_val 32768):
//  - scale:  factor = 1.0 / resolution (its resolution_factor), computed once; keys multiply
//    by it and never divide by the resolution: floor(c / res) and floor(c * (1 / res)) differ
//    for some coordinates on a voxel border (0.3 at 0.1: 2 and 3), and only the product is
//    OctoMap's;
//  - key:    floor(coord * factor) + 32768, from a double (a float point3d is widened first);
//  - checked: the key only when it lies in 0..65535; out-of-range and non-finite coordinates
//    are refused (OctoMap's int cast of such values is undefined behaviour that happens to
//    refuse them on x86; here the range test is on the double, before the cast);
//  - centre: (key - 32768 + 0.5) * resolution in double; a point3d centre rounds each to float.
// tests/cpp/test_keys.cpp checks all of it against octomap::OcTree.
#include <octomap/OcTreeKey.h>
#include <octomap/octomap_types.h>

#include <cmath>
#include <cstdint>

namespace ess {

constexpr int kKeyCenter = 32768;            // tree_max_val: the key of the voxel above 0
constexpr int kKeyMax = 2 * kKeyCenter - 1;  // the largest key; keys are 0..kKeyMax

class KeySpace {
 public:
  explicit KeySpace(double resolution) : resolution_(resolution), factor_(1.0 / resolution) {}

  double resolution() const { return resolution_; }
  // Coordinate -> voxel units, whose floor + kKeyCenter is the key.
  double toUnits(double coord) const { return factor_ * coord; }

  // OctoMap's unchecked coordToKey, as an int that may lie outside 0..kKeyMax (callers that
  // know the coordinate is finite and near the map test the range themselves).
  int coordToKeyUnchecked(double coord) const {
    // floor by truncation, one less where a negative value is not whole: equal to std::floor
    // for |units| < 2^31, without the baseline x86-64 build's long emulation of floor (this is
    // on the path of every jump of DenseGrid::castRay).
    const double units = factor_ * coord;
    const int truncated = int(units);
    return truncated - int(units < double(truncated)) + kKeyCenter;
  }

  bool coordToKeyChecked(double coord, octomap::key_type& key) const {
    const double scaled = std::floor(factor_ * coord);
    if (!(scaled >= -kKeyCenter && scaled < kKeyCenter)) return false;  // NaN fails too
    key = octomap::key_type(int(scaled) + kKeyCenter);
    return true;
  }
  bool coordToKeyChecked(double x, double y, double z, octomap::OcTreeKey& key) const {
    return coordToKeyChecked(x, key[0]) && coordToKeyChecked(y, key[1]) &&
           coordToKeyChecked(z, key[2]);
  }
  bool coordToKeyChecked(const octomap::point3d& p, octomap::OcTreeKey& key) const {
    return coordToKeyChecked(p.x(), p.y(), p.z(), key);
  }

  double keyToCoord(octomap::key_type key) const {
    return (double(int(key) - kKeyCenter) + 0.5) * resolution_;
  }
  octomap::point3d keyToCoord(const octomap::OcTreeKey& key) const {
    return octomap::point3d(float(keyToCoord(key[0])), float(keyToCoord(key[1])),
                            float(keyToCoord(key[2])));
  }

 private:
  double resolution_;
  double factor_;
};

// Voxel keys packed in one integer, x highest: sorting packed keys sorts by (x, y, z).
inline uint64_t packKey(const octomap::OcTreeKey& k) {
  return (uint64_t(k[0]) << 32) | (uint64_t(k[1]) << 16) | uint64_t(k[2]);
}
inline octomap::OcTreeKey unpackKey(uint64_t p) {
  return octomap::OcTreeKey(octomap::key_type(p >> 32), octomap::key_type(p >> 16),
                            octomap::key_type(p));
}

}  // namespace ess
