// Cloud insertion with the work spread over threads: the same update as OctoMap's
// insertPointCloud (free along every ray, occupied at every end point, occupied wins, each
// voxel updated once), in three steps.
//  1. The rays are walked in parallel; their keys go into per-thread bitsets over the box
//     the cloud spans, which de-duplicate them without OctoMap's single-threaded hash set
//     (a mission's LiDAR cloud walks ~13M voxels of which ~3.6M are distinct).
//  2. The bitsets are merged and read out tile by tile (16 x 16 columns of z, aligned with
//     the saturation mask's blocks and the tree's nodes), the saturated voxels masked a word
//     at a time. The bitsets are the map's scratch: zeroed as they are read, reused.
//  3. Voxels that already exist are updated in parallel (leaf values only: the tree's
//     structure does not change, so threads never touch the same memory); new voxels and
//     voxels inside pruned nodes go through OctoMap's own updateNode, one by one.
// With erase, the dynamic-object eraser (§3.4.3) rides along: occupied voxels the rays cross
// (not those holding a point of this cloud) are set free, as eraseAlongRays followed by the
// insertion would leave them, without walking the rays twice.
// Mission clouds come every 0.5 m, so this runs hundreds of times per mission.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "ess/keys.hpp"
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
constexpr uint64_t kTile = 16;  // columns per tile side: a mask block's, a level-4 node's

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

// Keys in parts (one per thread that read them out), taken as one sequence.
using KeyParts = std::vector<std::vector<uint64_t>>;

// f(key) for the keys at positions [begin, end) of the parts' concatenation.
template <class F>
void forEachKey(const KeyParts& parts, size_t begin, size_t end, F f) {
  size_t base = 0;
  for (const auto& part : parts) {
    const size_t lo = std::max(begin, base), hi = std::min(end, base + part.size());
    for (size_t i = lo; i < hi; ++i) f(part[i - base]);
    base += part.size();
  }
}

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

// The level from which a descent for key k can go on along the cached path of the previous
// key `last` (levels path[0 .. valid-1] cached): the levels both keys share; 0 when nothing
// is cached.
unsigned resumeDepth(const OcTreeKey& k, const OcTreeKey& last, unsigned valid, unsigned depth) {
  if (valid == 0) return 0;
  const unsigned diff = unsigned((k[0] ^ last[0]) | (k[1] ^ last[1]) | (k[2] ^ last[2]));
  const unsigned shared = diff ? depth - (32 - __builtin_clz(diff)) : depth;
  return std::min(shared, valid - 1);
}

// Finds the leaf of a key at the finest depth, reusing the path of the previous key: keys in
// tile order share most of it, so a lookup descends a level or two, not sixteen.
class LeafFinder {
 public:
  explicit LeafFinder(const octomap::OcTree& tree) : tree_(tree), depth_(tree.getTreeDepth()) {}

  // nullptr when the voxel does not exist at the finest depth (new, or inside a pruned node).
  OcTreeNode* find(const OcTreeKey& k) {
    unsigned d = resumeDepth(k, last_, valid_, depth_);
    if (valid_ == 0) {
      path_[0] = tree_.getRoot();
      if (path_[0] == nullptr) return nullptr;
    }
    last_ = k;
    for (; d < depth_; ++d) {
      const unsigned child = octomap::computeChildIdx(k, int(depth_ - 1 - d));
      if (!tree_.nodeChildExists(path_[d], child)) {
        valid_ = d + 1;
        return nullptr;
      }
      path_[d + 1] = const_cast<OcTreeNode*>(tree_.getNodeChild(path_[d], child));
    }
    valid_ = depth_ + 1;
    return path_[depth_];
  }

 private:
  const octomap::OcTree& tree_;
  const unsigned depth_;
  OcTreeNode* path_[17] = {};
  OcTreeKey last_;
  unsigned valid_ = 0;  // path_[0 .. valid_-1] belong to last_
};

// OctoMap counts its nodes in a protected member that createNodeChild bumps, so threads that
// create nodes in disjoint subtrees at once would race on it. They create them here instead,
// as OctoMap's allocNodeChildren and createNodeChild do but without the count, and the count
// is added once after them. The members are reached as a derived class may name them.
struct TreeAccess : octomap::OcTree {
  static void addNodes(octomap::OcTree& tree, size_t created) {
    tree.*(&TreeAccess::tree_size) += created;
    if (created > 0) tree.*(&TreeAccess::size_changed) = true;
  }
};
struct NodeAccess : OcTreeNode {
  static OcTreeNode* newChild(OcTreeNode* node, unsigned i) {
    octomap::AbstractOcTreeNode**& children = node->*(&NodeAccess::children);
    if (children == nullptr) {
      children = new octomap::AbstractOcTreeNode*[8];
      std::fill_n(children, 8, nullptr);
    }
    OcTreeNode* child = new OcTreeNode();
    children[i] = child;
    return child;
  }
};

// What LeafMaker::update did with a key.
enum class Outcome { kUpdated, kUnchanged, kErased, kBlocked };

// OctoMap's updateNode(key, hit, lazy_eval = true) for keys in tile order, reusing the
// previous key's path: keys without a finest leaf (new voxels, voxels inside pruned nodes)
// cost an allocation each, not two descents from the root (search, then the recursion).
// The same tree results: a pruned leaf on the way is expanded unless the update's early
// abort holds there (clamped the update's way), missing children are created, and the leaf
// gets the update. With erase (misses only), a voxel inside a pruned occupied node is set to
// the clamping minimum instead, as setNodeValue(key, min, lazy_eval = true) does (the
// dynamic-object eraser). Nodes are never deleted here, so the cached path stays valid.
//
// owned_depth > 0: a thread's maker, in the subtrees below that depth which only its keys
// reach. It creates and expands nodes there only, without OctoMap's count (added up by the
// caller, created()); a key that needs a change higher up is kBlocked, left for a serial maker.
class LeafMaker {
 public:
  LeafMaker(octomap::OcTree& tree, bool hit, bool erase, unsigned owned_depth = 0)
      : tree_(tree),
        depth_(tree.getTreeDepth()),
        owned_depth_(owned_depth),
        hit_(hit),
        erase_(erase && !hit),
        update_(hit ? tree.getProbHitLog() : tree.getProbMissLog()) {}

  // leaf: the updated (or erased) leaf, or the pruned node holding k when nothing changed.
  Outcome update(const OcTreeKey& k, OcTreeNode*& leaf) {
    if (tree_.getRoot() == nullptr) {  // an empty tree: OctoMap creates the root
      if (owned_depth_ > 0) return Outcome::kBlocked;
      valid_ = 0;
      leaf = tree_.updateNode(k, hit_, true);
      return Outcome::kUpdated;
    }
    unsigned d = resumeDepth(k, last_, valid_, depth_);
    if (valid_ == 0) path_[0] = tree_.getRoot();
    last_ = k;
    bool created = false;
    for (; d < depth_; ++d) {
      OcTreeNode* node = path_[d];
      const unsigned child = octomap::computeChildIdx(k, int(depth_ - 1 - d));
      if (!tree_.nodeChildExists(node, child)) {
        if (d < owned_depth_) {
          valid_ = d + 1;
          return Outcome::kBlocked;
        }
        if (!created && !tree_.nodeHasChildren(node)) {  // a pruned leaf holding k
          const float v = node->getLogOdds();
          if (erase_ && tree_.isNodeOccupied(node)) return erase(k, d);
          if (hit_ ? v >= tree_.getClampingThresMaxLog() : v <= tree_.getClampingThresMinLog()) {
            valid_ = d + 1;
            leaf = node;
            return Outcome::kUnchanged;  // the early abort
          }
          expand(node);
        } else {
          newChild(node, child);
          created = true;
        }
      }
      path_[d + 1] = tree_.getNodeChild(node, child);
    }
    valid_ = depth_ + 1;
    leaf = path_[depth_];
    if (erase_ && !created && tree_.isNodeOccupied(leaf)) {  // a copy of an expanded node
      leaf->setLogOdds(tree_.getClampingThresMinLog());
      return Outcome::kErased;
    }
    tree_.updateNodeLogOdds(leaf, update_);
    return Outcome::kUpdated;
  }
  size_t created() const { return created_; }

 private:
  // The pruned occupied node path_[d] expanded down to k's leaf, which is set free.
  Outcome erase(const OcTreeKey& k, unsigned d) {
    for (; d < depth_; ++d) {
      expand(path_[d]);
      path_[d + 1] = tree_.getNodeChild(path_[d], octomap::computeChildIdx(k, int(depth_ - 1 - d)));
    }
    valid_ = depth_ + 1;
    path_[depth_]->setLogOdds(tree_.getClampingThresMinLog());
    return Outcome::kErased;
  }
  void newChild(OcTreeNode* node, unsigned i) {
    if (owned_depth_ == 0) {
      tree_.createNodeChild(node, i);
    } else {
      NodeAccess::newChild(node, i);
      ++created_;
    }
  }
  void expand(OcTreeNode* node) {  // OctoMap's expandNode
    for (unsigned i = 0; i < 8; ++i) {
      newChild(node, i);
      tree_.getNodeChild(node, i)->copyData(*node);
    }
  }

  octomap::OcTree& tree_;
  const unsigned depth_, owned_depth_;
  const bool hit_, erase_;
  const float update_;
  OcTreeNode* path_[17] = {};
  OcTreeKey last_;
  unsigned valid_ = 0;  // path_[0 .. valid_-1] belong to last_
  size_t created_ = 0;
};

// The tile (kTile x kTile columns) of a packed key: the subtree below depth 12 that holds it.
uint64_t tileOf(uint64_t p) { return ((p >> (32 + 4)) << 12) | ((p >> (16 + 4)) & 0xFFF); }
static_assert(kTile == 16, "tileOf and the owned depth assume tiles of 16 x 16 columns");

// `chunks` + 1 positions in the parts' concatenation (tile order): about equal shares, each
// start moved on to where a tile begins, so no tile (no subtree below depth 12) is shared.
std::vector<size_t> tileChunks(const KeyParts& parts, int chunks) {
  size_t n = 0;
  for (const auto& part : parts) n += part.size();
  auto at = [&](size_t i) {
    for (const auto& part : parts) {
      if (i < part.size()) return part[i];
      i -= part.size();
    }
    return uint64_t(0);
  };
  std::vector<size_t> bounds{0};
  for (int c = 1; c < chunks; ++c) {
    size_t b = std::max(bounds.back(), n * size_t(c) / size_t(chunks));
    while (b > 0 && b < n && tileOf(at(b)) == tileOf(at(b - 1))) ++b;
    bounds.push_back(b);
  }
  bounds.push_back(n);
  return bounds;
}

// One hit or miss for every key (distinct; the parts one after the other): existing leaves in
// parallel, then new voxels and voxels inside pruned nodes (LeafMaker) in parallel when the
// keys come tile by tile (tiled), tile by tile, and serially what that leaves.
// erase (misses only): an occupied voxel is set free at once (the dynamic-object eraser).
// Keys of voxels that end at the clamping minimum are added to `saturated` (misses only).
// Returns how many voxels were erased.
size_t applyUpdates(octomap::OcTree& tree, const KeyParts& keys, bool tiled, bool hit, bool erase,
                    int threads, std::vector<uint64_t>& saturated) {
  const float update = hit ? tree.getProbHitLog() : tree.getProbMissLog();
  const float clamp_min = tree.getClampingThresMinLog();
  const float clamp_max = tree.getClampingThresMaxLog();
  const float occupied = tree.getOccupancyThresLog();
  erase = erase && !hit;
  size_t n = 0;
  for (const auto& part : keys) n += part.size();
  KeyParts deferred(threads), blocked(threads), reached(threads);
  size_t erased = 0;
#pragma omp parallel num_threads(threads) reduction(+ : erased)
  {
    LeafFinder finder(tree);
#pragma omp for schedule(static)  // chunk c to thread c: deferred[] follow each other in order
    for (int c = 0; c < threads; ++c) {
      std::vector<uint64_t>& later = deferred[c];
      std::vector<uint64_t>& at_min = reached[c];
      forEachKey(keys, n * c / threads, n * (c + 1) / threads, [&](const uint64_t key) {
        OcTreeNode* leaf = finder.find(unpackKey(key));
        if (leaf == nullptr) {
          later.push_back(key);
          return;
        }
        const float value = leaf->getLogOdds();
        if (erase && value > occupied) {
          leaf->setLogOdds(clamp_min);
          at_min.push_back(key);
          ++erased;
          return;
        }
        // OctoMap's early abort: a clamped voxel does not move further the same way.
        if (hit ? value >= clamp_max : value <= clamp_min) {
          if (!hit) at_min.push_back(key);  // at the minimum, but not in the mask yet
          return;
        }
        tree.updateNodeLogOdds(leaf, update);
        if (!hit && leaf->getLogOdds() <= clamp_min) at_min.push_back(key);
      });
    }
  }
  // One key through a maker: its erasure or minimum noted; false when it was blocked.
  auto make = [&](LeafMaker& maker, uint64_t key, std::vector<uint64_t>& at_min, size_t& count) {
    OcTreeNode* leaf = nullptr;
    const Outcome outcome = maker.update(unpackKey(key), leaf);
    if (outcome == Outcome::kBlocked) return false;
    if (outcome == Outcome::kErased) {
      ++count;
      at_min.push_back(key);
    } else if (!hit && leaf->getLogOdds() <= clamp_min) {
      at_min.push_back(key);
    }
    return true;
  };
  if (tiled && threads > 1 && tree.getRoot() != nullptr) {
    const std::vector<size_t> bounds = tileChunks(deferred, threads);
    size_t created = 0;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : erased, created)
    for (int c = 0; c < threads; ++c) {
      LeafMaker maker(tree, hit, erase, tree.getTreeDepth() - 4);
      std::vector<uint64_t>& at_min = reached[c];
      forEachKey(deferred, bounds[c], bounds[c + 1], [&](const uint64_t key) {
        if (!make(maker, key, at_min, erased)) blocked[c].push_back(key);
      });
      created += maker.created();
    }
    TreeAccess::addNodes(tree, created);
  } else {
    blocked.swap(deferred);
  }
  LeafMaker maker(tree, hit, erase);  // what is left, in order
  for (const auto& part : blocked)
    for (const uint64_t key : part) make(maker, key, saturated, erased);
  for (const auto& part : reached) saturated.insert(saturated.end(), part.begin(), part.end());
  return erased;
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
                                                   int threads, bool erase) {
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
  stats.erased = applyUpdates(tree, free, done, false, erase, n, at_min);
  applyUpdates(tree, occupied, done, true, false, n, unused);
  for (const uint64_t p : at_min) saturated_.set(unpackKey(p));
  for (const auto& part : occupied)
    for (const uint64_t p : part) saturated_.reset(unpackKey(p));  // hits raise them
  size_t keys = 0;
  for (const auto& part : free) keys += part.capacity();
  if (box.words() > kKeptScratchWords || keys > kKeptScratchKeys) scratch_ = InsertScratch{};
  return stats;
}

}  // namespace ess
