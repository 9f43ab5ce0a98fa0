#include "ess/occupancy_map.hpp"

#include <fcntl.h>
#include <octomap/AbstractOcTree.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <new>
#include <sstream>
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

// OctoMap's readers trust the file: they recurse once per inner node with no depth limit
// and go on reading past the end of the data, so a corrupt body overflows the stack or
// builds a tree out of garbage. A file is therefore read into memory and checked here first:
// the header parsed exactly as OctoMap parses it, then the node stream walked as OctoMap
// walks it (depth <= 16, every byte present, the node count the header promises). Only then
// does OctoMap parse the same bytes.
constexpr int kTreeDepth = 16;

struct TreeFile {
  std::string bytes;
  std::string id;
  bool has_size = false;  // OctoMap takes a missing "size" for 0; we refuse it
  unsigned size = 0;
  double res = 0.0;
  size_t data = 0;  // offset of the node stream
};

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error(path + ": cannot read file");
  return bytes;
}

// AbstractOcTree::readHeader of OctoMap 1.9, token for token, so the data start where
// OctoMap will look for them.
bool readHeader(std::istream& s, std::string& id, unsigned& size, double& res, bool& has_size) {
  has_size = false;
  id.clear();
  size = 0;
  res = 0.0;
  std::string token;
  bool header_read = false;
  auto skip_line = [&s] {
    char c;
    do {
      c = char(s.get());
    } while (s.good() && c != '\n');
  };
  while (s.good() && !header_read) {
    s >> token;
    if (token == "data") {
      header_read = true;
      skip_line();
    } else if (token.compare(0, 1, "#") == 0) {
      skip_line();
    } else if (token == "id") {
      s >> id;
    } else if (token == "res") {
      s >> res;
    } else if (token == "size") {
      s >> size;
      has_size = true;
    } else {
      skip_line();
    }
  }
  if (id == "1") id = "OcTree";  // OctoMap's deprecated id
  return header_read && !id.empty();
}

TreeFile parseTreeFile(const std::string& path, bool binary) {
  TreeFile f;
  f.bytes = readAll(path);
  std::istringstream s(f.bytes, std::ios::binary);
  std::string line;
  std::getline(s, line);
  const std::string magic = binary ? "# Octomap OcTree binary file" : "# Octomap OcTree file";
  const std::string what = binary ? "OctoMap binary tree (.bt)" : "OctoMap tree (.ot)";
  if (line.compare(0, magic.size(), magic) == 0) {
    if (!readHeader(s, f.id, f.size, f.res, f.has_size))
      throw std::runtime_error(path + ": not a valid " + what + ": header without id or data");
    const auto pos = s.tellg();
    f.data = pos < 0 ? f.bytes.size() : size_t(pos);
  } else if (binary && f.bytes.size() >= 16 && f.bytes.compare(0, 4, "\x03\0\0\0", 4) == 0) {
    // OctoMap's legacy binary header: int32 3, double resolution, uint32 node count.
    f.id = "OcTree";
    std::memcpy(&f.res, f.bytes.data() + 4, sizeof(double));
    std::memcpy(&f.size, f.bytes.data() + 12, sizeof(unsigned));
    f.has_size = true;
    f.data = 16;
  } else {
    throw std::runtime_error(path + ": not a valid " + what + ": first line is not '" + magic +
                             "'");
  }
  if (!(std::isfinite(f.res) && f.res > 0.0))
    throw std::runtime_error(path + ": not a valid " + what +
                             ": resolution is not a positive number");
  if (!f.has_size) throw std::runtime_error(path + ": OctoMap header has no 'size' line");
  return f;
}

// Counts the nodes of OctoMap's node stream from `pos`, as readBinaryNode (.bt: two bytes of
// 2-bit child codes per inner node) or readNodesRecurs (.ot: a float log-odds and a child
// bit mask per node) would create them; throws on missing bytes or nodes below depth 16.
class NodeStream {
 public:
  NodeStream(const TreeFile& f, const std::string& path) : f_(f), path_(path), pos_(f.data) {}

  size_t binaryTree() {
    count_ = 1;  // the root
    binaryNode(0);
    return count_;
  }
  size_t fullTree() {
    count_ = 1;
    fullNode(0);
    return count_;
  }

 private:
  const unsigned char* take(size_t n) {
    if (f_.bytes.size() - pos_ < n) fail("the data end in the middle of a node (truncated?)");
    const auto* p = reinterpret_cast<const unsigned char*>(f_.bytes.data()) + pos_;
    pos_ += n;
    return p;
  }
  [[noreturn]] void fail(const std::string& why) const {
    throw std::runtime_error(path_ + ": truncated or corrupt OctoMap tree at byte " +
                             std::to_string(pos_) + ": " + why);
  }
  void binaryNode(int depth) {
    const unsigned char* b = take(2);
    const unsigned bits = unsigned(b[0]) | unsigned(b[1]) << 8;
    bool inner[8];
    for (int i = 0; i < 8; ++i) {
      const unsigned code = (bits >> (2 * i)) & 3u;  // bit 2i: free, bit 2i+1: occupied
      inner[i] = code == 3u;
      if (code != 0u) ++count_;
      if (inner[i] && depth + 1 >= kTreeDepth) fail("an inner node below the deepest level");
    }
    for (int i = 0; i < 8; ++i)
      if (inner[i]) binaryNode(depth + 1);
  }
  void fullNode(int depth) {
    float value;
    std::memcpy(&value, take(sizeof(float)), sizeof(float));
    if (!std::isfinite(value)) fail("a node's log-odds is not a finite number");
    const unsigned children = *take(1);
    if (children != 0u && depth >= kTreeDepth) fail("a node below the deepest level");
    for (int i = 0; i < 8; ++i)
      if (children >> i & 1u) {
        ++count_;
        fullNode(depth + 1);
      }
  }

  const TreeFile& f_;
  const std::string& path_;
  size_t pos_;
  size_t count_ = 0;
};

void checkCount(const std::string& path, unsigned expected, size_t got) {
  if (got != expected)
    throw std::runtime_error(path + ": truncated or corrupt OctoMap tree (header promises " +
                             std::to_string(expected) + " nodes, the data hold " +
                             std::to_string(got) + ")");
}

OccupancyMap readChecked(const std::string& path) {
  const bool binary = endsWith(path, ".bt");
  if (!binary && !endsWith(path, ".ot"))
    throw std::runtime_error(path + ": unknown map format, expected .bt or .ot");
  const TreeFile f = parseTreeFile(path, binary);
  if (!binary && f.id != "OcTree")
    throw std::runtime_error(path + ": .ot file holds a " + f.id + ", expected an OcTree");
  if (f.size == 0) {  // an empty tree: OctoMap writes no data (and .ot would read a root)
    if (f.data < f.bytes.size())
      throw std::runtime_error(path + ": truncated or corrupt OctoMap tree (header promises 0 " +
                               "nodes, " + std::to_string(f.bytes.size() - f.data) +
                               " bytes of data follow)");
    return OccupancyMap(f.res);
  }
  NodeStream nodes(f, path);
  checkCount(path, f.size, binary ? nodes.binaryTree() : nodes.fullTree());
  std::istringstream s(f.bytes, std::ios::binary);
  QuietStderr quiet;
  if (binary) {
    auto tree = std::make_unique<octomap::OcTree>(f.res);
    if (!tree->readBinary(s))
      throw std::runtime_error(path + ": not a valid OctoMap binary tree (.bt)");
    checkCount(path, f.size, tree->size());
    return OccupancyMap(std::move(tree));
  }
  std::unique_ptr<octomap::AbstractOcTree> any(octomap::AbstractOcTree::read(s));
  auto* tree = dynamic_cast<octomap::OcTree*>(any.get());
  if (!tree) throw std::runtime_error(path + ": not a valid OctoMap tree (.ot)");
  any.release();
  std::unique_ptr<octomap::OcTree> owned(tree);
  checkCount(path, f.size, owned->size());
  return OccupancyMap(std::move(owned));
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
  try {
    return readChecked(path);
  } catch (const std::bad_alloc&) {
    throw std::runtime_error(path + ": out of memory while reading the map");
  } catch (const std::length_error&) {
    throw std::runtime_error(path + ": out of memory while reading the map");
  }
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
    saturated_.clear();  // OctoMap's own insertion: hits the mask does not follow
    tree_->insertPointCloud(cloud, toPoint(origin), max_range, lazy_eval);
  }
  return dropped;
}

void OccupancyMap::setOccupied(const PointsRef& points) {
  saturated_.clear();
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
  saturated_.clear();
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
