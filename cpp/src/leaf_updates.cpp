// The tree half of the parallel cloud insertion (leaf_updates.hpp). Threads never write the
// same memory: existing leaves get their new value in place (the tree's structure does not
// change), and new nodes are made by the one thread that owns their subtree (its tiles).
#include "ess/leaf_updates.hpp"

#include <algorithm>
#include <cstdint>
#include <vector>

#include "ess/keys.hpp"
#include "ess/parallel.hpp"
#include "ess/types.hpp"

namespace ess {
namespace {

using octomap::OcTreeKey;
using octomap::OcTreeNode;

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

// The descent of the previous key, kept for the next: keys in tile order share most of it,
// so a lookup descends a level or two, not sixteen. Nodes are never deleted while it is
// kept, so the cached nodes stay valid.
struct CachedPath {
  OcTreeNode* node[17] = {};
  OcTreeKey last;
  unsigned valid = 0;  // node[0 .. valid-1] belong to last

  // The depth from which k's descent goes on: the levels k shares with `last`, of those
  // cached; 0 (and node[0] the root) when nothing is cached.
  unsigned resume(const OcTreeKey& k, OcTreeNode* root, unsigned depth) {
    unsigned d = 0;
    if (valid == 0) {
      node[0] = root;
    } else {
      const unsigned diff = unsigned((k[0] ^ last[0]) | (k[1] ^ last[1]) | (k[2] ^ last[2]));
      d = std::min(diff ? depth - (32 - __builtin_clz(diff)) : depth, valid - 1);
    }
    last = k;
    return d;
  }
};

// Finds the leaf of a key at the finest depth along the cached path.
class LeafFinder {
 public:
  explicit LeafFinder(const octomap::OcTree& tree) : tree_(tree), depth_(tree.getTreeDepth()) {}

  // nullptr when the voxel does not exist at the finest depth (new, or inside a pruned node).
  OcTreeNode* find(const OcTreeKey& k) {
    unsigned d = path_.resume(k, const_cast<OcTreeNode*>(tree_.getRoot()), depth_);
    if (path_.node[0] == nullptr) return nullptr;
    for (; d < depth_; ++d) {
      const unsigned child = octomap::computeChildIdx(k, int(depth_ - 1 - d));
      if (!tree_.nodeChildExists(path_.node[d], child)) {
        path_.valid = d + 1;
        return nullptr;
      }
      path_.node[d + 1] = const_cast<OcTreeNode*>(tree_.getNodeChild(path_.node[d], child));
    }
    path_.valid = depth_ + 1;
    return path_.node[depth_];
  }

 private:
  const octomap::OcTree& tree_;
  const unsigned depth_;
  CachedPath path_;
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

// OctoMap's updateNode(key, hit, lazy_eval = true) for keys in tile order, along the cached
// path: keys without a finest leaf (new voxels, voxels inside pruned nodes) cost an
// allocation each, not two descents from the root (search, then the recursion).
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
  // before() then holds the voxel's state before the update.
  Outcome update(const OcTreeKey& k, OcTreeNode*& leaf) {
    before_ = kUnknown;
    if (tree_.getRoot() == nullptr) {  // an empty tree: OctoMap creates the root
      if (owned_depth_ > 0) return Outcome::kBlocked;
      path_.valid = 0;
      leaf = tree_.updateNode(k, hit_, true);
      return Outcome::kUpdated;
    }
    unsigned d = path_.resume(k, tree_.getRoot(), depth_);
    bool created = false;
    for (; d < depth_; ++d) {
      OcTreeNode* node = path_.node[d];
      const unsigned child = octomap::computeChildIdx(k, int(depth_ - 1 - d));
      if (!tree_.nodeChildExists(node, child)) {
        if (d < owned_depth_) {
          path_.valid = d + 1;
          return Outcome::kBlocked;
        }
        if (!created && !tree_.nodeHasChildren(node)) {  // a pruned leaf holding k
          const float v = node->getLogOdds();
          before_ = tree_.isNodeOccupied(node) ? kOccupied : kFree;  // its copies' state too
          if (erase_ && tree_.isNodeOccupied(node)) return erase(k, d, leaf);
          if (hit_ ? v >= tree_.getClampingThresMaxLog() : v <= tree_.getClampingThresMinLog()) {
            path_.valid = d + 1;
            leaf = node;
            return Outcome::kUnchanged;  // the early abort
          }
          expand(node);
        } else {
          newChild(node, child);
          created = true;
        }
      }
      path_.node[d + 1] = tree_.getNodeChild(node, child);
    }
    path_.valid = depth_ + 1;
    leaf = path_.node[depth_];
    if (!created && before_ == kUnknown)  // the leaf was there: neither made nor expanded
      before_ = tree_.isNodeOccupied(leaf) ? kOccupied : kFree;
    if (erase_ && !created && tree_.isNodeOccupied(leaf)) {  // a copy of an expanded node
      leaf->setLogOdds(tree_.getClampingThresMinLog());
      return Outcome::kErased;
    }
    tree_.updateNodeLogOdds(leaf, update_);
    return Outcome::kUpdated;
  }
  size_t created() const { return created_; }
  int8_t before() const { return before_; }

 private:
  // The pruned occupied node path_.node[d] expanded down to k's leaf, which is set free.
  Outcome erase(const OcTreeKey& k, unsigned d, OcTreeNode*& leaf) {
    for (; d < depth_; ++d) {
      expand(path_.node[d]);
      path_.node[d + 1] =
          tree_.getNodeChild(path_.node[d], octomap::computeChildIdx(k, int(depth_ - 1 - d)));
    }
    path_.valid = depth_ + 1;
    leaf = path_.node[depth_];
    leaf->setLogOdds(tree_.getClampingThresMinLog());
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
  CachedPath path_;
  size_t created_ = 0;
  int8_t before_ = kUnknown;  // the last update's voxel, before it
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

}  // namespace

// Existing leaves in parallel, then new voxels and voxels inside pruned nodes (LeafMaker) in
// parallel when the keys come tile by tile, tile by tile, and serially what that leaves.
size_t applyUpdates(octomap::OcTree& tree, const KeyParts& keys, bool tiled, bool hit, bool erase,
                    int threads, std::vector<uint64_t>& saturated, std::vector<uint64_t>* changes) {
  const float update = hit ? tree.getProbHitLog() : tree.getProbMissLog();
  const float clamp_min = tree.getClampingThresMinLog();
  const float clamp_max = tree.getClampingThresMaxLog();
  erase = erase && !hit;
  size_t n = 0;
  for (const auto& part : keys) n += part.size();
  KeyParts deferred(threads), blocked(threads), reached(threads), changed(threads);
  // A voxel's change of state, when the caller wants them.
  auto note = [&](std::vector<uint64_t>& out, uint64_t key, int8_t before, const OcTreeNode* leaf) {
    if (changes == nullptr) return;
    const bool now = tree.isNodeOccupied(leaf);
    if (before != (now ? kOccupied : kFree)) out.push_back(packChange(key, now));
  };
  size_t erased = 0;
#pragma omp parallel num_threads(threads) reduction(+ : erased)
  {
    LeafFinder finder(tree);
#pragma omp for schedule(static)  // chunk c to thread c: deferred[] follow each other in order
    for (int c = 0; c < threads; ++c) {
      std::vector<uint64_t>& later = deferred[c];
      std::vector<uint64_t>& at_min = reached[c];
      std::vector<uint64_t>& mine = changed[c];
      forEachKey(keys, n * c / threads, n * (c + 1) / threads, [&](const uint64_t key) {
        OcTreeNode* leaf = finder.find(unpackKey(key));
        if (leaf == nullptr) {
          later.push_back(key);
          return;
        }
        const float value = leaf->getLogOdds();
        const int8_t before = tree.isNodeOccupied(leaf) ? kOccupied : kFree;
        if (erase && before == kOccupied) {  // isNodeOccupied, as the eraser's reference
          leaf->setLogOdds(clamp_min);
          at_min.push_back(key);
          note(mine, key, before, leaf);
          ++erased;
          return;
        }
        // OctoMap's early abort: a clamped voxel does not move further the same way.
        if (hit ? value >= clamp_max : value <= clamp_min) {
          if (!hit) at_min.push_back(key);  // at the minimum, but not in the mask yet
          return;
        }
        tree.updateNodeLogOdds(leaf, update);
        note(mine, key, before, leaf);
        if (!hit && leaf->getLogOdds() <= clamp_min) at_min.push_back(key);
      });
    }
  }
  // One key through a maker: its erasure or minimum (and change) noted; false when it was
  // blocked.
  auto make = [&](LeafMaker& maker, uint64_t key, std::vector<uint64_t>& at_min, size_t& count,
                  std::vector<uint64_t>& mine) {
    OcTreeNode* leaf = nullptr;
    const Outcome outcome = maker.update(unpackKey(key), leaf);
    if (outcome == Outcome::kBlocked) return false;
    if (outcome != Outcome::kUnchanged) note(mine, key, maker.before(), leaf);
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
        if (!make(maker, key, at_min, erased, changed[c])) blocked[c].push_back(key);
      });
      created += maker.created();
    }
    TreeAccess::addNodes(tree, created);
  } else {
    blocked.swap(deferred);
  }
  LeafMaker maker(tree, hit, erase);  // what is left, in order
  for (const auto& part : blocked)
    for (const uint64_t key : part) make(maker, key, saturated, erased, changed[0]);
  for (const auto& part : reached) saturated.insert(saturated.end(), part.begin(), part.end());
  if (changes != nullptr)
    for (const auto& part : changed) changes->insert(changes->end(), part.begin(), part.end());
  return erased;
}

}  // namespace ess
