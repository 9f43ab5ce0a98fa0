// OccupancyMap on generated clouds and on real OctoMap files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <utility>

#include "ess/occupancy_map.hpp"

using ess::OccupancyMap;
using ess::Points;

namespace {

std::string dataFile(const std::string& name) {
  return std::string(ESS_DATA_DIR) + "/real/octomap/" + name;
}

bool exists(const std::string& path) { return std::ifstream(path).good(); }

}  // namespace

TEST(OccupancyMap, InsertCloudMarksEndpointsOccupiedAndRayFree) {
  OccupancyMap map(0.1);
  Points cloud(2, 3);
  cloud << 2.05, 0.05, 0.05, std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0;
  const size_t dropped = map.insertPointCloud(cloud, Eigen::Vector3d(0.05, 0.05, 0.05));
  EXPECT_EQ(dropped, 1u);
  Points q(3, 3);
  q << 2.05, 0.05, 0.05,  // the end point
      1.05, 0.05, 0.05,   // on the ray
      0.05, 1.05, 0.05;   // never seen
  const auto s = map.states(q);
  EXPECT_EQ(s[0], ess::kOccupied);
  EXPECT_EQ(s[1], ess::kFree);
  EXPECT_EQ(s[2], ess::kUnknown);
  EXPECT_EQ(map.occupiedCenters().rows(), 1);
  EXPECT_EQ(map.freeCenters().rows(), 20);  // voxels 0..19 along x
}

TEST(OccupancyMap, MaxRangeLimitsFreeSpace) {
  OccupancyMap map(0.1);
  Points cloud(1, 3);
  cloud << 5.05, 0.05, 0.05;
  map.insertPointCloud(cloud, Eigen::Vector3d(0.05, 0.05, 0.05), 1.0);
  Points q(2, 3);
  q << 5.05, 0.05, 0.05, 0.55, 0.05, 0.05;
  const auto s = map.states(q);
  EXPECT_EQ(s[0], ess::kUnknown);  // beyond max range: not marked occupied
  EXPECT_EQ(s[1], ess::kFree);
}

TEST(OccupancyMap, PrunedNodesExpandToFinestVoxels) {
  OccupancyMap map(0.1);
  Points block(8, 3);
  int i = 0;
  for (int x = 0; x < 2; ++x)
    for (int y = 0; y < 2; ++y)
      for (int z = 0; z < 2; ++z) block.row(i++) << 0.05 + 0.1 * x, 0.05 + 0.1 * y, 0.05 + 0.1 * z;
  map.setOccupied(block);
  map.tree().prune();
  EXPECT_EQ(map.numLeafNodes(), 1u);  // one pruned node at depth 15
  EXPECT_EQ(map.occupiedCenters().rows(), 8);
  const auto [lo, hi] = map.bounds();
  EXPECT_NEAR(lo.x(), 0.0, 1e-6);
  EXPECT_NEAR(hi.z(), 0.2, 1e-6);
}

TEST(OccupancyMap, WriteAndReadBackBothFormats) {
  OccupancyMap map(0.05);
  Points pts(3, 3);
  pts << 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, -1.0, -2.0, 0.5;
  map.setOccupied(pts);
  for (const std::string ext : {".bt", ".ot"}) {
    const std::string path = testing::TempDir() + "/ess_map" + ext;
    map.write(path);
    const OccupancyMap back = OccupancyMap::read(path);
    EXPECT_DOUBLE_EQ(back.resolution(), 0.05);
    EXPECT_EQ(back.occupiedCenters().rows(), 3) << ext;
    std::remove(path.c_str());
  }
}

TEST(OccupancyMap, CorruptOrMissingFileThrows) {
  EXPECT_THROW(OccupancyMap::read("/nonexistent/map.bt"), std::runtime_error);
  const std::string path = testing::TempDir() + "/corrupt.bt";
  std::ofstream(path) << "# Octomap OcTree binary file\nid OcTree\nres x\ndata\nxx";
  EXPECT_THROW(OccupancyMap::read(path), std::runtime_error);
  std::remove(path.c_str());
}

TEST(OccupancyMap, TruncatedRealFileThrows) {
  const std::string path = dataFile("geb079.bt");
  if (!exists(path)) GTEST_SKIP() << "real data absent: " << path;
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string cut = testing::TempDir() + "/truncated.bt";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_THROW(OccupancyMap::read(cut), std::runtime_error);
  std::remove(cut.c_str());
}

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void spit(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// A small map written in `ext`: its bytes, and the offset where its node data start.
std::pair<std::string, size_t> smallMapFile(const std::string& ext) {
  OccupancyMap map(0.2);
  Points pts(40, 3);
  for (int i = 0; i < 40; ++i) pts.row(i) << 0.1 * i, -0.07 * i, 0.05 * (i % 7);
  map.setOccupied(pts);
  const std::string path = testing::TempDir() + "/ess_small" + ext;
  map.write(path);
  std::string bytes = slurp(path);
  std::remove(path.c_str());
  return {bytes, bytes.find("data\n") + 5};
}

}  // namespace

TEST(OccupancyMap, CorruptNodeDataIsRefusedBeforeOctoMapParsesIt) {
  // OctoMap recurses once per inner node without a depth limit: 0xFF bytes (every child an
  // inner node) overflowed the stack; a truncated .ot was accepted with garbage nodes.
  for (const std::string ext : {".bt", ".ot"}) {
    const auto [bytes, data] = smallMapFile(ext);
    const std::string path = testing::TempDir() + "/ess_corrupt" + ext;
    spit(path, bytes.substr(0, data) + std::string(400000, '\xff'));
    EXPECT_THROW(OccupancyMap::read(path), std::runtime_error) << ext;
    spit(path, bytes.substr(0, data + (bytes.size() - data) / 2));
    EXPECT_THROW(OccupancyMap::read(path), std::runtime_error) << ext;
    spit(path, bytes.substr(0, data));
    EXPECT_THROW(OccupancyMap::read(path), std::runtime_error) << ext;
    // Every single flipped byte: a map or a runtime_error, never a crash or another type.
    for (size_t i = 0; i < bytes.size(); ++i) {
      std::string flipped = bytes;
      flipped[i] = char(~flipped[i]);
      spit(path, flipped);
      try {
        const OccupancyMap map = OccupancyMap::read(path);
        EXPECT_GT(map.resolution(), 0.0);
      } catch (const std::runtime_error&) {
      }
    }
    std::remove(path.c_str());
  }
}

TEST(OccupancyMap, EmptyMapsAndBadResolutions) {
  for (const std::string ext : {".bt", ".ot"}) {
    const std::string path = testing::TempDir() + "/ess_empty" + ext;
    OccupancyMap(0.3).write(path);
    const OccupancyMap back = OccupancyMap::read(path);
    EXPECT_DOUBLE_EQ(back.resolution(), 0.3) << ext;
    EXPECT_EQ(back.numLeafNodes(), 0u) << ext;
    std::string bytes = slurp(path);
    bytes.replace(bytes.find("res 0.3"), 7, "res -0.3");
    spit(path, bytes);
    EXPECT_THROW(OccupancyMap::read(path), std::runtime_error) << ext;
    std::remove(path.c_str());
  }
  // OctoMap's legacy .bt header (int32 3, double res, uint32 size) with a NaN resolution.
  std::string legacy("\x03\0\0\0", 4);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  legacy.append(reinterpret_cast<const char*>(&nan), sizeof nan);
  legacy.append(std::string("\x01\0\0\0\0\0", 6));
  const std::string path = testing::TempDir() + "/ess_legacy.bt";
  spit(path, legacy);
  EXPECT_THROW(OccupancyMap::read(path), std::runtime_error);
  std::remove(path.c_str());
}

TEST(OccupancyMap, ReadsRealGeb079) {
  const std::string path = dataFile("geb079.bt");
  if (!exists(path)) GTEST_SKIP() << "real data absent: " << path;
  const OccupancyMap map = OccupancyMap::read(path);
  EXPECT_DOUBLE_EQ(map.resolution(), 0.08);
  EXPECT_GT(map.numLeafNodes(), 400000u);
  const auto [lo, hi] = map.bounds();
  EXPECT_GT(hi.x() - lo.x(), 30.0);  // a corridor building about 39 m long
  EXPECT_LT(hi.z() - lo.z(), 5.0);
}
