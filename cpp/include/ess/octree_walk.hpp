#pragma once
// Leaf walks over an OcTree that threads can share: the tree is cut into subtrees at a fixed
// depth (subtreesAt), each walked depth-first in child order (walkLeaves). Walking the parts
// in order visits the leaves in OctoMap's leaf-iterator order; walking them in parallel and
// concatenating per-part results in part order gives the same order. A recursive walk is
// also some 2-3 times quicker than OctoMap's leaf iterator, which keeps an explicit stack.
#include <octomap/OcTree.h>

#include <algorithm>
#include <array>
#include <vector>

namespace ess {

struct LeafRef {
  const octomap::OcTreeNode* node;
  octomap::OcTreeKey key;  // the first finest key it covers (the lower bits clear)
  unsigned depth;          // it spans 2^(tree depth - depth) finest voxels along each axis

  int span(const octomap::OcTree& tree) const { return 1 << (tree.getTreeDepth() - depth); }
};

// Subtrees of 2^6 voxels a side: thousands in a factory hall, so threads stay busy.
constexpr unsigned kWalkSubtreeLevels = 6;

namespace detail {

inline LeafRef child(const octomap::OcTree& tree, const LeafRef& at, unsigned i) {
  LeafRef c{tree.getNodeChild(at.node, i), at.key, at.depth + 1};
  const unsigned bit = tree.getTreeDepth() - 1 - at.depth;
  for (unsigned a = 0; a < 3; ++a)
    if (i & (1u << a)) c.key[a] = octomap::key_type(c.key[a] | (1u << bit));
  return c;
}

inline void collect(const octomap::OcTree& tree, const LeafRef& at, unsigned cut,
                    std::vector<LeafRef>& out) {
  if (at.depth >= cut || !tree.nodeHasChildren(at.node)) {
    out.push_back(at);
    return;
  }
  for (unsigned i = 0; i < 8; ++i)
    if (tree.nodeChildExists(at.node, i)) collect(tree, child(tree, at, i), cut, out);
}

inline void widenBox(const octomap::OcTree& tree, const LeafRef& at, std::array<int, 3>& lo,
                     std::array<int, 3>& hi) {
  const int span = at.span(tree);
  bool inside = true;
  for (int d = 0; d < 3; ++d)
    inside = inside && int(at.key[d]) >= lo[d] && int(at.key[d]) + span - 1 <= hi[d];
  if (inside) return;  // nothing under it can widen the box
  if (!tree.nodeHasChildren(at.node)) {
    for (int d = 0; d < 3; ++d)
      lo[d] = std::min(lo[d], int(at.key[d])), hi[d] = std::max(hi[d], int(at.key[d]) + span - 1);
    return;
  }
  for (unsigned i = 0; i < 8; ++i)
    if (tree.nodeChildExists(at.node, i)) widenBox(tree, child(tree, at, i), lo, hi);
}

}  // namespace detail

// The box [lo, hi] of finest keys the tree's leaves cover; hi[0] < 0 when it has none. Exact,
// and cheap: a subtree that lies inside the box found so far is never entered, so only the
// subtrees along the box's faces are read, not the millions of leaves inside.
inline void leafKeyBox(const octomap::OcTree& tree, std::array<int, 3>& lo,
                       std::array<int, 3>& hi) {
  lo = {65535, 65535, 65535}, hi = {-1, -1, -1};
  if (tree.getRoot() != nullptr)
    detail::widenBox(tree, LeafRef{tree.getRoot(), octomap::OcTreeKey(0, 0, 0), 0}, lo, hi);
}

// The nodes at depth tree depth - kWalkSubtreeLevels, and the leaves above it, in order.
inline std::vector<LeafRef> walkParts(const octomap::OcTree& tree) {
  std::vector<LeafRef> out;
  if (tree.getRoot() == nullptr) return out;
  const unsigned depth = tree.getTreeDepth();
  const unsigned cut = depth > kWalkSubtreeLevels ? depth - kWalkSubtreeLevels : 0;
  detail::collect(tree, LeafRef{tree.getRoot(), octomap::OcTreeKey(0, 0, 0), 0}, cut, out);
  return out;
}

// visit(const LeafRef&) for every leaf under `part`, depth-first in child order.
template <class Visit>
void walkLeaves(const octomap::OcTree& tree, const LeafRef& part, Visit&& visit) {
  if (!tree.nodeHasChildren(part.node)) {
    visit(part);
    return;
  }
  for (unsigned i = 0; i < 8; ++i)
    if (tree.nodeChildExists(part.node, i)) walkLeaves(tree, detail::child(tree, part, i), visit);
}

}  // namespace ess
