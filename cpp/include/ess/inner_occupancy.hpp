#pragma once
// OctoMap's updateInnerOccupancy spread over threads: each inner node takes the largest
// log-odds of its children, bottom up, as OccupancyOcTreeBase::updateInnerOccupancyRecurs
// does. The subtrees below a split depth are independent and go to the threads; the few
// nodes above them follow in one pass. The tree is the same as after OctoMap's call, node for
// node. A mission calls it after every batch of lazily inserted clouds and after every static
// update, on trees of tens of millions of nodes whose walk waits on memory.
#include <octomap/OcTree.h>

namespace ess {

// The split depth is the first with at least this many inner nodes per thread (a hall fills
// a handful of nodes down to depth 8, its 6.4 m nodes at 0.1 m are at depth 10).
constexpr size_t kSubtreesPerThread = 32;

void updateInnerOccupancy(octomap::OcTree& tree, int threads = 0);

}  // namespace ess
