// core/enum_names.h against hand-written expectations, and the enums whose
// names it holds (FeatureSet, SearchMethod and MatchMode here; BvhChannel,
// Level2 and View beside their own tests' callers) spelled out by hand.
#include "core/enum_names.h"

#include <gtest/gtest.h>

#include "core/features.h"
#include "core/search.h"

namespace kinematch {
namespace {

enum class Color { kRed, kGreen, kBlue };

constexpr EnumName<Color> kColors[] = {
    {Color::kRed, "Red"}, {Color::kGreen, "green"}, {Color::kRed, "0"}};

TEST(EnumNames, ParsesEachRowAndLeavesTheOutputAloneOnAMiss) {
  Color c = Color::kBlue;
  EXPECT_TRUE(ParseEnumName(kColors, "green", &c));
  EXPECT_EQ(c, Color::kGreen);
  EXPECT_TRUE(ParseEnumName(kColors, "0", &c));  // an alias
  EXPECT_EQ(c, Color::kRed);
  c = Color::kBlue;
  EXPECT_FALSE(ParseEnumName(kColors, "red", &c));  // exact by default
  EXPECT_FALSE(ParseEnumName(kColors, "gree", &c));
  EXPECT_FALSE(ParseEnumName(kColors, "greens", &c));
  EXPECT_FALSE(ParseEnumName(kColors, "", &c));
  EXPECT_EQ(c, Color::kBlue);
  EXPECT_TRUE(ParseEnumName(kColors, "rED", &c, NameCase::kIgnore));
  EXPECT_EQ(c, Color::kRed);
  EXPECT_TRUE(ParseEnumName(kColors, "GREEN", &c, NameCase::kIgnore));
  EXPECT_EQ(c, Color::kGreen);
}

TEST(EnumNames, NamesAValueByItsFirstRow) {
  EXPECT_STREQ(EnumNameOf(kColors, Color::kRed, "?"), "Red");
  EXPECT_STREQ(EnumNameOf(kColors, Color::kGreen, "?"), "green");
  EXPECT_STREQ(EnumNameOf(kColors, Color::kBlue, "none"), "none");
}

TEST(EnumNames, OneRowPerValueWantsEveryValueOnceInOrder) {
  constexpr EnumName<Color> kInOrder[] = {
      {Color::kRed, "r"}, {Color::kGreen, "g"}, {Color::kBlue, "b"}};
  constexpr EnumName<Color> kSwapped[] = {
      {Color::kGreen, "g"}, {Color::kRed, "r"}, {Color::kBlue, "b"}};
  constexpr EnumName<Color> kShort[] = {{Color::kRed, "r"},
                                        {Color::kGreen, "g"}};
  static_assert(OneRowPerValue(kInOrder, Color::kBlue));
  static_assert(!OneRowPerValue(kSwapped, Color::kBlue));
  static_assert(!OneRowPerValue(kShort, Color::kBlue));
  static_assert(!OneRowPerValue(kColors, Color::kBlue));  // an alias row
  EXPECT_TRUE(OneRowPerValue(kShort, Color::kGreen));
}

// Each row of `expected` (spelled out by hand) is named so by name_of and
// parsed back by parse, which writes the value it parses.
template <typename Enum, size_t N, typename NameOf, typename Parse>
void ExpectNamesParseBack(const EnumName<Enum> (&expected)[N], NameOf name_of,
                          Parse parse) {
  for (size_t i = 0; i < N; ++i) {
    EXPECT_STREQ(name_of(expected[i].value), expected[i].name);
    Enum parsed = expected[(i + 1) % N].value;  // another value
    ASSERT_TRUE(parse(expected[i].name, &parsed)) << expected[i].name;
    EXPECT_EQ(parsed, expected[i].value) << expected[i].name;
  }
}

TEST(EnumNames, FeatureSetNamesAreTheDocumentedOnesAndParseBack) {
  const EnumName<FeatureSet> expected[] = {{FeatureSet::kF15, "F15"},
                                           {FeatureSet::kF30, "F30"},
                                           {FeatureSet::kF39, "F39"},
                                           {FeatureSet::kAll, "all"}};
  ExpectNamesParseBack(expected, FeatureSetName, ParseFeatureSet);
  FeatureSet parsed = FeatureSet::kF15;
  EXPECT_TRUE(ParseFeatureSet("ALL", &parsed));
  EXPECT_EQ(parsed, FeatureSet::kAll);
  EXPECT_TRUE(ParseFeatureSet("f39", &parsed));
  EXPECT_EQ(parsed, FeatureSet::kF39);
  EXPECT_FALSE(ParseFeatureSet("F 15", &parsed));
}

TEST(EnumNames, SearchMethodAndMatchModeNamesParseBackExactly) {
  const EnumName<SearchMethod> methods[] = {
      {SearchMethod::kTwoLevel, "two-level"},
      {SearchMethod::kExhaustive, "exhaustive"}};
  ExpectNamesParseBack(methods, SearchMethodName, ParseSearchMethod);
  const EnumName<MatchMode> modes[] = {{MatchMode::kWindow, "window"},
                                       {MatchMode::kClip, "clip"},
                                       {MatchMode::kAuto, "auto"},
                                       {MatchMode::kPrefix, "prefix"}};
  ExpectNamesParseBack(modes, MatchModeName, ParseMatchMode);
  SearchMethod method = SearchMethod::kExhaustive;
  EXPECT_FALSE(ParseSearchMethod("Two-Level", &method));
  EXPECT_FALSE(ParseSearchMethod("two_level", &method));
  EXPECT_EQ(method, SearchMethod::kExhaustive);
  MatchMode mode = MatchMode::kClip;
  EXPECT_FALSE(ParseMatchMode("AUTO", &mode));
  EXPECT_EQ(mode, MatchMode::kClip);
  // A value outside the enum keeps the names the functions gave before the
  // tables: the default's.
  EXPECT_STREQ(SearchMethodName(static_cast<SearchMethod>(7)), "two-level");
  EXPECT_STREQ(MatchModeName(static_cast<MatchMode>(7)), "auto");
}

}  // namespace
}  // namespace kinematch
