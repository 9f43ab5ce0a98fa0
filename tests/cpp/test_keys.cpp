// keys.hpp against octomap::OcTree's own coordToKey / coordToKeyChecked / keyToCoord, on
// voxel borders (computed several ways, with their float and double neighbours), the ends of
// the key range and random coordinates, at several resolutions.
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "ess/keys.hpp"

using ess::KeySpace;

namespace {

const double kResolutions[] = {0.1, 0.05, 0.02, 0.2, 0.25, 0.15, 0.07, 1.0 / 3.0};

void addNear(std::vector<double>& out, double x) {
  const double inf = std::numeric_limits<double>::infinity();
  const float f = float(x), inff = std::numeric_limits<float>::infinity();
  out.insert(out.end(), {x, std::nextafter(x, -inf), std::nextafter(x, inf), double(f),
                         double(std::nextafter(f, -inff)), double(std::nextafter(f, inff))});
}

// Coordinates whose key a rounding slip would change. All finite and within ±2^31 voxels,
// where OctoMap's own arithmetic is defined.
std::vector<double> probes(double res, std::mt19937& rng) {
  std::vector<double> c = {0.0, -0.0};
  for (int k = -400; k <= 400; ++k) {
    addNear(c, k * res);          // a border as a product...
    addNear(c, k / (1.0 / res));  // ...and as a quotient
    addNear(c, (k + 0.5) * res);  // a centre
  }
  for (int k : {-40000, -32769, -32768, -32767, 32766, 32767, 32768, 32769, 40000, 1000000})
    addNear(c, k * res);
  std::uniform_real_distribution<double> wide(-40000 * res, 40000 * res), near(-30.0, 30.0);
  for (int i = 0; i < 20000; ++i) c.push_back(wide(rng)), c.push_back(near(rng));
  return c;
}

bool sameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

TEST(Keys, CoordToKeyAsOcTree) {
  std::mt19937 rng(7);
  for (const double res : kResolutions) {
    const octomap::OcTree tree(res);
    const KeySpace keys(res);
    ASSERT_EQ(keys.resolution(), tree.getResolution());
    size_t mismatches = 0, refused = 0, quotient_differs = 0;
    const std::vector<double> coords = probes(res, rng);
    const size_t n = coords.size();
    for (const double c : coords) {
      octomap::key_type ours = 0, theirs = 0;
      const bool ok_ours = keys.coordToKeyChecked(c, ours);
      const bool ok_theirs = tree.coordToKeyChecked(c, theirs);
      refused += !ok_theirs;
      if (ok_ours != ok_theirs || (ok_theirs && ours != theirs)) ++mismatches;
      // The unchecked key, wrapped to 16 bits as OctoMap's key_type wraps it.
      if (octomap::key_type(keys.coordToKeyUnchecked(c)) != tree.coordToKey(c)) ++mismatches;
      if (int(std::floor(keys.toUnits(c))) + ess::kKeyCenter != keys.coordToKeyUnchecked(c))
        ++mismatches;
      // Where dividing by the resolution would give another key: the probes reach them.
      quotient_differs += std::floor(c / res) != std::floor(keys.toUnits(c));
    }
    EXPECT_EQ(mismatches, 0u) << "resolution " << res;
    EXPECT_GT(refused, 10u) << "resolution " << res;  // the ends of the key range are probed
    // A slip to c / res would show at these.
    if (res == 0.1 || res == 0.05 || res == 0.02) {
      EXPECT_GT(quotient_differs, 0u) << "resolution " << res;
    }
    std::printf("[ %g ] probes %zu refused %zu key by quotient differs %zu\n", res, n, refused,
                quotient_differs);
  }
}

TEST(Keys, PointsAsOcTree) {
  std::mt19937 rng(11);
  for (const double res : kResolutions) {
    const octomap::OcTree tree(res);
    const KeySpace keys(res);
    const std::vector<double> c = probes(res, rng);
    std::uniform_int_distribution<size_t> pick(0, c.size() - 1);
    size_t mismatches = 0;
    for (int i = 0; i < 20000; ++i) {
      const double x = c[pick(rng)], y = c[pick(rng)], z = c[pick(rng)];
      octomap::OcTreeKey ours, theirs;
      // Doubles as they are, and as a float point3d (widened back to double, as OctoMap does).
      bool a = keys.coordToKeyChecked(x, y, z, ours), b = tree.coordToKeyChecked(x, y, z, theirs);
      if (a != b || (b && ours != theirs)) ++mismatches;
      const octomap::point3d p{float(x), float(y), float(z)};
      a = keys.coordToKeyChecked(p, ours), b = tree.coordToKeyChecked(p, theirs);
      if (a != b || (b && ours != theirs)) ++mismatches;
    }
    EXPECT_EQ(mismatches, 0u) << "resolution " << res;
  }
}

TEST(Keys, RefusesNonFiniteAndHugeCoordinates) {
  const KeySpace keys(0.1);
  const double inf = std::numeric_limits<double>::infinity();
  octomap::key_type k = 123;
  for (const double c : {std::nan(""), inf, -inf, 1e300, -1e300, 3276.8, -3276.8 - 1e-9})
    EXPECT_FALSE(keys.coordToKeyChecked(c, k)) << c;
  EXPECT_EQ(k, 123);  // left untouched

  EXPECT_TRUE(keys.coordToKeyChecked(-3276.8, k));  // the lowest voxel's border
  EXPECT_EQ(k, 0);
  EXPECT_TRUE(keys.coordToKeyChecked(3276.75, k));  // the highest voxel's centre
  EXPECT_EQ(k, ess::kKeyMax);
  octomap::OcTreeKey key;
  EXPECT_FALSE(keys.coordToKeyChecked(octomap::point3d(0.f, NAN, 0.f), key));
  // 0.3 at 0.1: 0.3 / 0.1 = 2.9999999999999996, but 0.3 * (1 / 0.1) = 3 (OctoMap's).
  ASSERT_TRUE(keys.coordToKeyChecked(0.3, k));
  EXPECT_EQ(k, ess::kKeyCenter + 3);
}

TEST(Keys, KeyToCoordAsOcTreeForEveryKey) {
  for (const double res : kResolutions) {
    const octomap::OcTree tree(res);
    const KeySpace keys(res);
    size_t mismatches = 0;
    for (int k = 0; k <= ess::kKeyMax; ++k) {
      const octomap::key_type key(k);
      if (!sameBits(keys.keyToCoord(key), tree.keyToCoord(key))) ++mismatches;
      const octomap::OcTreeKey key3(key, octomap::key_type(ess::kKeyMax - k),
                                    octomap::key_type(k / 2));
      const octomap::point3d a = keys.keyToCoord(key3), b = tree.keyToCoord(key3);
      if (a.x() != b.x() || a.y() != b.y() || a.z() != b.z()) ++mismatches;
      // A centre maps back to its own key.
      octomap::key_type back;
      if (!keys.coordToKeyChecked(keys.keyToCoord(key), back) || back != key) ++mismatches;
    }
    EXPECT_EQ(mismatches, 0u) << "resolution " << res;
  }
}

TEST(Keys, PackedKeysSortByXThenYThenZ) {
  const octomap::OcTreeKey a(1, 65535, 65535), b(2, 0, 0), c(2, 0, 1);
  EXPECT_LT(ess::packKey(a), ess::packKey(b));
  EXPECT_LT(ess::packKey(b), ess::packKey(c));
  EXPECT_EQ(ess::unpackKey(ess::packKey(a)), a);
  EXPECT_EQ(ess::unpackKey(ess::packKey(c)), c);
}
