// Two-pass (Rosenfeld–Pfaltz) distance transform: for the chessboard metric a forward and a
// backward sweep over the 13 neighbours on each side give the exact distance.
#include "ess/clearance.hpp"

#include <algorithm>
#include <cstddef>

#include "ess/types.hpp"

namespace ess {

std::vector<uint8_t> chessboardClearance(const std::vector<int8_t>& states,
                                         const std::array<int, 3>& dims, bool unknown_blocks,
                                         bool outside_blocks) {
  // A one-voxel frame around the grid holds the outside's value: no bounds checks below.
  const int px = dims[0] + 2, py = dims[1] + 2, pz = dims[2] + 2;
  const std::ptrdiff_t sy = px, sz = std::ptrdiff_t(px) * py;
  std::vector<uint8_t> d(size_t(px) * py * pz, outside_blocks ? 0 : 255);
  size_t i = 0;
  for (int z = 0; z < dims[2]; ++z)
    for (int y = 0; y < dims[1]; ++y)
      for (int x = 0; x < dims[0]; ++x, ++i) {
        const bool blocks = states[i] == kOccupied || (unknown_blocks && states[i] == kUnknown);
        d[(x + 1) + (y + 1) * sy + (z + 1) * sz] = blocks ? 0 : 255;
      }
  // The 13 neighbours that come before a voxel in x-fastest order (negative offsets).
  std::ptrdiff_t before[13];
  int n = 0;
  for (int dz = -1; dz <= 0; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if (dx + dy * sy + dz * sz < 0) before[n++] = dx + dy * sy + dz * sz;
  auto sweep = [&](int sign) {
    for (int zz = 1; zz < pz - 1; ++zz)
      for (int yy = 1; yy < py - 1; ++yy) {
        const int z = sign > 0 ? zz : pz - 1 - zz, y = sign > 0 ? yy : py - 1 - yy;
        std::ptrdiff_t v = (sign > 0 ? 1 : px - 2) + y * sy + z * sz;
        for (int x = 1; x < px - 1; ++x, v += sign) {
          int best = d[v];
          if (best == 0) continue;
          for (int j = 0; j < 13; ++j) best = std::min(best, d[v + sign * before[j]] + 1);
          d[v] = uint8_t(std::min(best, 255));
        }
      }
  };
  sweep(+1);
  sweep(-1);
  std::vector<uint8_t> out(states.size());
  for (int z = 0; z < dims[2]; ++z)
    for (int y = 0; y < dims[1]; ++y) {
      const uint8_t* row = &d[1 + (y + 1) * sy + (z + 1) * sz];
      std::copy(row, row + dims[0], &out[size_t(dims[0]) * (size_t(y) + size_t(dims[1]) * z)]);
    }
  return out;
}

}  // namespace ess
