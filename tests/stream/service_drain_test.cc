// tests/stream/service_drain_test.cc: the service's drain on Stop()
// (stream/service.h): what was received is analysed and the last window
// published.
#include <gtest/gtest.h>

#include <string>

#include "stream/match_publisher.h"
#include "tests/stream/loopback_test_util.h"

namespace kinematch {
namespace {

using ::kinematch::testing::BuildDatabase;
using ::kinematch::testing::Collector;
using ::kinematch::testing::EncodeFrame;
using ::kinematch::testing::kBow;
using ::kinematch::testing::kKick;
using ::kinematch::testing::kPunch;
using ::kinematch::testing::kWalk;
using ::kinematch::testing::Load;
using ::kinematch::testing::LoopbackOptions;
using ::kinematch::testing::WaitFor;

// ---------------------------------------------------------------------------
// Drain on stop.

TEST(Drain, StopIngestsWhatWasReceivedAndPublishesTheLastWindow) {
  std::shared_ptr<Database> db = BuildDatabase({kKick, kWalk, kPunch, kBow});
  ServiceOptions o = LoopbackOptions();
  o.match_rate_hz = 0;
  o.drain_seconds = 20;     // generous: a loaded machine; ends once quiet
  o.drain_quiet_ms = 1000;  // frames still in transit on a loaded machine
  Service service(db, o);
  ASSERT_TRUE(service.Start().ok());
  Collector watch(service.matches_endpoint());
  FramePublisher pub;
  PublisherOptions pp;
  pp.endpoint = service.frames_endpoint();
  pp.connect = true;
  pp.nodrop = true;
  pp.sndhwm = 100000;
  ASSERT_TRUE(pub.Open(pp).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  // A burst far faster than ingest: 8 sessions x 300 frames.
  const std::vector<Motion> clips = {Load(kKick), Load(kWalk), Load(kPunch),
                                     Load(kBow)};
  WireEncoder enc;
  constexpr int kSessions = 8, kFrames = 300;
  for (int f = 0; f < kFrames; ++f) {
    for (int s = 0; s < kSessions; ++s) {
      const std::string name = "drain" + std::to_string(s);
      ASSERT_TRUE(pub.Publish(
          FrameTopic(name),
          EncodeFrame(&enc, clips[s % clips.size()], name, f, f + 1), true));
    }
  }
  // The last message has reached the service's socket once the service
  // has seen at least one; stop at once, with frames still queued.
  ASSERT_TRUE(WaitFor([&] { return service.Snapshot().ingest.messages > 0; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // in transit
  const uint64_t before_stop = service.Snapshot().ingest.frames_accepted;
  service.Stop();
  const ServiceStats st = service.Snapshot();
  EXPECT_EQ(st.ingest.frames_accepted,
            static_cast<uint64_t>(kSessions) * kFrames)
      << before_stop << " accepted when Stop() was called";
  EXPECT_EQ(st.ingest.dropped_total(), 0u);
  // Every session's newest frame was matched before exit. The final
  // MatchSets leave as Stop() ends, after the drain's quiet second: wait
  // for them (not for a quiet collector, whose last message may be older
  // than that second), up to WaitFor's deadline.
  const auto newest_seqs = [&] {
    std::map<std::string, uint64_t> newest;
    for (const MatchSetData& m : watch.sets()) {
      newest[m.session] = std::max(newest[m.session], m.seq);
    }
    return newest;
  };
  WaitFor([&] {
    const std::map<std::string, uint64_t> newest = newest_seqs();
    if (newest.size() != static_cast<size_t>(kSessions)) return false;
    for (const auto& kv : newest) {
      if (kv.second != kFrames) return false;
    }
    return true;
  });
  watch.Stop();
  const std::map<std::string, uint64_t> newest = newest_seqs();
  ASSERT_EQ(newest.size(), static_cast<size_t>(kSessions));
  for (const auto& kv : newest) EXPECT_EQ(kv.second, kFrames) << kv.first;
}

}  // namespace
}  // namespace kinematch
