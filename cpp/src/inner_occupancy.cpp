#include "ess/inner_occupancy.hpp"

#include <vector>

#include "ess/parallel.hpp"

namespace ess {
namespace {

using Node = octomap::OcTreeNode;

// OccupancyOcTreeBase::updateInnerOccupancyRecurs, node for node.
void updateBelow(octomap::OcTree& tree, Node* node, unsigned depth) {
  if (!tree.nodeHasChildren(node)) return;
  if (depth < tree.getTreeDepth())
    for (unsigned i = 0; i < 8; ++i)
      if (tree.nodeChildExists(node, i)) updateBelow(tree, tree.getNodeChild(node, i), depth + 1);
  node->updateOccupancyChildren();
}

// The nodes above `split`, once their subtrees are done.
void updateAbove(octomap::OcTree& tree, Node* node, unsigned depth, unsigned split) {
  if (depth == split || !tree.nodeHasChildren(node)) return;
  for (unsigned i = 0; i < 8; ++i)
    if (tree.nodeChildExists(node, i))
      updateAbove(tree, tree.getNodeChild(node, i), depth + 1, split);
  node->updateOccupancyChildren();
}

}  // namespace

void updateInnerOccupancy(octomap::OcTree& tree, int threads) {
  Node* root = tree.getRoot();
  if (root == nullptr || !tree.nodeHasChildren(root)) return;  // OctoMap's does nothing either
  const int nthreads = threadCount(threads);
  // Level by level, the inner nodes at `split`, until there are enough of them.
  std::vector<Node*> level{root}, next;
  unsigned split = 0;
  while (split + 2 < tree.getTreeDepth() && level.size() < kSubtreesPerThread * nthreads) {
    next.clear();
    for (Node* node : level)
      for (unsigned i = 0; i < 8; ++i)
        if (tree.nodeChildExists(node, i) && tree.nodeHasChildren(tree.getNodeChild(node, i)))
          next.push_back(tree.getNodeChild(node, i));
    if (next.empty()) break;  // only leaves below: the level above is as deep as it goes
    level.swap(next);
    ++split;
  }
#pragma omp parallel for schedule(dynamic, 1) num_threads(nthreads)
  for (size_t p = 0; p < level.size(); ++p) updateBelow(tree, level[p], split);
  updateAbove(tree, root, 0, split);
}

}  // namespace ess
