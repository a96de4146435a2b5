// stream/glog_to_spdlog.cc: see glog_to_spdlog.h.

#include "stream/glog_to_spdlog.h"

#include <glog/logging.h>
#include <spdlog/spdlog.h>

#include <array>
#include <chrono>
#include <string>
#include <string_view>

#include "core/escape.h"
#include "core/thread_annotations.h"

namespace kinematch {
namespace {

class SpdlogSink final : public google::LogSink {
 public:
  void send(google::LogSeverity severity, const char* /*full_filename*/,
            const char* base_filename, int line,
            const google::LogMessageTime& /*time*/, const char* message,
            size_t message_len) override {
    const int s = severity < 0 ? 0 : severity > 3 ? 3 : severity;
    const auto now = std::chrono::steady_clock::now();
    uint64_t suppressed = 0;
    {
      MutexLock lock(&mu_);
      Limit& l = limits_[s];
      if (l.logged && now - l.last < std::chrono::seconds(1)) {
        ++l.suppressed;
        return;
      }
      suppressed = l.suppressed;
      l.suppressed = 0;
      l.last = now;
      l.logged = true;
    }
    const std::string text =
        EscapeText(std::string_view(message, message_len), 256);
    const spdlog::level::level_enum level = s == 0   ? spdlog::level::info
                                            : s == 1 ? spdlog::level::warn
                                                     : spdlog::level::err;
    if (suppressed > 0) {
      spdlog::log(level, "ceres ({}:{}): {} [+{} more since last report]",
                  base_filename, line, text, suppressed);
    } else {
      spdlog::log(level, "ceres ({}:{}): {}", base_filename, line, text);
    }
  }

 private:
  struct Limit {
    std::chrono::steady_clock::time_point last;
    uint64_t suppressed = 0;
    bool logged = false;
  };
  Mutex mu_;
  std::array<Limit, 4> limits_ GUARDED_BY(mu_);
};

}  // namespace

void RouteGlogToSpdlog() {
  static std::once_flag once;
  std::call_once(once, [] {
    static SpdlogSink sink;
    // Uninitialised, glog writes every message to stderr itself; initialised
    // with no destinations it writes nothing but what the sink forwards.
    if (!google::IsGoogleLoggingInitialized()) {
      google::InitGoogleLogging("kinematch");
    }
    FLAGS_logtostderr = false;
    FLAGS_alsologtostderr = false;
    FLAGS_stderrthreshold = google::GLOG_FATAL + 1;
    for (int s = google::GLOG_INFO; s <= google::GLOG_FATAL; ++s) {
      google::SetLogDestination(s, "");  // no log files either
    }
    google::AddLogSink(&sink);
  });
}

}  // namespace kinematch
