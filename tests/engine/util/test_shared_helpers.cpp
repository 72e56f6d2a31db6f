// engine/util's small helpers: hex check, JSON numbers, statistics, clocks.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "engine/util/clock.hpp"
#include "engine/util/hex.hpp"
#include "engine/util/json_number.hpp"
#include "engine/util/statistics.hpp"

using namespace ss;

TEST(Hex, OnlyLowercaseHexOfBoundedLengthPasses) {
  EXPECT_TRUE(is_lowercase_hex("0123456789abcdef"));
  EXPECT_TRUE(is_lowercase_hex(std::string(128, 'a')));
  EXPECT_FALSE(is_lowercase_hex(std::string(129, 'a')));
  EXPECT_TRUE(is_lowercase_hex("abc", 3));
  EXPECT_FALSE(is_lowercase_hex("abcd", 3));
  for (const char* bad : {"", "ABC", "12g", "../x", "a b", "a/b", "-1"})
    EXPECT_FALSE(is_lowercase_hex(bad)) << bad;
}

TEST(JsonNumber, NonFiniteBecomesNull) {
  EXPECT_EQ(json_number_or_null(1.5), nlohmann::json(1.5));
  EXPECT_TRUE(json_number_or_null(std::nan("")).is_null());
  EXPECT_TRUE(json_number_or_null(std::numeric_limits<double>::infinity()).is_null());
  EXPECT_TRUE(json_number_or_null(-std::numeric_limits<double>::infinity()).is_null());
}

TEST(Statistics, SampleStdevHasDivisorNMinusOne) {
  // {2, 4, 4, 4, 5, 5, 7, 9}: mean 5, squared deviations sum to 32, so s = sqrt(32 / 7).
  const std::vector<double> v = {2, 4, 4, 4, 5, 5, 7, 9};
  EXPECT_DOUBLE_EQ(mean(v), 5.0);
  EXPECT_DOUBLE_EQ(sample_stdev(v), std::sqrt(32.0 / 7.0));
  EXPECT_EQ(sample_stdev({3.0}), 0.0);
  EXPECT_EQ(sample_stdev({}), 0.0);
  EXPECT_TRUE(std::isnan(mean({})));
}

TEST(Statistics, TwoSidedZIsTheNormalQuantile) {
  // Tabulated quantiles of the standard normal distribution.
  EXPECT_NEAR(two_sided_z(0.95), 1.959963984540054, 1e-12);
  EXPECT_NEAR(two_sided_z(0.99), 2.5758293035489004, 1e-12);
  EXPECT_NEAR(two_sided_z(0.6826894921370859), 1.0, 1e-12);  // erf(1 / sqrt 2)
  for (double bad : {0.0, 1.0, -0.5, std::nan("")})
    EXPECT_THROW(two_sided_z(bad), std::invalid_argument);
}

TEST(Clock, MonotonicSecondsNeverGoBack) {
  double last = monotonic_seconds();
  for (int i = 0; i < 1000; ++i) {
    const double now = monotonic_seconds();
    EXPECT_GE(now, last);
    last = now;
  }
  // Unix time is after 2020-01-01 and agrees with its microsecond form.
  EXPECT_GT(unix_seconds(), 1577836800.0);
  EXPECT_NEAR(static_cast<double>(unix_microseconds()) * 1e-6, unix_seconds(), 5.0);
}
