// core/escape.h: outside text (file tokens, session names, topics, joint
// names) made safe to put into a log line or an error message.
//
// EscapeText() keeps printable ASCII and well-formed UTF-8 as they are and
// writes every other byte as \xNN: control characters (a newline that would
// forge a log line, ESC that starts a terminal sequence, NUL that would cut a
// C string), DEL, bytes that are not well-formed UTF-8 (overlong forms,
// surrogates, stray continuation bytes), and the code points a terminal or
// an editor acts on: C1 controls (U+0080..U+009F) and the bidirectional
// overrides (U+202A..U+202E, U+2066..U+2069) and line/paragraph separators
// (U+2028, U+2029). At most `max_bytes` bytes of the input are shown (never
// cutting a UTF-8 sequence); a longer input ends in "...". The output is
// printable ASCII or well-formed UTF-8, so escaping it again changes nothing
// but the cap (backslashes are not doubled).
//
// Thread safety: pure functions.

#ifndef KINEMATCH_CORE_ESCAPE_H_
#define KINEMATCH_CORE_ESCAPE_H_

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace kinematch {

// Bytes of outside text shown in an error message by default.
inline constexpr size_t kMaxEchoedBytes = 64;

namespace escape_internal {

// Length of the well-formed UTF-8 sequence at s[i] (2..4), or 0.
inline size_t Utf8Length(std::string_view s, size_t i, uint32_t* code_point) {
  const auto byte = [&s](size_t k) { return static_cast<uint8_t>(s[k]); };
  const uint8_t b0 = byte(i);
  size_t n = 0;
  uint32_t cp = 0, min = 0;
  if (b0 >= 0xC2 && b0 <= 0xDF) {
    n = 2, cp = b0 & 0x1F, min = 0x80;
  } else if (b0 >= 0xE0 && b0 <= 0xEF) {
    n = 3, cp = b0 & 0x0F, min = 0x800;
  } else if (b0 >= 0xF0 && b0 <= 0xF4) {
    n = 4, cp = b0 & 0x07, min = 0x10000;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    const uint8_t b = byte(i + k);
    if ((b & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (b & 0x3F);
  }
  if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  *code_point = cp;
  return n;
}

inline bool ActsOnTerminal(uint32_t cp) {
  return (cp >= 0x80 && cp <= 0x9F) || (cp >= 0x2028 && cp <= 0x202E) ||
         (cp >= 0x2066 && cp <= 0x2069);
}

inline void AppendHex(uint8_t b, std::string* out) {
  static const char kHex[] = "0123456789abcdef";
  out->append("\\x");
  out->push_back(kHex[b >> 4]);
  out->push_back(kHex[b & 15]);
}

}  // namespace escape_internal

inline std::string EscapeText(std::string_view s,
                              size_t max_bytes = kMaxEchoedBytes) {
  using namespace escape_internal;  // NOLINT: local helpers
  std::string out;
  out.reserve(std::min(s.size(), max_bytes) + 8);
  size_t i = 0;
  while (i < s.size() && i < max_bytes) {
    const uint8_t b = static_cast<uint8_t>(s[i]);
    if (b >= 0x20 && b < 0x7F) {
      out.push_back(static_cast<char>(b));
      ++i;
      continue;
    }
    uint32_t cp = 0;
    const size_t n = b >= 0x80 ? Utf8Length(s, i, &cp) : 0;
    if (n == 0 || i + n > max_bytes) {
      if (n > 0) break;  // a whole sequence does not fit: stop before it
      AppendHex(b, &out);
      ++i;
      continue;
    }
    if (ActsOnTerminal(cp)) {
      for (size_t k = 0; k < n; ++k)
        AppendHex(static_cast<uint8_t>(s[i + k]), &out);
    } else {
      out.append(s.substr(i, n));
    }
    i += n;
  }
  if (i < s.size()) out.append("...");
  return out;
}

// "'" + EscapeText(s, max_bytes) + "'".
inline std::string QuoteText(std::string_view s,
                             size_t max_bytes = kMaxEchoedBytes) {
  return "'" + EscapeText(s, max_bytes) + "'";
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_ESCAPE_H_
