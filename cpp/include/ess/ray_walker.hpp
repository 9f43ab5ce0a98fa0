#pragma once
// The Amanatides–Woo walk of OctoMap 1.9's castRay / computeRayKeys, the only copy of it in
// the core: step signs, the first border, tMax and tDelta, and the minimum search with its tie
// rule, in OctoMap's arithmetic (float origin and direction, double tMax). Walks that keep to
// it visit OctoMap's voxels in OctoMap's order, bit for bit, and the tests compare them with
// OcTree's voxel by voxel (test_ray_walker.cpp, test_dense_grid.cpp).
//
// The walker keeps only the ray lengths; the caller keeps its keys (absolute, relative to a
// box, or a flat index) and moves them in the callback of advance(), which gets the axis as
// a compile-time constant. Everything is inline and indexed by constants, so the hot loops
// built on it keep their state in registers.
#include <octomap/OcTreeKey.h>
#include <octomap/octomap_types.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "ess/keys.hpp"

namespace ess {

// How the half voxel to the first border is added: castRay adds it in double,
// computeRayKeys rounds it to float first. Rays that pass within that rounding of a voxel edge
// step differently, so each walk takes the rounding of the OctoMap function it stands for.
enum class HalfVoxel { kDouble, kFloat };

template <int D>
using Axis = std::integral_constant<int, D>;

struct RayWalker {
  int step[3];        // -1, 0 or +1 per axis
  double t_max[3];    // ray length at which the walk crosses the next border, per axis
  double t_delta[3];  // ray length of one voxel, per axis

  // The walk from `origin`, in voxel `key`, along the unit `direction` (normalised as the
  // OctoMap function does it: castRay by point3d::normalized, computeRayKeys by its length).
  template <HalfVoxel H>
  static RayWalker start(const KeySpace& keys, const octomap::point3d& origin,
                         const octomap::point3d& direction, const octomap::OcTreeKey& key) {
    RayWalker w;
    const double res = keys.resolution();
    for (unsigned i = 0; i < 3; ++i) {
      w.step[i] = direction(i) > 0.0 ? 1 : (direction(i) < 0.0 ? -1 : 0);
      if (w.step[i] != 0) {
        double border = keys.keyToCoord(key[i]);  // the corner ahead, in direction of the ray
        if (H == HalfVoxel::kFloat)
          border += float(w.step[i] * res * 0.5);
        else
          border += double(w.step[i] * res * 0.5);
        w.t_max[i] = (border - origin(i)) / direction(i);
        w.t_delta[i] = res / std::fabs(direction(i));
      } else {
        w.t_max[i] = std::numeric_limits<double>::max();
        w.t_delta[i] = std::numeric_limits<double>::max();
      }
    }
    return w;
  }

  bool moves() const { return step[0] != 0 || step[1] != 0 || step[2] != 0; }

  // One step, along OctoMap's minimum search: the axis D of the smallest t_max, a tie going
  // to the later axis. D's t_max moves one voxel on, then on_step(Axis<D>(), t) runs with t
  // the ray length where the walk enters the new voxel; the caller moves its key by step[D]
  // there. Returns what on_step returns.
  template <class OnStep>
  decltype(auto) advance(OnStep&& on_step) {
    if (t_max[0] < t_max[1]) {
      if (t_max[0] < t_max[2]) return stepAlong<0>(on_step);
      return stepAlong<2>(on_step);
    }
    if (t_max[1] < t_max[2]) return stepAlong<1>(on_step);
    return stepAlong<2>(on_step);
  }

  // Ray length to the nearest border ahead (computeRayKeys stops when it passes the end).
  double tNext() const { return std::min(std::min(t_max[0], t_max[1]), t_max[2]); }

  // Restarts axis d at the ray's point p (coordinate along d) at ray length t0, in voxel
  // `key` along d: the walk goes on from there as a fresh castRay walk would. Used to jump
  // across space known to be clear (DenseGrid::castRay); not part of OctoMap's walk.
  void restartAxis(const KeySpace& keys, int d, int key, double p, double dir, double t0) {
    if (step[d] == 0) return;
    const double border =
        keys.keyToCoord(octomap::key_type(key)) + step[d] * keys.resolution() * 0.5;
    t_max[d] = t0 + (border - p) / dir;
  }

 private:
  template <int D, class OnStep>
  decltype(auto) stepAlong(OnStep& on_step) {
    const double t = t_max[D];
    t_max[D] += t_delta[D];
    return on_step(Axis<D>(), t);
  }
};

// OctoMap's computeRayKeys walk from `origin` (in voxel ko) to `end` (in voxel ke != ko), with
// the keys in the caller's hands: enter(Axis<D>(), s) runs at every step of s = ±1 along axis
// D (the caller moves its key or index there) and returns false when the walk has left the
// caller's box; visit() then runs for every voxel of the ray after the origin's, end's voxel
// excluded. The origin's voxel is the caller's to handle (computeRayKeys' first key). The walk
// stops at end's voxel, past the end's ray length, or outside the box.
template <class Enter, class Visit>
inline void walkSegment(const KeySpace& keys, const octomap::point3d& origin,
                        const octomap::OcTreeKey& ko, const octomap::point3d& end,
                        const octomap::OcTreeKey& ke, Enter&& enter, Visit&& visit) {
  octomap::point3d direction = end - origin;
  const float length = float(direction.norm());
  direction /= length;
  RayWalker w = RayWalker::start<HalfVoxel::kFloat>(keys, origin, direction, ko);
  int k[3] = {ko[0], ko[1], ko[2]};
  const int e[3] = {ke[0], ke[1], ke[2]};
  while (true) {
    const bool inside = w.advance([&](auto D, double) {
      k[D] += w.step[D];
      return enter(D, w.step[D]);
    });
    if ((k[0] == e[0] && k[1] == e[1] && k[2] == e[2]) || w.tNext() > length || !inside) return;
    visit();
  }
}

}  // namespace ess
