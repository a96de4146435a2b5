// tools/cli/json.cc
#include "tools/cli/json.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

namespace kinematch::tools {

namespace {

// A rounded value as a Json number: an integer when whole and exact.
Json Whole(double r) {
  if (r == std::floor(r) && std::fabs(r) < 9007199254740992.0) {  // 2^53
    return static_cast<int64_t>(r);
  }
  return r;
}

}  // namespace

Json JsonNumber(double v, int digits) {
  if (!std::isfinite(v)) return nullptr;
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", digits, v);
  return Whole(std::strtod(buf, nullptr));
}

Json JsonFixed(double v, int decimals) {
  if (!std::isfinite(v)) return nullptr;
  const double scale = std::pow(10.0, decimals);
  const double n = std::round(v * scale);
  // n / scale is the double nearest to the decimal n * 10^-decimals.
  if (std::fabs(n) < 9007199254740992.0) return Whole(n / scale);
  return Whole(v);
}

std::string JsonDump(const Json& j) {
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

}  // namespace kinematch::tools
