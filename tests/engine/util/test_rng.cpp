// engine/util/rng: the two named seedings of the one generator.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <vector>

#include "engine/util/rng.hpp"

using namespace ss;

namespace {

std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

}  // namespace

TEST(RngSeeding, DesignSeedingStartsOneSplitmixStepFurther) {
  // splitmix64(0) yields e220a8397b1dcdaf, 6e789e6aa1b965f4, 06c45d188009454f, f88bb8a8724c81ec
  // (the published sequence). for_scene(0) takes words 1-4, for_design(0) words 2-5, so the
  // first xoshiro256** output, rotl(s[1] * 5, 7) * 9, uses word 2 and word 3 respectively.
  EXPECT_EQ(Rng::for_scene(0).next(), rotl(0x6e789e6aa1b965f4ULL * 5, 7) * 9);
  EXPECT_EQ(Rng::for_design(0).next(), rotl(0x06c45d188009454fULL * 5, 7) * 9);
}

TEST(RngSeeding, TheTwoSeedingsDifferAndDesignIsSceneOfSeedPlusGolden) {
  for (std::uint64_t seed : {0ULL, 1ULL, 42ULL, 0xffffffffffffffffULL}) {
    EXPECT_NE(Rng::for_scene(seed).next(), Rng::for_design(seed).next()) << seed;
    Rng design = Rng::for_design(seed), shifted = Rng::for_scene(seed + kSplitmixGolden);
    for (int i = 0; i < 100; ++i) EXPECT_EQ(design.next(), shifted.next()) << seed;
  }
}

TEST(RngSeeding, ShuffleIsAPermutationFixedByTheSeed) {
  std::vector<int> a(50), b(50);
  std::iota(a.begin(), a.end(), 0);
  b = a;
  Rng ra = Rng::for_design(7), rb = Rng::for_design(7);
  ra.shuffle(a);
  rb.shuffle(b);
  EXPECT_EQ(a, b);
  std::vector<int> sorted = a;
  std::sort(sorted.begin(), sorted.end());
  std::vector<int> expected(50);
  std::iota(expected.begin(), expected.end(), 0);
  EXPECT_EQ(sorted, expected);
  EXPECT_NE(a, expected);  // 50! orderings: the identity would be a broken shuffle
}

TEST(RngSeeding, BelowStaysInRange) {
  Rng r = Rng::for_design(3);
  for (std::uint64_t n : {1ULL, 2ULL, 3ULL, 1000ULL, (1ULL << 63) + 1})
    for (int i = 0; i < 200; ++i) EXPECT_LT(r.below(n), n);
}
