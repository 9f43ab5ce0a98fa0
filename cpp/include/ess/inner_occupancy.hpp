#pragma once
// OctoMap's updateInnerOccupancy spread over threads: each inner node takes the largest
// log-odds of its children, bottom up, as OccupancyOcTreeBase::updateInnerOccupancyRecurs
// does. The subtrees below depth kSplitDepth are independent and go to the threads; the few
// nodes above them follow in one pass. The tree is the same as after OctoMap's call, node for
// node. A mission calls it after every batch of lazily inserted clouds and after every static
// update, on trees of tens of millions of nodes whose walk waits on memory.
#include <octomap/OcTree.h>

namespace ess {

constexpr unsigned kSplitDepth = 3;  // up to 512 subtrees: enough to balance two threads

void updateInnerOccupancy(octomap::OcTree& tree, int threads = 0);

}  // namespace ess
