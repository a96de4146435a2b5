// adapters/text_scanner.h: a small tokenizer over text in memory, shared by
// the BVH and ASF/AMC readers.
//
// TextScanner walks a std::string_view token by token (tokens are separated
// by spaces, tabs and line breaks) or line by line, and knows the 1-based
// line number of what it returned. A line break is "\n", "\r\n" or a lone
// "\r". Numbers are parsed strictly: the whole token must be a decimal
// number ("1", "-0.5", "+2e-3"); trailing garbage, hexadecimal, NaN and
// infinities are rejected with a message that says so. Errors are
// Status::Corruption with the message "<source>:<line>: <problem>".
//
// Text from the file is never echoed raw: a token in a message is cut to
// kMaxEchoedBytes (64) bytes with "...", and control, non-printable and
// non-UTF-8 bytes are written as \xNN (core/escape.h), so a garbage or
// hostile file cannot flood stderr, forge lines or drive the terminal; the
// whole message is capped at kMaxErrorBytes.
//
// Thread safety: a TextScanner is a cursor; use one per thread. The free
// functions are pure.

#ifndef KINEMATCH_ADAPTERS_TEXT_SCANNER_H_
#define KINEMATCH_ADAPTERS_TEXT_SCANNER_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "core/status.h"

namespace kinematch {

// Longest error message a scanner builds (escaped, then cut with "...").
inline constexpr size_t kMaxErrorBytes = 1024;

// "'token'", escaped and cut to kMaxEchoedBytes (see above).
std::string QuoteToken(std::string_view token);

// Corruption naming the encoding when `text` is UTF-16 (a byte order mark
// FF FE or FE FF, or NUL in every other byte of its first characters):
// "<source>: the file is UTF-16 text (byte order mark FF FE); save it as
// UTF-8 or ASCII". OK otherwise.
Status CheckNotUtf16(std::string_view text, std::string_view source_name);

// Parses all of `token` as a finite decimal number. On failure returns false
// and sets *problem to e.g. "'1.5x' is not a number" or "'nan' is not a
// finite number (NaN and infinity are not allowed)".
bool ParseStrictDouble(std::string_view token, double* value,
                       std::string* problem);
// The readers' fast path for a number: the end of the plain decimal that
// starts at `p` (before `end`), with its value in *value, or null. A plain
// decimal is an optional '-', digits with an optional '.', an optional
// exponent ("-12.5", "0.000069", "5.1072e-06"), whose value is one exact
// IEEE operation, m * 10^p or m / 10^-p with the significand m <= 2^53
// and |p| <= 22 (Clinger's fast path). That operation is correctly
// rounded, so the value is the one std::from_chars gives, bit for bit.
// Null for anything else (more digits, a larger exponent, a '+', no
// digit), and the caller falls back to ParseStrictDouble. Motion files
// hold 10^5-10^6 numbers, and scanning and converting in one pass is
// about twice as fast as finding the token, then from_chars.
inline const char* ParsePlainDecimalPrefix(const char* p, const char* end,
                                           double* value) {
  const bool negative = p < end && *p == '-';
  p += negative;
  uint64_t m = 0;
  int digits = 0, significant = 0, fraction = 0;
  unsigned d;
  for (; p < end && (d = static_cast<unsigned>(*p - '0')) <= 9; ++p) {
    ++digits;
    if (m == 0 && d == 0) continue;          // a leading zero
    if (++significant > 19) return nullptr;  // m would overflow
    m = m * 10 + d;
  }
  if (p < end && *p == '.') {
    for (++p; p < end && (d = static_cast<unsigned>(*p - '0')) <= 9; ++p) {
      ++digits;
      ++fraction;
      if (m == 0 && d == 0) continue;
      if (++significant > 19) return nullptr;
      m = m * 10 + d;
    }
  }
  if (digits == 0) return nullptr;
  int exponent = 0;
  if (p < end && (*p == 'e' || *p == 'E')) {
    ++p;
    const bool negative_exponent = p < end && *p == '-';
    p += p < end && (*p == '-' || *p == '+');
    int exponent_digits = 0;
    for (; p < end && (d = static_cast<unsigned>(*p - '0')) <= 9; ++p) {
      if (++exponent_digits > 4) return nullptr;
      exponent = exponent * 10 + static_cast<int>(d);
    }
    if (exponent_digits == 0) return nullptr;
    if (negative_exponent) exponent = -exponent;
  }
  if (m > (uint64_t{1} << 53)) return nullptr;
  static constexpr double kPowers[] = {
      1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
      1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const int power = exponent - fraction;
  double v = static_cast<double>(m);  // exact: m <= 2^53
  if (m == 0) {
    v = 0;
  } else if (power >= 0 && power <= 22) {
    v *= kPowers[power];
  } else if (power < 0 && power >= -22) {
    v /= kPowers[-power];
  } else {
    return nullptr;
  }
  *value = negative ? -v : v;
  return p;
}

// ParsePlainDecimalPrefix of all of `token`: false unless the whole token
// is a plain decimal.
inline bool ParsePlainDecimal(std::string_view token, double* value) {
  const char* end = token.data() + token.size();
  double v = 0;
  if (ParsePlainDecimalPrefix(token.data(), end, &v) != end) return false;
  *value = v;
  return true;
}

// Same for a decimal integer in [min_value, max_value].
bool ParseStrictInt(std::string_view token, int64_t min_value,
                    int64_t max_value, int64_t* value, std::string* problem);

class TextScanner {
 public:
  // Neither `text` nor `source_name` is copied: both must outlive the
  // scanner. `first_line` numbers the first line of `text` (for scanning one
  // line cut out of a larger file).
  TextScanner(std::string_view text, std::string_view source_name,
              int first_line = 1);

  std::string_view source_name() const { return source_name_; }
  // Line of the most recently returned token or line; before any, the line
  // the cursor is on.
  int line() const { return token_line_; }

  // Skips whitespace and line breaks; true when nothing but those is left.
  bool AtEnd();
  // The next token, crossing line breaks; empty at the end of the text.
  std::string_view Next();
  // The next token without consuming it.
  std::string_view Peek();
  // The next token on the current line; false (nothing consumed) when the
  // line has no more tokens.
  bool NextOnLine(std::string_view* token);
  // The rest of the current line, trimmed of spaces and tabs, and moves to
  // the start of the next line.
  std::string_view RestOfLine();
  // The next line (without its line break) and moves past it; false at the
  // end of the text. Blank lines are returned too.
  bool NextLine(std::string_view* line);

  // The next token as a finite number; `what` names it in the error
  // ("OFFSET x of joint Hips").
  Status NextDouble(std::string_view what, double* value);
  // The next token as an integer in [min_value, max_value].
  Status NextInt(std::string_view what, int64_t min_value, int64_t max_value,
                 int64_t* value);
  // Consumes the next token, which must equal `keyword`.
  Status Expect(std::string_view keyword);

  // Status::Corruption("<source>:<line()>: <message>").
  Status Error(std::string_view message) const;
  Status ErrorAtLine(int line, std::string_view message) const;

 private:
  // Advances over spaces and tabs (and line breaks when `cross_lines`).
  void SkipBlanks(bool cross_lines);
  // If pos_ is at a line break, moves past it, counts it and returns true.
  bool ConsumeLineBreak();

  std::string_view text_;
  std::string_view source_name_;
  size_t pos_ = 0;
  int line_;        // line of text_[pos_]
  int token_line_;  // line of the last token returned
};

// "a FIFO", "a directory", ... for a stat() st_mode.
const char* FileTypeName(unsigned mode);

// Reads a whole file into *contents (adapters/mapped_file.h's
// ReadRegularFile). Files over `max_bytes`, and anything that is not a
// regular file (a FIFO would block, a device never end), are refused
// (Status::NotSupported) before anything is read or allocated.
Status ReadTextFile(const std::string& path, std::string* contents,
                    int64_t max_bytes = int64_t{4} << 30);

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_TEXT_SCANNER_H_
