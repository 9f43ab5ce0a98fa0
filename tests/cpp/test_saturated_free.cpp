// SaturatedFree's word reader against its own bits, one key at a time: a run of 64 voxels
// along z read at once, from any z (aligned to a block or not, near the end of the key space).
#include <gtest/gtest.h>

#include <random>
#include <set>
#include <tuple>

#include "ess/saturated_free.hpp"

using ess::SaturatedFree;

namespace {

using Key = std::tuple<unsigned, unsigned, unsigned>;

uint64_t expectedRun(const std::set<Key>& set, unsigned x, unsigned y, unsigned z0) {
  uint64_t bits = 0;
  for (unsigned i = 0; i < 64 && z0 + i <= 0xFFFF; ++i)
    if (set.count({x, y, z0 + i})) bits |= uint64_t(1) << i;
  return bits;
}

}  // namespace

TEST(SaturatedFree, ZRunsEqualTheBitsOneByOne) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<unsigned> xy(32760, 32800), z(32700, 32900), top(65400, 65535);
  SaturatedFree mask;
  std::set<Key> set;
  for (int i = 0; i < 20000; ++i) {
    const Key k{xy(rng), xy(rng), i % 4 == 0 ? top(rng) : z(rng)};
    set.insert(k);
    mask.set(octomap::OcTreeKey(std::get<0>(k), std::get<1>(k), std::get<2>(k)));
  }
  for (int i = 0; i < 3000; ++i) {  // some bits reset again
    const Key k{xy(rng), xy(rng), z(rng)};
    set.erase(k);
    mask.reset(octomap::OcTreeKey(std::get<0>(k), std::get<1>(k), std::get<2>(k)));
  }
  SaturatedFree::ZRunReader reader(mask);
  size_t runs = 0, set_bits = 0;
  for (unsigned x = 32758; x < 32802; x += 3)
    for (unsigned y = 32758; y < 32802; ++y)
      for (unsigned z0 : {32640u, 32700u, 32701u, 32767u, 32768u, 32850u, 65400u, 65500u, 65535u}) {
        const uint64_t run = reader.run(x, y, z0);
        ASSERT_EQ(run, expectedRun(set, x, y, z0)) << x << " " << y << " " << z0;
        set_bits += size_t(__builtin_popcountll(run));
        ++runs;
      }
  EXPECT_GT(set_bits, runs);  // the runs are not all empty
}

TEST(SaturatedFree, ZRunOfAnEmptyMaskIsZero) {
  const SaturatedFree mask;
  SaturatedFree::ZRunReader reader(mask);
  EXPECT_EQ(reader.run(100, 200, 300), 0u);
  EXPECT_EQ(reader.run(0, 0, 0), 0u);
}
