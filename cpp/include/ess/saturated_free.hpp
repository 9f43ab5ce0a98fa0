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
// hall's mask is a few megabytes and consecutive keys (z fastest) share a block.
#include <octomap/OcTreeKey.h>

#include <array>
#include <cstdint>
#include <unordered_map>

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

  // Reads bits of keys given in raster order (packed keys, z fastest), remembering the last
  // block: one hash lookup per block run, not per key. Safe from many threads while nobody
  // writes the mask.
  class Reader {
   public:
    explicit Reader(const SaturatedFree& mask) : mask_(mask) {}
    bool test(uint64_t x, uint64_t y, uint64_t z) {
      const uint64_t b = blockOf(x, y, z);
      if (b != last_ || !looked_) {
        const auto it = mask_.blocks_.find(b);
        block_ = it == mask_.blocks_.end() ? nullptr : &it->second;
        last_ = b, looked_ = true;
      }
      if (block_ == nullptr) return false;
      const unsigned i = bitOf(x, y, z);
      return ((*block_)[i >> 6] >> (i & 63)) & 1;
    }

   private:
    const SaturatedFree& mask_;
    const Block* block_ = nullptr;
    uint64_t last_ = 0;
    bool looked_ = false;
  };

 private:
  std::unordered_map<uint64_t, Block> blocks_;
};

}  // namespace ess
