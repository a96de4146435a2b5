// tests/stream/options_test.cc: every stream options struct's IsValid: the
// defaults (with the endpoints a caller must name) pass, and each bad field
// alone is rejected with a message.

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/proxy.h"
#include "stream/replayer.h"
#include "stream/service.h"
#include "stream/session_manager.h"

namespace kinematch {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// `valid` passes; each spoiled copy fails with a message.
template <typename Options>
void ExpectRejects(
    const Options& valid,
    const std::vector<std::pair<const char*, std::function<void(Options*)>>>&
        spoils) {
  std::string error;
  EXPECT_TRUE(valid.IsValid(&error)) << error;
  for (const auto& [what, spoil] : spoils) {
    Options o = valid;
    spoil(&o);
    error.clear();
    EXPECT_FALSE(o.IsValid(&error)) << what;
    EXPECT_FALSE(error.empty()) << what;
  }
}

TEST(StreamOptions, SubscriberOptions) {
  SubscriberOptions valid;
  valid.endpoint = "tcp://127.0.0.1:*";
  ExpectRejects<SubscriberOptions>(
      valid, {
                 {"no endpoint", [](auto* o) { o->endpoint.clear(); }},
                 {"rcvhwm -1", [](auto* o) { o->rcvhwm = -1; }},
                 {"poll timeout -2", [](auto* o) { o->poll_timeout_ms = -2; }},
                 {"curve key", [](auto* o) { o->curve.server_public = "x"; }},
             });
  valid.poll_timeout_ms = -1;  // wait forever
  std::string error;
  EXPECT_TRUE(valid.IsValid(&error)) << error;
}

TEST(StreamOptions, PublisherOptions) {
  PublisherOptions valid;
  valid.endpoint = "tcp://127.0.0.1:*";
  ExpectRejects<PublisherOptions>(
      valid, {
                 {"no endpoint", [](auto* o) { o->endpoint.clear(); }},
                 {"sndhwm -1", [](auto* o) { o->sndhwm = -1; }},
                 {"linger -2", [](auto* o) { o->linger_ms = -2; }},
                 {"curve key", [](auto* o) { o->curve.server_secret = "x"; }},
             });
}

TEST(StreamOptions, ProxyOptions) {
  ProxyOptions valid;
  valid.frontend = "tcp://127.0.0.1:*";
  valid.backend = "tcp://127.0.0.1:*";
  ExpectRejects<ProxyOptions>(
      valid, {
                 {"no frontend", [](auto* o) { o->frontend.clear(); }},
                 {"no backend", [](auto* o) { o->backend.clear(); }},
                 {"hwm -1", [](auto* o) { o->hwm = -1; }},
             });
  // Start refuses them before opening a socket.
  Proxy proxy;
  EXPECT_EQ(proxy.Start(ProxyOptions()).code(), Status::Code::kInvalidArgument);
  EXPECT_FALSE(proxy.running());
}

TEST(StreamOptions, ReplayOptions) {
  ExpectRejects<ReplayOptions>(
      ReplayOptions(),
      {
          {"no session", [](auto* o) { o->session.clear(); }},
          {"rate -1", [](auto* o) { o->rate = -1; }},
          {"rate nan", [](auto* o) { o->rate = kNan; }},
          {"skeleton every inf",
           [](auto* o) { o->skeleton_every_seconds = kInf; }},
          {"start delay -1", [](auto* o) { o->start_delay_seconds = -1; }},
          {"max frames -1", [](auto* o) { o->max_frames = -1; }},
      });
  // Replay refuses them before sending anything (no publisher needed).
  ReplayOptions bad;
  bad.rate = -1;
  EXPECT_EQ(Replay({}, bad, nullptr, nullptr, nullptr).code(),
            Status::Code::kInvalidArgument);
}

TEST(StreamOptions, SessionManagerOptions) {
  ExpectRejects<SessionManagerOptions>(
      SessionManagerOptions(),
      {
          {"window nan", [](auto* o) { o->analyzer.window_seconds = kNan; }},
          {"analysis", [](auto* o) { o->analyzer.analysis.ki.tau = -1; }},
          {"idle 0", [](auto* o) { o->idle_timeout_seconds = 0; }},
          {"idle inf", [](auto* o) { o->idle_timeout_seconds = kInf; }},
          {"max sessions 0", [](auto* o) { o->max_sessions = 0; }},
          {"max session bytes 0", [](auto* o) { o->max_session_bytes = 0; }},
          {"status interval -1",
           [](auto* o) { o->status_interval_seconds = -1; }},
          {"tracked names -1", [](auto* o) { o->max_tracked_names = -1; }},
      });
}

TEST(StreamOptions, ServiceOptionsCheckTheSessions) {
  ServiceOptions o;
  o.frames.endpoint = "tcp://127.0.0.1:*";
  o.matches.endpoint = "tcp://127.0.0.1:*";
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.sessions.max_sessions = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("sessions"), std::string::npos) << error;
}

// The default worker count, hand-computed from the documented rule (one
// per core less ingest's, at least min(cores, 2), at most 64).
TEST(StreamOptions, DefaultWorkersForCores) {
  const std::pair<int, int> expected[] = {
      {0, 1}, {1, 1}, {2, 2}, {3, 2}, {4, 3}, {16, 15}, {65, 64}, {256, 64}};
  for (const auto& [cores, workers] : expected) {
    EXPECT_EQ(DefaultWorkersFor(cores), workers) << cores << " cores";
  }
}

}  // namespace
}  // namespace kinematch
