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
  // A sweep takes, for every voxel in turn, the minimum of itself and 1 + each of its 13
  // neighbours already swept (the 9 of the previous slice, the 3 of the previous row, the
  // previous voxel in its row). Row by row: the 12 in other rows are final, so their minimum
  // is taken for the whole row at once (loops the compiler vectorises); then the row's own
  // chain, voxel after voxel.
  std::vector<uint8_t> column(px);
  auto sweep = [&](int sign) {
    for (int zz = 1; zz < pz - 1; ++zz)
      for (int yy = 1; yy < py - 1; ++yy) {
        const int z = sign > 0 ? zz : pz - 1 - zz, y = sign > 0 ? yy : py - 1 - yy;
        uint8_t* row = &d[y * sy + z * sz];
        const uint8_t* slice = row - sign * sz;  // the previous slice's row y
        const uint8_t *a = slice - sy, *b = slice, *c = slice + sy, *e = row - sign * sy;
        for (int x = 0; x < px; ++x)
          column[x] = std::min(std::min(a[x], b[x]), std::min(c[x], e[x]));
        for (int x = 1; x < px - 1; ++x) {
          const uint8_t m = std::min(std::min(column[x - 1], column[x]), column[x + 1]);
          row[x] = std::min(row[x], uint8_t(m == 255 ? 255 : m + 1));
        }
        // The chain r[x] = min(r[x], r[x-1] + 1) is r[x] = min_j (r[j] + |x - j|) over the
        // voxels swept before: a running minimum of r[j] -/+ j, one cycle per voxel.
        int best = 1 << 20;
        if (sign > 0) {
          for (int x = 0; x < px - 1; ++x) {
            best = std::min(best, int(row[x]) - x);
            row[x] = uint8_t(std::min(255, best + x));
          }
        } else {
          for (int x = px - 1; x >= 1; --x) {
            best = std::min(best, int(row[x]) + x);
            row[x] = uint8_t(std::min(255, best - x));
          }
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
