#include "ess/occupancy_map.hpp"

#include <fcntl.h>
#include <octomap/AbstractOcTree.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "ess/octree_walk.hpp"

namespace ess {
namespace {

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

octomap::point3d toPoint(const Eigen::Vector3d& v) {
  return octomap::point3d(float(v.x()), float(v.y()), float(v.z()));
}

// OctoMap's reader reports progress and errors on stderr; our caller reports errors itself in
// one line, so the library's chatter is silenced while a file is read.
class QuietStderr {
 public:
  QuietStderr() : saved_(dup(STDERR_FILENO)) {
    std::fflush(stderr);
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) {
      dup2(null, STDERR_FILENO);
      close(null);
    }
  }
  ~QuietStderr() {
    std::fflush(stderr);
    if (saved_ >= 0) {
      dup2(saved_, STDERR_FILENO);
      close(saved_);
    }
  }

 private:
  int saved_;
};

// The node count a .bt header promises ("size N"), or -1 when the header has none.
long headerNodeCount(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line) && line != "data") {
    if (line.rfind("size ", 0) == 0) return std::atol(line.c_str() + 5);
  }
  return -1;
}

bool finiteRow(const PointsRef& p, Eigen::Index i) {
  return std::isfinite(p(i, 0)) && std::isfinite(p(i, 1)) && std::isfinite(p(i, 2));
}

}  // namespace

OccupancyMap::OccupancyMap(double resolution) {
  if (!(resolution > 0.0)) throw std::invalid_argument("resolution must be > 0");
  tree_ = std::make_unique<octomap::OcTree>(resolution);
}

OccupancyMap::OccupancyMap(std::unique_ptr<octomap::OcTree> tree) : tree_(std::move(tree)) {}

OccupancyMap OccupancyMap::read(const std::string& path) {
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw std::runtime_error(path + ": cannot open file");
  probe.close();
  QuietStderr quiet;
  if (endsWith(path, ".bt")) {
    auto tree = std::make_unique<octomap::OcTree>(0.1);
    // readBinary prints to stderr and returns false on a corrupt header or body.
    if (!tree->readBinary(path) || tree->getResolution() <= 0.0)
      throw std::runtime_error(path + ": not a valid OctoMap binary tree (.bt)");
    // OctoMap accepts a truncated body silently; the header's node count tells.
    const long expected = headerNodeCount(path);
    if (expected < 0) throw std::runtime_error(path + ": OctoMap header has no 'size' line");
    if (long(tree->size()) != expected)
      throw std::runtime_error(
          path + ": truncated or corrupt OctoMap binary tree (header promises " +
          std::to_string(expected) + " nodes, read " + std::to_string(tree->size()) + ")");
    return OccupancyMap(std::move(tree));
  }
  if (endsWith(path, ".ot")) {
    std::unique_ptr<octomap::AbstractOcTree> any(octomap::AbstractOcTree::read(path));
    if (!any) throw std::runtime_error(path + ": not a valid OctoMap tree (.ot)");
    auto* tree = dynamic_cast<octomap::OcTree*>(any.get());
    if (!tree)
      throw std::runtime_error(path + ": .ot file holds a " + any->getTreeType() +
                               ", expected an OcTree");
    any.release();
    return OccupancyMap(std::unique_ptr<octomap::OcTree>(tree));
  }
  throw std::runtime_error(path + ": unknown map format, expected .bt or .ot");
}

void OccupancyMap::write(const std::string& path) const {
  const bool binary = endsWith(path, ".bt");
  if (!binary && !endsWith(path, ".ot"))
    throw std::runtime_error(path + ": unknown map format, expected .bt or .ot");
  const std::string tmp = path + ".tmp";
  QuietStderr quiet;  // OctoMap reports "Writing N nodes..." there
  const bool ok = binary ? tree_->writeBinaryConst(tmp) : tree_->write(tmp);
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": cannot write map");
  }
}

size_t OccupancyMap::insertPointCloud(const PointsRef& points, const Eigen::Vector3d& origin,
                                      double max_range, bool lazy_eval) {
  octomap::Pointcloud cloud;
  cloud.reserve(points.rows());
  size_t dropped = 0;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!finiteRow(points, i)) {
      ++dropped;
      continue;
    }
    cloud.push_back(float(points(i, 0)), float(points(i, 1)), float(points(i, 2)));
  }
  if (cloud.size() > 0) {
    tree_->insertPointCloud(cloud, toPoint(origin), max_range, lazy_eval);
  }
  return dropped;
}

void OccupancyMap::setOccupied(const PointsRef& points) {
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    if (finiteRow(points, i))
      tree_->setNodeValue(points(i, 0), points(i, 1), points(i, 2),
                          tree_->getClampingThresMaxLog());
}

void OccupancyMap::setFree(const PointsRef& points) {
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    if (finiteRow(points, i))
      tree_->setNodeValue(points(i, 0), points(i, 1), points(i, 2),
                          tree_->getClampingThresMinLog());
}

void OccupancyMap::setOccupiedKeys(const Keys& keys) {
  for (Eigen::Index i = 0; i < keys.rows(); ++i) {
    for (int d = 0; d < 3; ++d)
      if (keys(i, d) < 0 || keys(i, d) > 65535)
        throw std::out_of_range("key component outside 0..65535");
    octomap::OcTreeKey key(keys(i, 0), keys(i, 1), keys(i, 2));
    tree_->setNodeValue(key, tree_->getClampingThresMaxLog(), true);
  }
}

std::vector<int8_t> OccupancyMap::states(const PointsRef& points) const {
  std::vector<int8_t> out(points.rows(), kUnknown);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!finiteRow(points, i)) continue;
    octomap::OcTreeKey key;
    if (!tree_->coordToKeyChecked(points(i, 0), points(i, 1), points(i, 2), key)) continue;
    const octomap::OcTreeNode* node = tree_->search(key);
    if (node) out[i] = tree_->isNodeOccupied(node) ? kOccupied : kFree;
  }
  return out;
}

Points OccupancyMap::centers(bool occupied) const {
  // Pruned nodes stand for 8^k finest voxels; expand them so counts compare voxel for voxel.
  // Parts of the tree in parallel, concatenated in order: OctoMap's leaf order.
  const octomap::OcTree& tree = *tree_;
  const double res = tree.getResolution();
  const std::vector<LeafRef> parts = walkParts(tree);
  std::vector<std::vector<Eigen::Vector3d>> found(parts.size());
#pragma omp parallel for schedule(dynamic, 4)
  for (size_t p = 0; p < parts.size(); ++p)
    walkLeaves(tree, parts[p], [&](const LeafRef& leaf) {
      if (tree.isNodeOccupied(leaf.node) != occupied) return;
      const int n = leaf.span(tree);
      if (n == 1) {  // OctoMap's float coordinate, as its iterator gives it
        const octomap::point3d c = tree.keyToCoord(leaf.key);
        found[p].emplace_back(c.x(), c.y(), c.z());
        return;
      }
      const Eigen::Vector3d first(tree.keyToCoord(leaf.key[0]), tree.keyToCoord(leaf.key[1]),
                                  tree.keyToCoord(leaf.key[2]));
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          for (int k = 0; k < n; ++k) found[p].push_back(first + Eigen::Vector3d(i, j, k) * res);
    });
  size_t total = 0;
  for (const auto& f : found) total += f.size();
  Points result(total, 3);
  size_t row = 0;
  for (const auto& f : found)
    for (const auto& c : f) result.row(row++) = c;
  return result;
}

Points OccupancyMap::occupiedCenters() const { return centers(true); }
Points OccupancyMap::freeCenters() const { return centers(false); }

std::pair<Eigen::Vector3d, Eigen::Vector3d> OccupancyMap::bounds() const {
  const double inf = std::numeric_limits<double>::infinity();
  Eigen::Vector3d lo(inf, inf, inf), hi(-inf, -inf, -inf);
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    const auto c = it.getCoordinate();
    const double half = it.getSize() / 2.0;
    const Eigen::Vector3d p(c.x(), c.y(), c.z());
    lo = lo.cwiseMin(p - Eigen::Vector3d::Constant(half));
    hi = hi.cwiseMax(p + Eigen::Vector3d::Constant(half));
  }
  return {lo, hi};
}

bool OccupancyMap::castRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                           double max_range, bool ignore_unknown, Eigen::Vector3d& end) const {
  octomap::point3d e;
  const bool hit =
      tree_->castRay(toPoint(origin), toPoint(direction), e, ignore_unknown, max_range);
  end = Eigen::Vector3d(e.x(), e.y(), e.z());
  return hit;
}

}  // namespace ess
