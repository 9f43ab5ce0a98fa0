#pragma once
// Packed OctoMap keys of many points in one pass: ess.keys.pack_keys(coord_to_key(p, res)).
#include <cstddef>
#include <cstdint>
#include <vector>  // before octomap/OcTreeKey.h, which uses it without including it

#include "ess/keys.hpp"
#include "ess/strided.hpp"

namespace ess {

// out[i] = (kx << 32) | (ky << 16) | kz with k = floor(coord * (1 / res)) + 32768 per axis
// (KeySpace's unchecked arithmetic, widened to double), as int64 bits. Unchecked like
// coord_to_key: a key outside 0..65535 packs into meaningless bits, and a non-finite or
// huge coordinate (|scaled| >= 2^62) gets key INT64_MIN, which is what numpy's float-to-int
// cast gives on x86. Runs on `threads` threads (<= 0: all).
template <typename Scalar>
void packPointKeys(const StridedPointsRef<Scalar>& points, double resolution, int64_t* out,
                   int threads = 0);

}  // namespace ess
