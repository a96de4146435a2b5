// core/enum_names.h: an enum's names, one table read both ways.
//
// An enum whose values run 0, 1, ..., kLast gets its names by specialising
// EnumNames beside its declaration, one name per value in value order:
//
//   enum class Color { kRed, kGreen, kBlue };
//   template <>
//   struct EnumNames<Color> : EnumNamesBase<Color> {
//     static constexpr const char* kNames[] = {"red", "green", "blue"};
//     static constexpr Color kLast = Color::kBlue;
//   };
//
//   EnumName(Color::kGreen)    // "green"
//   ParseEnum("blue", &color)  // true, color = kBlue
//
// The specialisation may also replace EnumNamesBase's defaults:
//   - kAliases: more {value, name} rows that ParseEnum accepts after the
//     names (old spellings); EnumName never gives them. Default: none.
//   - kCase: NameCase::kIgnore has ParseEnum ignore ASCII case
//     (std::tolower on each byte). Default: kExact.
//   - kUnknown: EnumName of a value outside 0..kLast. Default: "?".
// EnumName and ParseEnum static_assert that kNames names every value from 0
// to kLast once (what -Wswitch checks of a switch).
//
// Thread safety: pure functions over constant tables.

#ifndef KINEMATCH_CORE_ENUM_NAMES_H_
#define KINEMATCH_CORE_ENUM_NAMES_H_

#include <array>
#include <cctype>
#include <cstddef>
#include <iterator>
#include <string_view>

namespace kinematch {

template <typename Enum>
struct EnumAlias {
  Enum value;
  const char* name;
};

enum class NameCase { kExact, kIgnore };

// The defaults of an EnumNames specialisation (see above).
template <typename Enum>
struct EnumNamesBase {
  static constexpr std::array<EnumAlias<Enum>, 0> kAliases{};
  static constexpr NameCase kCase = NameCase::kExact;
  static constexpr const char* kUnknown = "?";
};

// Specialised by each named enum, beside its declaration.
template <typename Enum>
struct EnumNames;

// True when EnumNames<Enum>::kNames names every value from 0 to kLast once;
// EnumName and ParseEnum static_assert it.
template <typename Enum>
constexpr bool OneNamePerValue() {
  return std::size(EnumNames<Enum>::kNames) ==
         static_cast<size_t>(EnumNames<Enum>::kLast) + 1;
}

namespace enum_names_internal {

inline bool SameName(std::string_view a, std::string_view b, NameCase c) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    const bool same = c == NameCase::kExact
                          ? a[i] == b[i]
                          : std::tolower(a[i]) == std::tolower(b[i]);
    if (!same) return false;
  }
  return true;
}

template <typename Enum>
constexpr size_t NameCount() {
  static_assert(OneNamePerValue<Enum>(),
                "EnumNames: one name for each value, 0 to kLast");
  return std::size(EnumNames<Enum>::kNames);
}

}  // namespace enum_names_internal

// The name of `value`; kUnknown when it is outside 0..kLast.
template <typename Enum>
const char* EnumName(Enum value) {
  const size_t i = static_cast<size_t>(value);
  return i < enum_names_internal::NameCount<Enum>() ? EnumNames<Enum>::kNames[i]
                                                    : EnumNames<Enum>::kUnknown;
}

// The value named `name` (a name, then an alias, compared as kCase says);
// false (and *out untouched) when nothing is.
template <typename Enum>
bool ParseEnum(std::string_view name, Enum* out) {
  using Names = EnumNames<Enum>;
  for (size_t i = 0; i < enum_names_internal::NameCount<Enum>(); ++i) {
    if (enum_names_internal::SameName(name, Names::kNames[i], Names::kCase)) {
      *out = static_cast<Enum>(i);
      return true;
    }
  }
  for (const EnumAlias<Enum>& alias : Names::kAliases) {
    if (enum_names_internal::SameName(name, alias.name, Names::kCase)) {
      *out = alias.value;
      return true;
    }
  }
  return false;
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_ENUM_NAMES_H_
