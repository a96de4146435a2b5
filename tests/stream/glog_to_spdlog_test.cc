// Ceres' glog messages reach spdlog: escaped, rate-limited, and never as
// glog's own raw stderr line.

#include "stream/glog_to_spdlog.h"

#include <glog/logging.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <memory>
#include <sstream>
#include <string>

namespace kinematch {
namespace {

TEST(GlogToSpdlog, ErrorsGoThroughSpdlogEscapedAndRateLimited) {
  RouteGlogToSpdlog();
  RouteGlogToSpdlog();  // idempotent
  std::ostringstream out;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out);
  auto logger = std::make_shared<spdlog::logger>("glog_test", sink);
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(logger);
  ::testing::internal::CaptureStderr();
  for (int i = 0; i < 50; ++i) {
    LOG(ERROR) << "residual evaluation failed\n\x1b[31mforged line " << i;
  }
  const std::string raw = ::testing::internal::GetCapturedStderr();
  spdlog::set_default_logger(previous);
  const std::string log = out.str();
  // glog printed nothing itself.
  EXPECT_EQ(raw.find("residual evaluation failed"), std::string::npos) << raw;
  // One spdlog line for 50 errors within a second, escaped.
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
  EXPECT_NE(log.find("ceres (glog_to_spdlog_test.cc:"), std::string::npos)
      << log;
  EXPECT_NE(log.find("failed\\x0a\\x1b[31mforged line 0"), std::string::npos)
      << log;
  EXPECT_EQ(log.find('\x1b'), std::string::npos) << log;
}

}  // namespace
}  // namespace kinematch
