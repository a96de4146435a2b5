// tools/cli/json.h: the JSON the commands write and read, through nlohmann-json
// (Debian's nlohmann-json3-dev).
//
// Json keeps an object's keys in the order they were added: each output line
// documents its field order. Numbers are rounded where they are made, at a
// precision stated at the call (JsonNumber: significant digits, as printf's
// %.*g; JsonFixed: decimals, as %.*f); a whole result is written as an
// integer ("2", not "2.0"), a NaN or infinity as null. nlohmann prints a
// double as the shortest text that reads back as it in almost every case,
// and with up to 17 digits in the rest (about 1 in 1000 rounded values); both
// read back as the same number.
//
// Thread safety: plain functions.

#ifndef KINEMATCH_TOOLS_CLI_JSON_H_
#define KINEMATCH_TOOLS_CLI_JSON_H_

#include <nlohmann/json.hpp>
#include <string>

namespace kinematch::tools {

using Json = nlohmann::ordered_json;

// v rounded to `digits` significant digits; null when not finite.
Json JsonNumber(double v, int digits = 6);

// v rounded to `decimals` decimals; null when not finite.
Json JsonFixed(double v, int decimals);

// One line of compact JSON, no newline. Never throws: bytes that are not
// UTF-8 in a string are written as U+FFFD.
std::string JsonDump(const Json& j);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_JSON_H_
