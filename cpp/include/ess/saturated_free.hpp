#pragma once
// SaturatedFree: the voxels of a map known to hold exactly the clamping minimum (free, as sure
// as OctoMap lets a voxel be). A miss changes nothing there (OctoMap's early abort), so the
// parallel cloud insertion skips them without searching the tree: along a mission's path most
// of the millions of voxels a LiDAR cloud crosses are such voxels.
//
// The contract is one-sided: a set bit means "at the clamping minimum"; a voxel without its
// bit may be anything. Whoever may raise a voxel above the minimum clears its bit (or all of
// them); a missing bit only costs a tree search, never a different result.
//
// Stored sparsely, per aligned block of 16 x 16 x 16 voxels (4096 bits, 512 bytes), so that a
// hall's mask is a few megabytes and a run of keys along z is read a word at a time.
#include <octomap/OcTreeKey.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <unordered_map>
#include <utility>
#include <vector>

namespace ess {

class SaturatedFree {
 public:
  using Block = std::array<uint64_t, 64>;

  static uint64_t blockOf(uint64_t x, uint64_t y, uint64_t z) {
    return ((x >> 4) << 32) | ((y >> 4) << 16) | (z >> 4);
  }
  static unsigned bitOf(uint64_t x, uint64_t y, uint64_t z) {
    return unsigned(((x & 15) << 8) | ((y & 15) << 4) | (z & 15));
  }

  void set(const octomap::OcTreeKey& k) {
    Block& b = blocks_.try_emplace(blockOf(k[0], k[1], k[2])).first->second;
    const unsigned i = bitOf(k[0], k[1], k[2]);
    b[i >> 6] |= uint64_t(1) << (i & 63);
  }
  void reset(const octomap::OcTreeKey& k) {
    const auto it = blocks_.find(blockOf(k[0], k[1], k[2]));
    if (it == blocks_.end()) return;
    const unsigned i = bitOf(k[0], k[1], k[2]);
    it->second[i >> 6] &= ~(uint64_t(1) << (i & 63));
  }
  void clear() { blocks_.clear(); }
  bool empty() const { return blocks_.empty(); }
  size_t blocks() const { return blocks_.size(); }

  // The bits of 64 voxels along z, (x, y, z0 .. z0 + 63), as one word (bit i: voxel z0 + i;
  // bits past the key space are 0). Remembers the blocks of the last block column (x >> 4,
  // y >> 4): reading a tile of 16 x 16 columns costs one hash lookup per block along z, and
  // a miss is a whole word of keys tested at once. Safe from many threads while nobody writes
  // the mask.
  class ZRunReader {
   public:
    explicit ZRunReader(const SaturatedFree& mask) : mask_(mask) {}
    uint64_t run(uint64_t x, uint64_t y, uint64_t z0) {
      const uint64_t column = ((x >> 4) << 16) | (y >> 4);
      if (column != column_ || blocks_.empty()) {
        column_ = column;
        blocks_.clear();
      }
      // within a block, the 16 z bits of (x, y) are one aligned run of a word
      const unsigned word = unsigned(((x & 15) << 2) | ((y & 15) >> 2));
      const unsigned shift = unsigned((y & 3) << 4);
      uint64_t bits = 0;
      for (uint64_t zb = z0 >> 4; zb <= std::min<uint64_t>(z0 + 63, 0xFFFF) >> 4; ++zb) {
        const Block* b = block(x, y, zb);
        if (b == nullptr) continue;
        const uint64_t run16 = ((*b)[word] >> shift) & 0xFFFF;
        const int64_t at = int64_t(zb * 16) - int64_t(z0);  // -15 .. 63
        bits |= at >= 0 ? run16 << at : run16 >> -at;
      }
      return bits;
    }

   private:
    const Block* block(uint64_t x, uint64_t y, uint64_t zb) {
      for (const auto& [z, b] : blocks_)
        if (z == zb) return b;
      const auto it = mask_.blocks_.find(blockOf(x, y, zb << 4));
      blocks_.emplace_back(zb, it == mask_.blocks_.end() ? nullptr : &it->second);
      return blocks_.back().second;
    }
    const SaturatedFree& mask_;
    uint64_t column_ = 0;
    std::vector<std::pair<uint64_t, const Block*>> blocks_;  // of column_, by z block
  };

 private:
  std::unordered_map<uint64_t, Block> blocks_;
};

}  // namespace ess
