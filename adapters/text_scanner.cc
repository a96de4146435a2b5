#include "adapters/text_scanner.h"

#include <sys/stat.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <system_error>

#include "adapters/mapped_file.h"
#include "core/escape.h"

namespace kinematch {
namespace {

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\v' || c == '\f'; }
bool IsBreak(char c) { return c == '\n' || c == '\r'; }

std::string Quote(std::string_view token) { return QuoteText(token); }

// True when `token` spells NaN or an infinity in a way strtod would accept.
bool LooksNonFinite(std::string_view token) {
  if (!token.empty() && (token[0] == '+' || token[0] == '-')) {
    token.remove_prefix(1);
  }
  if (token.size() < 3) return false;
  auto lower = [](char c) {
    return static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  };
  std::string head;
  for (size_t i = 0; i < 3; ++i) head += lower(token[i]);
  return head == "nan" || head == "inf";
}

}  // namespace

const char* FileTypeName(unsigned mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISREG(mode)) return "a regular file";
  return "not a regular file";
}

std::string QuoteToken(std::string_view token) { return Quote(token); }

Status CheckNotUtf16(std::string_view text, std::string_view source_name) {
  const auto at = [&text](size_t i) { return static_cast<uint8_t>(text[i]); };
  const char* what = nullptr;
  if (text.size() >= 2 && at(0) == 0xFF && at(1) == 0xFE) {
    what = "UTF-16 text (byte order mark FF FE, little-endian)";
  } else if (text.size() >= 2 && at(0) == 0xFE && at(1) == 0xFF) {
    what = "UTF-16 text (byte order mark FE FF, big-endian)";
  } else if (text.size() >= 8 && at(0) != 0 && at(1) == 0 && at(2) != 0 &&
             at(3) == 0 && at(4) != 0 && at(5) == 0) {
    what = "UTF-16 text without a byte order mark (little-endian)";
  } else if (text.size() >= 8 && at(0) == 0 && at(1) != 0 && at(2) == 0 &&
             at(3) != 0 && at(4) == 0 && at(5) != 0) {
    what = "UTF-16 text without a byte order mark (big-endian)";
  }
  if (what == nullptr) return Status::Ok();
  return Status::Corruption(EscapeText(source_name, kMaxErrorBytes) +
                            ": the file is " + what +
                            "; save it as UTF-8 or ASCII");
}

bool ParseStrictDouble(std::string_view token, double* value,
                       std::string* problem) {
  if (ParsePlainDecimal(token, value)) return true;
  if (token.empty()) {
    *problem = "expected a number, found the end of the input";
    return false;
  }
  if (LooksNonFinite(token)) {
    *problem = Quote(token) +
               " is not a finite number (NaN and infinity are not allowed)";
    return false;
  }
  std::string_view digits = token;
  // from_chars takes no leading '+'; accept one in front of a digit or '.'.
  if (digits.size() > 1 && digits[0] == '+' && digits[1] != '-' &&
      digits[1] != '+') {
    digits.remove_prefix(1);
  }
  double parsed = 0;
  const char* end = digits.data() + digits.size();
  auto [ptr, ec] =
      std::from_chars(digits.data(), end, parsed, std::chars_format::general);
  if (ec == std::errc::result_out_of_range) {
    *problem = Quote(token) + " is out of range for a double";
    return false;
  }
  if (ec != std::errc() || ptr != end) {
    *problem = Quote(token) + " is not a number";
    return false;
  }
  if (!std::isfinite(parsed)) {
    *problem = Quote(token) + " is not a finite number";
    return false;
  }
  *value = parsed;
  return true;
}

bool ParseStrictInt(std::string_view token, int64_t min_value,
                    int64_t max_value, int64_t* value, std::string* problem) {
  if (token.empty()) {
    *problem = "expected an integer, found the end of the input";
    return false;
  }
  std::string_view digits = token;
  if (digits.size() > 1 && digits[0] == '+' && digits[1] != '-') {
    digits.remove_prefix(1);
  }
  int64_t parsed = 0;
  const char* end = digits.data() + digits.size();
  auto [ptr, ec] = std::from_chars(digits.data(), end, parsed);
  if (ec == std::errc::result_out_of_range) {
    *problem = Quote(token) + " is out of range";
    return false;
  }
  if (ec != std::errc() || ptr != end) {
    *problem = Quote(token) + " is not an integer";
    return false;
  }
  if (parsed < min_value || parsed > max_value) {
    *problem = Quote(token) + " is outside [" + std::to_string(min_value) +
               ", " + std::to_string(max_value) + "]";
    return false;
  }
  *value = parsed;
  return true;
}

TextScanner::TextScanner(std::string_view text, std::string_view source_name,
                         int first_line)
    : text_(text),
      source_name_(source_name),
      line_(first_line),
      token_line_(first_line) {}

bool TextScanner::ConsumeLineBreak() {
  if (pos_ >= text_.size()) return false;
  if (text_[pos_] == '\r') {
    ++pos_;
    if (pos_ < text_.size() && text_[pos_] == '\n') ++pos_;
  } else if (text_[pos_] == '\n') {
    ++pos_;
  } else {
    return false;
  }
  ++line_;
  return true;
}

void TextScanner::SkipBlanks(bool cross_lines) {
  while (pos_ < text_.size()) {
    const char c = text_[pos_];
    if (IsBlank(c)) {
      ++pos_;
    } else if (cross_lines && IsBreak(c)) {
      ConsumeLineBreak();
    } else {
      break;
    }
  }
}

bool TextScanner::AtEnd() {
  SkipBlanks(/*cross_lines=*/true);
  token_line_ = line_;
  return pos_ >= text_.size();
}

std::string_view TextScanner::Next() {
  SkipBlanks(/*cross_lines=*/true);
  token_line_ = line_;
  const size_t start = pos_;
  while (pos_ < text_.size() && !IsBlank(text_[pos_]) &&
         !IsBreak(text_[pos_])) {
    ++pos_;
  }
  return text_.substr(start, pos_ - start);
}

std::string_view TextScanner::Peek() {
  const size_t saved_pos = pos_;
  const int saved_line = line_;
  const int saved_token_line = token_line_;
  std::string_view token = Next();
  pos_ = saved_pos;
  line_ = saved_line;
  token_line_ = saved_token_line;
  return token;
}

bool TextScanner::NextOnLine(std::string_view* token) {
  SkipBlanks(/*cross_lines=*/false);
  if (pos_ >= text_.size() || IsBreak(text_[pos_])) return false;
  *token = Next();
  return true;
}

std::string_view TextScanner::RestOfLine() {
  SkipBlanks(/*cross_lines=*/false);
  token_line_ = line_;
  const size_t start = pos_;
  while (pos_ < text_.size() && !IsBreak(text_[pos_])) ++pos_;
  size_t end = pos_;
  while (end > start && IsBlank(text_[end - 1])) --end;
  ConsumeLineBreak();
  return text_.substr(start, end - start);
}

bool TextScanner::NextLine(std::string_view* line) {
  if (pos_ >= text_.size()) return false;
  token_line_ = line_;
  const size_t start = pos_;
  // memchr for the "\n", then for a "\r" before it (a lone "\r" ends a
  // line too): both vectorised, where a frame line is 10^3 bytes.
  const char* begin = text_.data() + start;
  const void* lf = std::memchr(begin, '\n', text_.size() - start);
  const size_t n = lf == nullptr ? text_.size() - start
                                 : static_cast<const char*>(lf) - begin;
  const void* cr = std::memchr(begin, '\r', n);
  pos_ = start + (cr == nullptr ? n : static_cast<const char*>(cr) - begin);
  *line = text_.substr(start, pos_ - start);
  ConsumeLineBreak();
  return true;
}

Status TextScanner::NextDouble(std::string_view what, double* value) {
  std::string_view token = Next();
  std::string problem;
  if (!ParseStrictDouble(token, value, &problem)) {
    return Error(std::string(what) + ": " + problem);
  }
  return Status::Ok();
}

Status TextScanner::NextInt(std::string_view what, int64_t min_value,
                            int64_t max_value, int64_t* value) {
  std::string_view token = Next();
  std::string problem;
  if (!ParseStrictInt(token, min_value, max_value, value, &problem)) {
    return Error(std::string(what) + ": " + problem);
  }
  return Status::Ok();
}

Status TextScanner::Expect(std::string_view keyword) {
  std::string_view token = Next();
  if (token == keyword) return Status::Ok();
  if (token.empty()) {
    return Error("expected '" + std::string(keyword) +
                 "', found the end of the file (truncated?)");
  }
  return Error("expected '" + std::string(keyword) + "', found " +
               Quote(token));
}

Status TextScanner::Error(std::string_view message) const {
  return ErrorAtLine(token_line_, message);
}

Status TextScanner::ErrorAtLine(int line, std::string_view message) const {
  // Escaped and capped as a whole: the pieces are capped where they are
  // quoted, this catches anything a caller passed raw (joint names).
  return Status::Corruption(EscapeText(source_name_, kMaxErrorBytes / 4) + ":" +
                            std::to_string(line) + ": " +
                            EscapeText(message, kMaxErrorBytes));
}

Status ReadTextFile(const std::string& path, std::string* contents,
                    int64_t max_bytes) {
  // Opened non-blocking and type-checked on the descriptor (a FIFO would
  // block, a device never end; a stat() of the name could be raced).
  return ReadRegularFile(path, max_bytes, contents);
}

}  // namespace kinematch
