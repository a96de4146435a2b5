// core/enum_names.h: an enum's names as one table, read both ways.
//
// A name/parse pair over one enum (FeatureSetName and ParseFeatureSet, say)
// reads one table of {value, name} rows instead of a switch and an if-chain
// that must be kept in step by hand:
//
//   constexpr EnumName<Color> kColorNames[] = {
//       {Color::kRed, "red"}, {Color::kGreen, "green"}, {Color::kRed, "0"}};
//   ParseEnumName(kColorNames, "0", &c);       // true, c = kRed
//   EnumNameOf(kColorNames, Color::kRed, "?")  // "red": the first row
//
// A value may have several rows (aliases, old spellings): parsing accepts
// each, the name is the first. Parsing compares exactly, or ignoring ASCII
// case (std::tolower on each byte) with NameCase::kIgnore.
//
// Thread safety: pure functions over constant tables.

#ifndef KINEMATCH_CORE_ENUM_NAMES_H_
#define KINEMATCH_CORE_ENUM_NAMES_H_

#include <cctype>
#include <cstddef>
#include <string_view>

namespace kinematch {

template <typename Enum>
struct EnumName {
  Enum value;
  const char* name;
};

enum class NameCase { kExact, kIgnore };

// The value of the first row named `name`; false (and *out untouched) when
// no row is.
template <typename Enum, size_t N>
bool ParseEnumName(const EnumName<Enum> (&table)[N], std::string_view name,
                   Enum* out, NameCase name_case = NameCase::kExact) {
  for (const EnumName<Enum>& row : table) {
    const std::string_view row_name(row.name);
    bool same = row_name.size() == name.size();
    for (size_t i = 0; same && i < name.size(); ++i) {
      same = name_case == NameCase::kExact
                 ? name[i] == row_name[i]
                 : std::tolower(name[i]) == std::tolower(row_name[i]);
    }
    if (same) {
      *out = row.value;
      return true;
    }
  }
  return false;
}

// The name of the first row of `value`; `unknown` when no row has it.
template <typename Enum, size_t N>
const char* EnumNameOf(const EnumName<Enum> (&table)[N], Enum value,
                       const char* unknown) {
  for (const EnumName<Enum>& row : table) {
    if (row.value == value) return row.name;
  }
  return unknown;
}

// True when row i of `table` holds the enum's i-th value, 0 to `last`,
// and there are no others: for a static_assert that a table names every
// value of a contiguous enum once, in order (what -Wswitch checks of a
// switch).
template <typename Enum, size_t N>
constexpr bool OneRowPerValue(const EnumName<Enum> (&table)[N], Enum last) {
  if (N != static_cast<size_t>(last) + 1) return false;
  for (size_t i = 0; i < N; ++i) {
    if (static_cast<size_t>(table[i].value) != i) return false;
  }
  return true;
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_ENUM_NAMES_H_
