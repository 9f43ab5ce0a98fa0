// OccupancyMap <-> bytes (checkpoints): a small header (resolution, sensor model, node count),
// then OctoMap's own node stream (as writeData writes it and readData reads it: every node's
// log-odds, unpruned).
#include <cstring>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "ess/occupancy_map.hpp"

namespace ess {
namespace {

constexpr char kMagic[] = "ESS-OCCUPANCY-MAP-1\n";
// resolution, hit, miss, threshold, clamping min, clamping max, node count
constexpr int kHeaderValues = 7;

// OcTreeBaseImpl::writeNodesRecurs, byte for byte (a node's float log-odds, then one bit per
// child that exists, depth first), into a plain buffer: OctoMap's own version makes two
// std::ostream calls per node, seconds for the tens of millions of nodes of a hall's model.
void appendNodes(const octomap::OcTree& tree, const octomap::OcTreeNode* node, std::string& out) {
  const float value = node->getValue();
  unsigned children = 0;
  for (unsigned i = 0; i < 8; ++i)
    if (tree.nodeChildExists(node, i)) children |= 1u << i;
  out.append(reinterpret_cast<const char*>(&value), sizeof(value));
  out.push_back(char(children));
  for (unsigned i = 0; i < 8; ++i)
    if (children & (1u << i)) appendNodes(tree, tree.getNodeChild(node, i), out);
}

}  // namespace

std::string OccupancyMap::toBytes() const {
  const double header[kHeaderValues] = {tree_->getResolution(),       tree_->getProbHit(),
                                        tree_->getProbMiss(),         tree_->getOccupancyThres(),
                                        tree_->getClampingThresMin(), tree_->getClampingThresMax(),
                                        double(tree_->size())};
  std::string out(kMagic, sizeof(kMagic) - 1);
  out.reserve(out.size() + sizeof(header) + tree_->size() * (sizeof(float) + 1));
  out.append(reinterpret_cast<const char*>(header), sizeof(header));
  if (tree_->getRoot() != nullptr) appendNodes(*tree_, tree_->getRoot(), out);
  return out;
}

OccupancyMap OccupancyMap::fromBytes(const std::string& bytes) {
  const size_t magic = sizeof(kMagic) - 1;
  double header[kHeaderValues];
  if (bytes.size() < magic + sizeof(header) || bytes.compare(0, magic, kMagic) != 0)
    throw std::runtime_error("not a serialised OccupancyMap");
  std::memcpy(header, bytes.data() + magic, sizeof(header));
  if (!(header[0] > 0.0)) throw std::runtime_error("serialised OccupancyMap: bad resolution");
  auto tree = std::make_unique<octomap::OcTree>(header[0]);
  tree->setProbHit(header[1]);
  tree->setProbMiss(header[2]);
  tree->setOccupancyThres(header[3]);
  tree->setClampingThresMin(header[4]);
  tree->setClampingThresMax(header[5]);
  if (header[6] > 0) {
    std::istringstream in(bytes.substr(magic + sizeof(header)), std::ios::binary);
    tree->readData(in);
    if (in.fail() || double(tree->size()) != header[6])
      throw std::runtime_error("serialised OccupancyMap: cut short or corrupt");
  }
  return OccupancyMap(std::move(tree));
}

}  // namespace ess
