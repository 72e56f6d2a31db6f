// Designs: structural properties that follow from each design's definition.

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "orchestrator/designs/full_factorial_sampler.hpp"
#include "orchestrator/designs/lhs_sampler.hpp"
#include "orchestrator/designs/morris_sampler.hpp"
#include "orchestrator/designs/oat_sampler.hpp"
#include "orchestrator/designs/sobol_sampler.hpp"
#include "orchestrator/designs/sobol_sequence.hpp"

using namespace ss::doe;

namespace {

Problem bounded(std::size_t d) {
  Problem p;
  for (std::size_t i = 0; i < d; ++i)
    p.factors.push_back({"x" + std::to_string(i), -1.0 - double(i), 2.0 + 3.0 * double(i), {}, {}});
  return p;
}

// True when each of the 2^a x 2^(k-a) elementary boxes holds exactly one of the 2^k points.
bool elementary_intervals_balanced(const Points& pts, std::size_t c0, std::size_t c1, unsigned k) {
  for (unsigned a = 0; a <= k; ++a) {
    const double n0 = std::ldexp(1.0, static_cast<int>(a)),
                 n1 = std::ldexp(1.0, static_cast<int>(k - a));
    std::set<std::pair<long, long>> cells;
    for (const auto& p : pts)
      cells.insert({long(std::floor(p[c0] * n0)), long(std::floor(p[c1] * n1))});
    if (cells.size() != pts.size()) return false;
  }
  return true;
}

bool one_per_stratum(const Points& pts, std::size_t c) {
  std::set<long> cells;
  for (const auto& p : pts) cells.insert(long(std::floor(p[c] * double(pts.size()))));
  return cells.size() == pts.size() && *cells.begin() == 0 &&
         *cells.rbegin() == long(pts.size()) - 1;
}

}  // namespace

TEST(DesignLhs, OnePointPerStratumInEveryDimensionAndInBounds) {
  const Problem p = bounded(4);
  const std::size_t n = 37;
  const Points x = lhs(p, n, 11);
  ASSERT_EQ(x.size(), n);
  for (std::size_t j = 0; j < p.dim(); ++j) {
    const auto& f = p.factors[j];
    std::set<long> strata;
    for (const auto& row : x) {
      ASSERT_GE(row[j], f.lo);
      ASSERT_LE(row[j], f.hi);
      const long s =
          std::min(long(n) - 1, long(std::floor((row[j] - f.lo) / (f.hi - f.lo) * double(n))));
      strata.insert(s);
    }
    EXPECT_EQ(strata.size(), n) << "dimension " << j;
  }
}

TEST(DesignLhs, SeedDeterminesDesign) {
  const Problem p = bounded(3);
  EXPECT_EQ(lhs(p, 20, 5), lhs(p, 20, 5));
  EXPECT_NE(lhs(p, 20, 5), lhs(p, 20, 6));
}

TEST(DesignLhs, RejectsBadBoundsNamingTheFactor) {
  Problem p = bounded(2);
  p.factors[1].hi = p.factors[1].lo;
  try {
    lhs(p, 10, 1);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("x1"), std::string::npos) << e.what();
  }
}

TEST(DesignSobolSequence, JoeKuoTableIsPrimitivePolynomialsInOrder) {
  // Checks the typed-in table: each polynomial x^s + (bits of a) + 1 is primitive over GF(2),
  // the table lists them by increasing (s, a), m_k is odd and below 2^k.
  const auto table = joe_kuo_table();
  ASSERT_EQ(table.size(), SobolSequence::kMaxDim - 1);
  auto mulmod = [](std::uint32_t x, std::uint32_t y, std::uint32_t poly, unsigned s) {
    std::uint32_t r = 0;
    for (; y; y >>= 1) {
      if (y & 1u) r ^= x;
      x <<= 1;
      if ((x >> s) & 1u) x ^= poly;
    }
    return r;
  };
  std::pair<unsigned, unsigned> prev{0, 0};
  for (const auto& row : table) {
    ASSERT_GE(row.s, 1u);
    ASSERT_LE(row.s, 10u);
    EXPECT_TRUE(std::make_pair(row.s, row.a) > prev);
    prev = {row.s, row.a};
    for (unsigned k = 0; k < row.s; ++k) {
      EXPECT_EQ(row.m[k] % 2, 1u);
      EXPECT_LT(row.m[k], 2u << k);
    }
    // Primitive: the class of x has multiplicative order exactly 2^s - 1.
    const std::uint32_t poly = (1u << row.s) | (row.a << 1) | 1u;
    const std::uint32_t order = (1u << row.s) - 1;
    // Powers of x: x^n == 1 first at n = 2^s - 1 exactly when the polynomial is primitive.
    std::uint32_t pw = 1;
    std::uint32_t n_one = 0;
    for (std::uint32_t n = 1; n <= order; ++n) {
      pw = mulmod(pw, 2, poly, row.s);
      if (pw == 1) {
        n_one = n;
        break;
      }
    }
    EXPECT_EQ(n_one, order) << "s=" << row.s << " a=" << row.a;
  }
}

TEST(DesignSobolSequence, UnscrambledFirstPointsIn2D) {
  // Gray-code order (as scipy.stats.qmc.Sobol): v1 = 1/2, v2 = (1/4, 3/4), v3 = (1/8, 5/8).
  const SobolSequence s(2);
  const Points expect = {{0, 0},         {0.5, 0.5},     {0.75, 0.25},   {0.25, 0.75},
                         {0.375, 0.375}, {0.875, 0.875}, {0.625, 0.125}, {0.125, 0.625}};
  EXPECT_EQ(s.take(8), expect);
}

TEST(DesignSobolSequence, UnscrambledPrefixesAreDyadicGridsInEveryDimension) {
  // Every 1-D projection is a (0,1)-sequence: the first 2^k points are exactly {j / 2^k}.
  const SobolSequence s(SobolSequence::kMaxDim);
  const Points x = s.take(1024);
  for (std::size_t c = 0; c < s.dim(); ++c) {
    std::set<double> v;
    for (const auto& p : x) v.insert(p[c] * 1024.0);
    ASSERT_EQ(v.size(), 1024u) << "dimension " << c;
    EXPECT_EQ(*v.begin(), 0.0);
    EXPECT_EQ(*v.rbegin(), 1023.0);
  }
}

TEST(DesignSobolSequence, ScrambledStaysInUnitCubeAndStratified) {
  const SobolSequence s(SobolSequence::kMaxDim, 12345);
  const Points x = s.take(1024);
  for (const auto& p : x)
    for (double v : p) {
      ASSERT_GE(v, 0.0);
      ASSERT_LT(v, 1.0);
    }
  // Owen scrambling keeps the net: one point per interval of 1/2^k in each dimension...
  for (unsigned k : {4u, 10u}) {
    const Points head(x.begin(), x.begin() + (1 << k));
    for (std::size_t c = 0; c < s.dim(); ++c)
      ASSERT_TRUE(one_per_stratum(head, c)) << c << " " << k;
  }
  // ... and the first two dimensions form a (0,2)-sequence: every elementary box of area 2^-k
  // holds one point, in the first 2^k points and in the next block of 2^k.
  const Points first(x.begin(), x.begin() + 256), second(x.begin() + 256, x.begin() + 512);
  EXPECT_TRUE(elementary_intervals_balanced(first, 0, 1, 8));
  EXPECT_TRUE(elementary_intervals_balanced(second, 0, 1, 8));
  // The scramble does move the points (the unscrambled prefix holds 0 exactly).
  EXPECT_NE(x, SobolSequence(SobolSequence::kMaxDim).take(1024));
}

TEST(DesignSobolSequence, SeedDeterminesScramble) {
  EXPECT_EQ(SobolSequence(5, 7).take(64), SobolSequence(5, 7).take(64));
  EXPECT_NE(SobolSequence(5, 7).take(64), SobolSequence(5, 8).take(64));
}

TEST(DesignSobolSequence, RejectsDimensionOutOfRange) {
  EXPECT_THROW(SobolSequence(0), std::invalid_argument);
  EXPECT_THROW(SobolSequence(SobolSequence::kMaxDim + 1), std::invalid_argument);
}

TEST(DesignSaltelli, LayoutHasABAndABi) {
  const Problem p = bounded(4);
  const std::size_t n = 64, d = 4;
  const SaltelliDesign s = saltelli(p, n, 3);
  ASSERT_EQ(s.points.size(), n * (d + 2));
  ASSERT_EQ(s.unit.size(), n * (d + 2));
  Points a, b;
  for (std::size_t j = 0; j < n; ++j) {
    const auto& A = s.unit[s.layout.row_a(j)];
    const auto& B = s.unit[s.layout.row_b(j)];
    a.push_back(A);
    b.push_back(B);
    for (std::size_t i = 0; i < d; ++i) {
      const auto& AB = s.unit[s.layout.row_ab(i, j)];
      for (std::size_t c = 0; c < d; ++c) EXPECT_EQ(AB[c], c == i ? B[c] : A[c]);
    }
  }
  // A and B are Sobol points (the net balance holds in every column) and differ from each other.
  for (std::size_t c = 0; c < d; ++c) {
    EXPECT_TRUE(one_per_stratum(a, c));
    EXPECT_TRUE(one_per_stratum(b, c));
  }
  EXPECT_NE(a, b);
  for (const auto& row : s.points)
    for (std::size_t c = 0; c < d; ++c) {
      EXPECT_GE(row[c], p.factors[c].lo);
      EXPECT_LE(row[c], p.factors[c].hi);
    }
  EXPECT_EQ(saltelli(p, n, 3).points, s.points);
  EXPECT_NE(saltelli(p, n, 4).points, s.points);
}

TEST(DesignMorris, TrajectoriesMoveOneFactorByDeltaOnTheGrid) {
  const Problem p = bounded(5);
  const std::size_t r = 12, lv = 4, d = 5;
  const MorrisDesign m = morris(p, r, lv, 9);
  const double delta = double(lv) / (2.0 * double(lv - 1));
  EXPECT_DOUBLE_EQ(m.delta, delta);
  ASSERT_EQ(m.unit.size(), r * (d + 1));
  ASSERT_EQ(m.points.size(), r * (d + 1));
  for (const auto& u : m.unit)
    for (double v : u) {
      const double g = v * double(lv - 1);
      EXPECT_NEAR(g, std::round(g), 1e-12);
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 1.0);
    }
  for (std::size_t t = 0; t < r; ++t) {
    std::set<std::size_t> moved;
    for (std::size_t k = 1; k <= d; ++k) {
      const auto& prev = m.unit[t * (d + 1) + k - 1];
      const auto& cur = m.unit[t * (d + 1) + k];
      std::size_t changed = 0, which = 0;
      for (std::size_t c = 0; c < d; ++c)
        if (cur[c] != prev[c]) {
          ++changed;
          which = c;
          EXPECT_NEAR(std::abs(cur[c] - prev[c]), delta, 1e-12);
          EXPECT_EQ(m.up[t][k - 1], cur[c] > prev[c]);
        }
      EXPECT_EQ(changed, 1u);
      EXPECT_EQ(m.moved[t][k - 1], which);
      moved.insert(which);
    }
    EXPECT_EQ(moved.size(), d) << "every factor moves once per trajectory";
  }
  for (std::size_t k = 0; k < m.points.size(); ++k)
    for (std::size_t c = 0; c < d; ++c)
      EXPECT_NEAR(m.points[k][c],
                  p.factors[c].lo + m.unit[k][c] * (p.factors[c].hi - p.factors[c].lo), 1e-12);
  EXPECT_EQ(morris(p, r, lv, 9).unit, m.unit);
  EXPECT_NE(morris(p, r, lv, 10).unit, m.unit);
}

TEST(DesignMorris, RejectsOddLevelCount) {
  EXPECT_THROW(morris(bounded(2), 4, 5, 1), std::invalid_argument);
  EXPECT_THROW(morris(bounded(2), 0, 4, 1), std::invalid_argument);
}

TEST(DesignFullFactorial, EveryCombinationOnce) {
  Problem p;
  p.factors = {
      {"a", 0, 0, {1, 2}, {}}, {"b", 0, 0, {10, 20, 30}, {}}, {"c", 0, 0, {-1, 0, 1, 2}, {}}};
  const Points x = full_factorial(p);
  ASSERT_EQ(x.size(), 2u * 3u * 4u);
  std::set<std::vector<double>> distinct(x.begin(), x.end());
  EXPECT_EQ(distinct.size(), x.size());
  for (double a : p.factors[0].levels)
    for (double b : p.factors[1].levels)
      for (double c : p.factors[2].levels) EXPECT_TRUE(distinct.count({a, b, c}));
  p.factors[1].levels = {10, 10};
  EXPECT_THROW(full_factorial(p), std::invalid_argument);
}

TEST(DesignOat, ReferenceFirstThenEachFactorAlone) {
  Problem p;
  // Factor a's levels include its reference value 2: that run is the reference run itself.
  p.factors = {{"a", 0, 0, {1, 2, 3}, 2.0}, {"b", 0, 0, {5, 7}, 6.0}};
  const OatDesign d = oat(p);
  ASSERT_EQ(d.points.size(), 1u + 2u + 2u);
  EXPECT_EQ(d.points[0], (std::vector<double>{2, 6}));
  EXPECT_EQ(d.varied[0], OatDesign::kReference);
  const Points expect = {{2, 6}, {1, 6}, {3, 6}, {2, 5}, {2, 7}};
  EXPECT_EQ(d.points, expect);
  EXPECT_EQ(d.varied, (std::vector<int>{-1, 0, 0, 1, 1}));
  p.factors[1].reference.reset();
  EXPECT_THROW(oat(p), std::invalid_argument);
}
