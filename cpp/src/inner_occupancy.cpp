#include "ess/inner_occupancy.hpp"

#include <vector>

#include "ess/parallel.hpp"

namespace ess {
namespace {

// OccupancyOcTreeBase::updateInnerOccupancyRecurs, node for node.
void updateBelow(octomap::OcTree& tree, octomap::OcTreeNode* node, unsigned depth) {
  if (!tree.nodeHasChildren(node)) return;
  if (depth < tree.getTreeDepth())
    for (unsigned i = 0; i < 8; ++i)
      if (tree.nodeChildExists(node, i)) updateBelow(tree, tree.getNodeChild(node, i), depth + 1);
  node->updateOccupancyChildren();
}

// The inner nodes at kSplitDepth (the roots of the threads' subtrees).
void splitNodes(octomap::OcTree& tree, octomap::OcTreeNode* node, unsigned depth,
                std::vector<octomap::OcTreeNode*>& out) {
  if (!tree.nodeHasChildren(node)) return;
  if (depth == kSplitDepth) {
    out.push_back(node);
    return;
  }
  for (unsigned i = 0; i < 8; ++i)
    if (tree.nodeChildExists(node, i)) splitNodes(tree, tree.getNodeChild(node, i), depth + 1, out);
}

// The nodes above kSplitDepth, once their subtrees are done.
void updateAbove(octomap::OcTree& tree, octomap::OcTreeNode* node, unsigned depth) {
  if (depth == kSplitDepth || !tree.nodeHasChildren(node)) return;
  for (unsigned i = 0; i < 8; ++i)
    if (tree.nodeChildExists(node, i)) updateAbove(tree, tree.getNodeChild(node, i), depth + 1);
  node->updateOccupancyChildren();
}

}  // namespace

void updateInnerOccupancy(octomap::OcTree& tree, int threads) {
  octomap::OcTreeNode* root = tree.getRoot();
  if (root == nullptr) return;
  if (tree.getTreeDepth() <= kSplitDepth) {
    tree.updateInnerOccupancy();
    return;
  }
  std::vector<octomap::OcTreeNode*> parts;
  splitNodes(tree, root, 0, parts);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threadCount(threads))
  for (size_t p = 0; p < parts.size(); ++p) updateBelow(tree, parts[p], kSplitDepth);
  updateAbove(tree, root, 0);
}

}  // namespace ess
