// core/enum_names.h against hand-written expectations, and the names of
// core's enums (FeatureSet, SearchMethod, MatchMode and Level2 here;
// BvhChannel, WindowMode and View beside their own tests' callers) spelled out
// by hand.
#include "core/enum_names.h"

#include <gtest/gtest.h>

#include "core/features.h"
#include "core/search.h"
#include "core/two_level_matcher.h"

namespace kinematch {
namespace {

enum class Color { kRed, kGreen, kBlue };
enum class Size { kSmall, kLarge };
enum class Short { kA, kB, kC };

}  // namespace

template <>
struct EnumNames<Color> : EnumNamesBase<Color> {
  static constexpr const char* kNames[] = {"Red", "green", "blue"};
  static constexpr Color kLast = Color::kBlue;
  static constexpr EnumAlias<Color> kAliases[] = {{Color::kRed, "0"},
                                                  {Color::kBlue, "green"}};
  static constexpr const char* kUnknown = "none";
};

template <>
struct EnumNames<Size> : EnumNamesBase<Size> {
  static constexpr const char* kNames[] = {"Small", "LARGE"};
  static constexpr Size kLast = Size::kLarge;
  static constexpr NameCase kCase = NameCase::kIgnore;
};

// One name short: OneNamePerValue says so (EnumName and ParseEnum would not
// compile for it).
template <>
struct EnumNames<Short> : EnumNamesBase<Short> {
  static constexpr const char* kNames[] = {"a", "b"};
  static constexpr Short kLast = Short::kC;
};

namespace {

TEST(EnumNames, ParsesNamesThenAliasesAndLeavesTheOutputAloneOnAMiss) {
  Color c = Color::kBlue;
  EXPECT_TRUE(ParseEnum("green", &c));  // the name, not the later alias
  EXPECT_EQ(c, Color::kGreen);
  EXPECT_TRUE(ParseEnum("0", &c));  // an alias
  EXPECT_EQ(c, Color::kRed);
  c = Color::kBlue;
  EXPECT_FALSE(ParseEnum("red", &c));  // exact by default
  EXPECT_FALSE(ParseEnum("gree", &c));
  EXPECT_FALSE(ParseEnum("greens", &c));
  EXPECT_FALSE(ParseEnum("", &c));
  EXPECT_EQ(c, Color::kBlue);
}

TEST(EnumNames, ParsesIgnoringCaseWhenTheEnumSaysSo) {
  Size s = Size::kLarge;
  EXPECT_TRUE(ParseEnum("sMALL", &s));
  EXPECT_EQ(s, Size::kSmall);
  EXPECT_TRUE(ParseEnum("large", &s));
  EXPECT_EQ(s, Size::kLarge);
  EXPECT_FALSE(ParseEnum("larg", &s));
  EXPECT_EQ(s, Size::kLarge);
}

TEST(EnumNames, NamesAValueByItsNameNeverAnAlias) {
  EXPECT_STREQ(EnumName(Color::kRed), "Red");
  EXPECT_STREQ(EnumName(Color::kGreen), "green");
  EXPECT_STREQ(EnumName(Color::kBlue), "blue");
  EXPECT_STREQ(EnumName(static_cast<Color>(3)), "none");
  EXPECT_STREQ(EnumName(static_cast<Color>(-1)), "none");
  EXPECT_STREQ(EnumName(Size::kLarge), "LARGE");  // as written
  EXPECT_STREQ(EnumName(static_cast<Size>(2)), "?");
}

TEST(EnumNames, OneNamePerValueWantsANameForEveryValue) {
  static_assert(OneNamePerValue<Color>());
  static_assert(OneNamePerValue<Size>());
  static_assert(!OneNamePerValue<Short>());
}

// Each row of `expected` (spelled out by hand) is named so by name_of and
// parsed back by parse, which writes the value it parses.
template <typename Enum, size_t N, typename NameOf, typename Parse>
void ExpectNamesParseBack(const EnumAlias<Enum> (&expected)[N], NameOf name_of,
                          Parse parse) {
  for (size_t i = 0; i < N; ++i) {
    EXPECT_STREQ(name_of(expected[i].value), expected[i].name);
    Enum parsed = expected[(i + 1) % N].value;  // another value
    ASSERT_TRUE(parse(expected[i].name, &parsed)) << expected[i].name;
    EXPECT_EQ(parsed, expected[i].value) << expected[i].name;
  }
}

TEST(EnumNames, FeatureSetNamesAreTheDocumentedOnesAndParseBack) {
  const EnumAlias<FeatureSet> expected[] = {{FeatureSet::kF15, "F15"},
                                            {FeatureSet::kF30, "F30"},
                                            {FeatureSet::kF39, "F39"},
                                            {FeatureSet::kAll, "all"}};
  ExpectNamesParseBack(expected, EnumName<FeatureSet>, ParseEnum<FeatureSet>);
  FeatureSet parsed = FeatureSet::kF15;
  EXPECT_TRUE(ParseEnum("ALL", &parsed));
  EXPECT_EQ(parsed, FeatureSet::kAll);
  EXPECT_TRUE(ParseEnum("f39", &parsed));
  EXPECT_EQ(parsed, FeatureSet::kF39);
  EXPECT_FALSE(ParseEnum("F 15", &parsed));
}

TEST(EnumNames, SearchMethodAndMatchModeNamesParseBackExactly) {
  const EnumAlias<SearchMethod> methods[] = {
      {SearchMethod::kTwoLevel, "two-level"},
      {SearchMethod::kExhaustive, "exhaustive"}};
  ExpectNamesParseBack(methods, EnumName<SearchMethod>,
                       ParseEnum<SearchMethod>);
  const EnumAlias<MatchMode> modes[] = {{MatchMode::kWindow, "window"},
                                        {MatchMode::kClip, "clip"},
                                        {MatchMode::kAuto, "auto"},
                                        {MatchMode::kPrefix, "prefix"}};
  ExpectNamesParseBack(modes, EnumName<MatchMode>, ParseEnum<MatchMode>);
  SearchMethod method = SearchMethod::kExhaustive;
  EXPECT_FALSE(ParseEnum("Two-Level", &method));
  EXPECT_FALSE(ParseEnum("two_level", &method));
  EXPECT_EQ(method, SearchMethod::kExhaustive);
  MatchMode mode = MatchMode::kClip;
  EXPECT_FALSE(ParseEnum("AUTO", &mode));
  EXPECT_EQ(mode, MatchMode::kClip);
  // A value outside the enum keeps the names the functions gave before the
  // tables: the default's.
  EXPECT_STREQ(EnumName(static_cast<SearchMethod>(7)), "two-level");
  EXPECT_STREQ(EnumName(static_cast<MatchMode>(7)), "auto");
  // The old functions that python/kinematch_module.cc calls read the same
  // tables.
  EXPECT_TRUE(ParseSearchMethod("exhaustive", &method));
  EXPECT_EQ(method, SearchMethod::kExhaustive);
  EXPECT_TRUE(ParseMatchMode("prefix", &mode));
  EXPECT_EQ(mode, MatchMode::kPrefix);
  EXPECT_STREQ(FeatureSetName(FeatureSet::kF39), "F39");
}

TEST(EnumNames, Level2NamesAndTheOldDigitSpellingsParseBack) {
  const EnumAlias<Level2> names[] = {{Level2::kArcs, "arcs"},
                                     {Level2::kFrames, "frames"},
                                     {Level2::kCorridor, "corridor"}};
  ExpectNamesParseBack(names, EnumName<Level2>, ParseEnum<Level2>);
  const EnumAlias<Level2> digits[] = {
      {Level2::kArcs, "0"}, {Level2::kFrames, "1"}, {Level2::kCorridor, "2"}};
  for (const EnumAlias<Level2>& row : digits) {
    Level2 parsed = Level2::kFrames;
    ASSERT_TRUE(ParseEnum(row.name, &parsed)) << row.name;
    EXPECT_EQ(parsed, row.value) << row.name;
  }
  Level2 parsed = Level2::kFrames;
  EXPECT_FALSE(ParseEnum("Arcs", &parsed));
  EXPECT_FALSE(ParseEnum("3", &parsed));
  EXPECT_EQ(parsed, Level2::kFrames);
  EXPECT_STREQ(EnumName(static_cast<Level2>(5)), "arcs");
}

}  // namespace
}  // namespace kinematch
