// Cloud insertion with the work spread over threads: the same update as OctoMap's
// insertPointCloud (free along every ray, occupied at every end point, occupied wins, each
// voxel updated once), in three steps.
//  1. The rays are walked in parallel; their keys go into per-thread bitsets over the box
//     the cloud spans, which de-duplicate them without OctoMap's single-threaded hash set
//     (a mission's LiDAR cloud walks ~13M voxels of which ~3.6M are distinct).
//  2. The bitsets are merged and read out tile by tile (16 x 16 columns of z, aligned with
//     the saturation mask's blocks and the tree's nodes), the saturated voxels masked a word
//     at a time. The bitsets are the map's scratch: zeroed as they are read, reused.
//  3. The keys update the tree (leaf_updates.cpp): voxels that already exist in parallel,
//     new voxels and voxels inside pruned nodes in parallel too, tile by tile, each thread in
//     subtrees only its tiles reach.
// With erase, the dynamic-object eraser (§3.4.3) rides along: occupied voxels the rays cross
// (not those holding a point of this cloud) are set free, as eraseAlongRays followed by the
// insertion would leave them, without walking the rays twice.
// Mission clouds come every 0.5 m, so this runs hundreds of times per mission.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "ess/keys.hpp"
#include "ess/leaf_updates.hpp"
#include "ess/occupancy_map.hpp"
#include "ess/parallel.hpp"
#include "ess/ray_walker.hpp"

namespace ess {
namespace {

using octomap::OcTreeKey;
using octomap::OcTreeNode;

// Beyond this many voxels in the cloud's box (per thread, one bit each: 128 MiB) the keys
// are collected in vectors and sorted instead.
constexpr uint64_t kMaxBoxVoxels = uint64_t(1) << 30;
// Bitsets up to this many words (16 MiB per set and thread), and up to this many keys read
// out (32 MiB), stay allocated for the next cloud.
constexpr uint64_t kKeptScratchWords = uint64_t(1) << 21;
constexpr uint64_t kKeptScratchKeys = uint64_t(1) << 22;

// The keys of a box of voxels as bit positions, z fastest (the order of packed keys). Each
// (x, y) column of z is padded to whole 64-bit words, so a word never spans two columns: it
// holds 64 voxels along z, read out (and masked) at once.
struct KeyBox {
  OcTreeKey lo;
  uint64_t nx = 0, ny = 0, nz = 0;
  uint64_t column_words = 0;  // words per (x, y) column

  void setSize(uint64_t x, uint64_t y, uint64_t z) {
    nx = x, ny = y, nz = z;
    column_words = (nz + 63) / 64;
  }
  uint64_t size() const { return nx * ny * nz; }
  uint64_t words() const { return nx * ny * column_words; }
  // Bit position of a key relative to lo; strides of a step along x, y, z.
  uint64_t bit(uint64_t x, uint64_t y, uint64_t z) const {
    return (x * ny + y) * column_words * 64 + z;
  }
  int64_t stride(int d) const {
    return d == 0 ? int64_t(ny * column_words * 64) : d == 1 ? int64_t(column_words * 64) : 1;
  }
};

// Per-thread bitsets of the keys the rays cross (free) and end in (occupied): at least
// box.words() words each, zero on entry.
struct BitSink {
  const KeyBox* box;
  uint64_t* free_bits;
  uint64_t* occupied_bits;
  bool stray = false;  // a key outside the box (never seen; then the cloud is redone by vector)
  static void set(uint64_t* bits, uint64_t i) { bits[i >> 6] |= uint64_t(1) << (i & 63); }
  // The bit of key k, or false when it lies outside the box.
  bool position(const OcTreeKey& k, uint64_t& i, int64_t r[3]) const {
    for (int d = 0; d < 3; ++d) r[d] = int64_t(k[d]) - int64_t(box->lo[d]);
    if (uint64_t(r[0]) >= box->nx || uint64_t(r[1]) >= box->ny || uint64_t(r[2]) >= box->nz)
      return false;
    i = box->bit(uint64_t(r[0]), uint64_t(r[1]), uint64_t(r[2]));
    return true;
  }
};

struct VectorSink {
  std::vector<uint64_t> free_keys, occupied_keys;
  void freeKey(const OcTreeKey& k) { free_keys.push_back(packKey(k)); }
  void occupiedKey(const OcTreeKey& k) { occupied_keys.push_back(packKey(k)); }
};

// Ray ends as OctoMap takes them: float points; a point beyond max range frees space up to
// max range only and marks nothing occupied.
struct RayEnds {
  std::vector<octomap::point3d> points;
  std::vector<char> in_range;
};

// The rays of a cloud into per-thread bitsets: computeRayKeys' keys as free (walked by
// walkSegment with a running bit position, no key vector), the end voxel as occupied.
void walkRays(const octomap::OcTree& tree, const octomap::point3d& o, const RayEnds& ends,
              std::vector<BitSink>& sinks) {
  const KeySpace keys(tree.getResolution());
  const int64_t count = int64_t(ends.points.size());
  OcTreeKey ko;
  if (!keys.coordToKeyChecked(o, ko)) return;
#pragma omp parallel num_threads(int(sinks.size()))
  {
    BitSink& sink = sinks[threadId()];
    const KeyBox& box = *sink.box;
    const int64_t stride[3] = {box.stride(0), box.stride(1), box.stride(2)};
    const uint64_t n[3] = {box.nx, box.ny, box.nz};
    uint64_t origin_bit = 0;
    int64_t origin_r[3];
    if (!sink.position(ko, origin_bit, origin_r)) sink.stray = true;
#pragma omp for schedule(dynamic, 512)
    for (int64_t i = 0; i < count; ++i) {
      if (sink.stray) continue;
      const octomap::point3d& p = ends.points[i];
      OcTreeKey ke;
      if (!keys.coordToKeyChecked(p, ke)) continue;  // computeRayKeys refuses the ray
      if (ke != ko) {
        BitSink::set(sink.free_bits, origin_bit);
        int64_t r[3] = {origin_r[0], origin_r[1], origin_r[2]};
        uint64_t bit = origin_bit;
        walkSegment(
            keys, o, ko, p, ke,
            [&](auto D, int step) {
              r[D] += step;
              bit += step * stride[D];
              if (uint64_t(r[D]) < n[D]) return true;
              sink.stray = true;  // left the box: the cloud is redone by vector
              return false;
            },
            [&] { BitSink::set(sink.free_bits, bit); });
      }
      uint64_t end_bit;
      int64_t end_r[3];
      if (ends.in_range[i]) {
        if (sink.position(ke, end_bit, end_r))
          BitSink::set(sink.occupied_bits, end_bit);
        else
          sink.stray = true;
      }
    }
  }
}

// The same walk into key vectors: boxes too large for bitsets.
void walkRays(const octomap::OcTree& tree, const octomap::point3d& o, const RayEnds& ends,
              std::vector<VectorSink>& sinks) {
  const int64_t count = int64_t(ends.points.size());
#pragma omp parallel num_threads(int(sinks.size()))
  {
    octomap::KeyRay ray;
    VectorSink& sink = sinks[threadId()];
#pragma omp for schedule(dynamic, 512)
    for (int64_t i = 0; i < count; ++i) {
      const octomap::point3d& p = ends.points[i];
      if (tree.computeRayKeys(o, p, ray))
        for (const auto& k : ray) sink.freeKey(k);
      OcTreeKey end;
      if (ends.in_range[i] && tree.coordToKeyChecked(p, end)) sink.occupiedKey(end);
    }
  }
}

// One word of a column (64 voxels along z from z0) merged over the threads' bitsets, which
// are zeroed for the next cloud; free minus occupied, minus the saturation mask's voxels.
struct ColumnWord {
  uint64_t free = 0, occupied = 0;
  size_t skipped = 0;  // free voxels at the clamping minimum, left out
};

ColumnWord takeWord(std::vector<BitSink>& sinks, uint64_t w, SaturatedFree::ZRunReader& mask,
                    uint64_t kx, uint64_t ky, uint64_t z0) {
  ColumnWord c;
  for (BitSink& s : sinks) {
    if ((s.free_bits[w] | s.occupied_bits[w]) == 0) continue;
    c.free |= s.free_bits[w];
    c.occupied |= s.occupied_bits[w];
    s.free_bits[w] = s.occupied_bits[w] = 0;
  }
  c.free &= ~c.occupied;  // occupied wins
  if (c.free != 0) {
    const uint64_t at_min = c.free & mask.run(kx, ky, z0);
    c.skipped = size_t(__builtin_popcountll(at_min));
    c.free &= ~at_min;
  }
  return c;
}

// The keys of four columns' words, (x, y), (x, y+1), (x+1, y), (x+1, y+1) with x, y, z0 even,
// as the tree's finest nodes hold them: the (up to) eight voxels of a node one above the
// leaves come one after the other, so they share their whole path but the last step.
void emitQuad(const uint64_t (&bits)[4], const uint64_t (&column)[4], uint64_t z0,
              std::vector<uint64_t>& out) {
  const uint64_t any = bits[0] | bits[1] | bits[2] | bits[3];
  for (uint64_t pairs = (any | (any >> 1)) & 0x5555555555555555ull; pairs; pairs &= pairs - 1) {
    const unsigned b = unsigned(__builtin_ctzll(pairs));
    for (int c = 0; c < 4; ++c) {
      const uint64_t two = (bits[c] >> b) & 3;
      if (two & 1) out.push_back(column[c] | (z0 + b));
      if (two & 2) out.push_back(column[c] | (z0 + b + 1));
    }
  }
}

// Distinct free (minus occupied) and occupied keys from the per-thread bitsets, tile by tile
// and within a tile by the tree's nodes one above the leaves (emitQuad): consecutive keys
// share most of their path in the tree. The bitsets are zeroed for the next cloud. Free keys
// at the clamping minimum (the saturation mask) are left out: a miss changes nothing there.
size_t readBits(const KeyBox& box, std::vector<BitSink>& sinks, int threads,
                const SaturatedFree& saturated, KeyParts& free, KeyParts& occupied) {
  const uint64_t tiles_y = (box.ny + kTile - 1) / kTile;
  const int64_t tiles = int64_t((box.nx + kTile - 1) / kTile * tiles_y);
  free.resize(size_t(threads));
  occupied.resize(size_t(threads));
  for (int t = 0; t < threads; ++t) free[t].clear(), occupied[t].clear();  // capacity kept
  size_t skipped = 0;
#pragma omp parallel num_threads(threads) reduction(+ : skipped)
  {
    std::vector<uint64_t>& f = free[threadId()];
    std::vector<uint64_t>& o = occupied[threadId()];
    SaturatedFree::ZRunReader mask(saturated);
    // static: thread t gets the t-th range, so the parts follow each other in tile order
#pragma omp for schedule(static)
    for (int64_t t = 0; t < tiles; ++t) {
      const uint64_t x0 = uint64_t(t) / tiles_y * kTile, y0 = uint64_t(t) % tiles_y * kTile;
      for (uint64_t x = x0; x < std::min(x0 + kTile, box.nx); x += 2)
        for (uint64_t y = y0; y < std::min(y0 + kTile, box.ny); y += 2)
          for (uint64_t j = 0; j < box.column_words; ++j) {
            const uint64_t z0 = box.lo[2] + 64 * j;
            uint64_t free_bits[4] = {}, occupied_bits[4] = {}, column[4] = {};
            for (int c = 0; c < 4; ++c) {
              const uint64_t cx = x + (c >> 1), cy = y + (c & 1);
              if (cx >= box.nx || cy >= box.ny) continue;
              const uint64_t kx = cx + box.lo[0], ky = cy + box.lo[1];
              column[c] = (kx << 32) | (ky << 16);
              const ColumnWord word =
                  takeWord(sinks, box.bit(cx, cy, 0) / 64 + j, mask, kx, ky, z0);
              free_bits[c] = word.free;
              occupied_bits[c] = word.occupied;
              skipped += word.skipped;
            }
            emitQuad(free_bits, column, z0, f);
            emitQuad(occupied_bits, column, z0, o);
          }
    }
  }
  return skipped;
}

std::vector<uint64_t> sortedUnion(std::vector<VectorSink>& sinks, bool occupied) {
  std::vector<uint64_t> out;
  for (VectorSink& s : sinks) {
    std::vector<uint64_t>& part = occupied ? s.occupied_keys : s.free_keys;
    out.insert(out.end(), part.begin(), part.end());
    std::vector<uint64_t>().swap(part);
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// The box of keys a cloud's rays can touch: origin and (range-cut) end points, one voxel of
// margin, x and y from a multiple of kTile (tiles then align with the mask's blocks), z from
// an even key; empty (size 0) when a key is out of the map.
KeyBox cloudBox(const octomap::OcTree& tree, const octomap::point3d& o,
                const std::vector<octomap::point3d>& ends) {
  KeyBox box;
  OcTreeKey lo, hi, k;
  if (!tree.coordToKeyChecked(o, lo)) return box;
  hi = lo;
  for (const auto& p : ends) {
    if (!tree.coordToKeyChecked(p, k)) return box;
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], k[a]);
      hi[a] = std::max(hi[a], k[a]);
    }
  }
  for (int a = 0; a < 3; ++a) {
    lo[a] = lo[a] > 0 ? lo[a] - 1 : 0;
    hi[a] = hi[a] < 0xFFFF ? hi[a] + 1 : 0xFFFF;
  }
  lo[0] &= ~octomap::key_type(kTile - 1);
  lo[1] &= ~octomap::key_type(kTile - 1);
  lo[2] &= ~octomap::key_type(1);  // z0 even: emitQuad's pairs are the tree's
  box.lo = lo;
  box.setSize(hi[0] - lo[0] + 1u, hi[1] - lo[1] + 1u, hi[2] - lo[2] + 1u);
  return box;
}

// The threads' sinks over the scratch's bitsets (zero between calls), grown to the box.
std::vector<BitSink> scratchSinks(InsertScratch& scratch, const KeyBox& box, int threads) {
  scratch.free_bits.resize(size_t(threads));
  scratch.occupied_bits.resize(size_t(threads));
  std::vector<BitSink> sinks;
  for (int t = 0; t < threads; ++t) {
    std::vector<uint64_t>& f = scratch.free_bits[size_t(t)];
    std::vector<uint64_t>& o = scratch.occupied_bits[size_t(t)];
    if (f.size() < box.words()) {  // grown with room: the next boxes are about as large
      f.assign(box.words() + box.words() / 4, 0);
      o.assign(f.size(), 0);
    }
    sinks.push_back(BitSink{&box, f.data(), o.data()});
  }
  return sinks;
}

}  // namespace

InsertStats OccupancyMap::insertPointCloudParallel(const PointsRef& points,
                                                   const Eigen::Vector3d& origin, double max_range,
                                                   int threads, bool erase,
                                                   std::vector<uint64_t>* changes) {
  octomap::OcTree& tree = *tree_;
  const octomap::point3d o(float(origin.x()), float(origin.y()), float(origin.z()));
  const int n = threadCount(threads);
  RayEnds ends;
  ends.points.reserve(points.rows());
  ends.in_range.reserve(points.rows());
  InsertStats stats;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!points.row(i).allFinite()) {
      ++stats.dropped;
      continue;
    }
    octomap::point3d p(float(points(i, 0)), float(points(i, 1)), float(points(i, 2)));
    const bool near = max_range < 0 || (p - o).norm() <= max_range;
    if (!near) p = o + (p - o).normalized() * float(max_range);
    ends.points.push_back(p);
    ends.in_range.push_back(near);
  }

  KeyParts& free = scratch_.free_keys;
  KeyParts& occupied = scratch_.occupied_keys;
  const KeyBox box = cloudBox(tree, o, ends.points);
  bool done = false;
  if (box.size() > 0 && box.words() * 64 <= kMaxBoxVoxels) {
    std::vector<BitSink> sinks = scratchSinks(scratch_, box, n);
    walkRays(tree, o, ends, sinks);
    done = std::none_of(sinks.begin(), sinks.end(), [](const BitSink& s) { return s.stray; });
    if (done) {
      stats.skipped = readBits(box, sinks, n, saturated_, free, occupied);
    } else {
      for (BitSink& s : sinks) {  // the scratch is zero between calls
        std::fill_n(s.free_bits, box.words(), 0);
        std::fill_n(s.occupied_bits, box.words(), 0);
      }
    }
  }
  if (!done) {
    std::vector<VectorSink> sinks(static_cast<size_t>(n));
    walkRays(tree, o, ends, sinks);
    occupied.assign(1, sortedUnion(sinks, true));
    const std::vector<uint64_t> all_free = sortedUnion(sinks, false);
    free.assign(1, {});
    std::set_difference(all_free.begin(), all_free.end(), occupied[0].begin(), occupied[0].end(),
                        std::back_inserter(free[0]));
  }
  std::vector<uint64_t> at_min, unused;
  if (changes != nullptr) changes->clear();
  stats.erased = applyUpdates(tree, free, done, false, erase, n, at_min, changes);
  applyUpdates(tree, occupied, done, true, false, n, unused, changes);
  for (const uint64_t p : at_min) saturated_.set(unpackKey(p));
  for (const auto& part : occupied)
    for (const uint64_t p : part) saturated_.reset(unpackKey(p));  // hits raise them
  size_t keys = 0;
  for (const auto& part : free) keys += part.capacity();
  if (box.words() > kKeptScratchWords || keys > kKeptScratchKeys) scratch_ = InsertScratch{};
  return stats;
}

}  // namespace ess
