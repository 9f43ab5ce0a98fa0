// OccupancyMap <-> bytes (checkpoints): a small header (resolution, sensor model, node count),
// then OctoMap's own node stream (writeData/readData: every node's log-odds, unpruned).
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

}  // namespace

std::string OccupancyMap::toBytes() const {
  std::ostringstream out(std::ios::binary);
  out.write(kMagic, sizeof(kMagic) - 1);
  const double header[kHeaderValues] = {tree_->getResolution(),       tree_->getProbHit(),
                                        tree_->getProbMiss(),         tree_->getOccupancyThres(),
                                        tree_->getClampingThresMin(), tree_->getClampingThresMax(),
                                        double(tree_->size())};
  out.write(reinterpret_cast<const char*>(header), sizeof(header));
  if (tree_->size() > 0) tree_->writeData(out);
  if (!out) throw std::runtime_error("cannot serialise the map");
  return out.str();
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
