// Tests for adapters/text_scanner's number fast path: ParsePlainDecimal
// against std::from_chars (the oracle) on random decimals and on every value
// of real takes, bit for bit, and what it must leave to the strict parser.
#include "adapters/text_scanner.h"

#include <gtest/gtest.h>

#include <charconv>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "adapters/mapped_file.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

uint64_t Bits(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

// A random token of the shapes motion files hold (and some they do not):
// a sign, 0-12 integer digits, a '.', 0-14 fraction digits, an exponent.
std::string RandomDecimal(std::mt19937_64& rng) {
  auto pick = [&](int n) { return static_cast<int>(rng() % n); };
  std::string t;
  if (pick(2)) t += '-';
  const int int_digits = pick(13), frac_digits = pick(15);
  for (int i = 0; i < int_digits; ++i) t += static_cast<char>('0' + pick(10));
  if (pick(4)) t += '.';
  if (t.empty() || t.back() == '.' || pick(2)) {
    for (int i = 0; i < frac_digits; ++i)
      t += static_cast<char>('0' + pick(10));
  }
  if (pick(3) == 0) {
    t += pick(2) ? 'e' : 'E';
    if (pick(2)) t += pick(2) ? '-' : '+';
    const int exp_digits = pick(4);
    for (int i = 0; i < exp_digits; ++i) t += static_cast<char>('0' + pick(3));
  }
  return t;
}

// What the fast path accepts, from_chars reads the same, to the last bit.
void ExpectSameAsFromChars(const std::string& token) {
  double fast = -12345;
  if (!ParsePlainDecimal(token, &fast)) return;
  double want = 0;
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, want);
  ASSERT_TRUE(ec == std::errc() && ptr == end) << "'" << token << "'";
  ASSERT_EQ(Bits(fast), Bits(want))
      << "'" << token << "': " << fast << " vs " << want;
}

TEST(PlainDecimal, RandomDecimalsReadAsFromCharsReadsThem) {
  std::mt19937_64 rng(20261224);
  int accepted = 0;
  constexpr int kTokens = 300000;
  for (int i = 0; i < kTokens; ++i) {
    const std::string token = RandomDecimal(rng);
    double v;
    accepted += ParsePlainDecimal(token, &v);
    ExpectSameAsFromChars(token);
    if (HasFatalFailure()) return;
  }
  // Most are plain; the rest (too many digits, exponents past 22, no digit)
  // are left to the strict parser.
  EXPECT_GT(accepted, kTokens / 2);
  EXPECT_LT(accepted, kTokens);
}

TEST(PlainDecimal, EdgesOfTheExactRange) {
  for (const char* t :
       {"0", "-0", "0.0", "-0.000", "5.", ".5", "-.5", "9007199254740992",
        "900719925474099.2", "1e22", "1e-22", "123456789e-22", "4.9e-06",
        "179.557480", "-191.061", "5.1072e-06", "-4.3199e-07", "1E+5",
        "00000012.5000"}) {
    SCOPED_TRACE(t);
    double v = -1;
    EXPECT_TRUE(ParsePlainDecimal(t, &v));
    ExpectSameAsFromChars(t);
  }
  double v = 0;
  EXPECT_TRUE(ParsePlainDecimal("-0", &v));
  EXPECT_TRUE(std::signbit(v));
}

TEST(PlainDecimal, WhatItLeavesToTheStrictParser) {
  for (const char* t : {"",
                        "-",
                        ".",
                        "-.",
                        "+1",
                        "1e",
                        "1e+",
                        "e5",
                        "1.2.3",
                        "1-2",
                        "0x10",
                        "nan",
                        "inf",
                        "-inf",
                        "1e23",
                        "1e-23",
                        "9007199254740993",
                        "12345678901234567890",
                        "1e99999",
                        "1,5",
                        " 1",
                        "1 ",
                        "0.000000000000000000000000001",
                        "1.7976931348623157"}) {
    SCOPED_TRACE(t);
    double v = 42;
    EXPECT_FALSE(ParsePlainDecimal(t, &v));
    EXPECT_EQ(v, 42);  // untouched
  }
  // Each of those the strict parser reads or explains as before.
  double v = 0;
  std::string problem;
  EXPECT_TRUE(ParseStrictDouble("+1", &v, &problem));
  EXPECT_EQ(v, 1);
  EXPECT_TRUE(ParseStrictDouble("1e23", &v, &problem));
  EXPECT_EQ(v, 1e23);
  EXPECT_TRUE(ParseStrictDouble("9007199254740993", &v, &problem));
  EXPECT_EQ(v, 9007199254740992.0);  // from_chars' rounding
  EXPECT_FALSE(ParseStrictDouble("1.2.3", &v, &problem));
  EXPECT_NE(problem.find("is not a number"), std::string::npos) << problem;
}

TEST(PlainDecimal, APrefixEndsWhereTheNumberDoes) {
  const std::string line = "-12.5 0.25\t7e-1x";
  const char* end = line.data() + line.size();
  double v = 0;
  const char* p = ParsePlainDecimalPrefix(line.data(), end, &v);
  ASSERT_EQ(p, line.data() + 5);
  EXPECT_EQ(v, -12.5);
  p = ParsePlainDecimalPrefix(p + 1, end, &v);
  ASSERT_EQ(p, line.data() + 10);
  EXPECT_EQ(v, 0.25);
  p = ParsePlainDecimalPrefix(p + 1, end, &v);
  ASSERT_EQ(p, end - 1);  // stops at the 'x'; the caller sees no blank
  EXPECT_EQ(v, 0.7);
}

// Every value of real takes goes through the fast path and reads as
// from_chars reads it.
TEST(PlainDecimal, EveryValueOfRealTakesIsPlain) {
  for (const char* relative :
       {"bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
        "dataset-1_walk_normal_001.bvh",
        "cmu-iclone/All_BVH/subjects/002/002_01.bvh",
        "peer/test_mocapbank.bvh"}) {
    SCOPED_TRACE(relative);
    std::string text;
    ASSERT_TRUE(ReadTextFile(testing::DataPath(relative), &text).ok());
    const size_t motion = text.find("Frame Time:");
    ASSERT_NE(motion, std::string::npos);
    const char* p = text.data() + text.find('\n', motion);
    const char* end = text.data() + text.size();
    int64_t values = 0, plain = 0;
    while (p < end) {
      while (p < end && std::strchr(" \t\r\n", *p) != nullptr) ++p;
      const char* start = p;
      while (p < end && std::strchr(" \t\r\n", *p) == nullptr) ++p;
      if (p == start) break;
      const std::string token(start, p);
      double v;
      ++values;
      plain += ParsePlainDecimal(token, &v);
      ExpectSameAsFromChars(token);
      if (HasFatalFailure()) return;
    }
    EXPECT_GT(values, 1000);
    EXPECT_EQ(plain, values);
  }
}

}  // namespace
}  // namespace kinematch
