// tests/stream/fuzz_regression_test.cc: inputs the libFuzzer harnesses
// (tests/fuzz) found, kept as regression tests of the code they broke.
#include <gtest/gtest.h>

#include <string>

#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "stream/session_manager.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

// wire_session_fuzz: one flipped byte turned a frame's fps of 120 into
// 2.66e-14 Hz, which passed the "> 0" check and made the session's
// resampler emit 30 / fps feature frames for the next frame (the harness
// timed out in the interval fits, the service's ingest thread would have
// frozen). Rates below 1 Hz are now refused as bad_fps.
TEST(FuzzRegression, AVanishingFrameRateIsRefusedNotResampled) {
  StatusOr<Motion> m = LoadMotionFile(testing::DataPath(
      "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc"));
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  SessionManagerOptions o;
  o.log = false;
  SessionManager manager(o);
  WireEncoder encoder;
  int64_t now_us = 0;
  uint64_t seq = 1;
  for (float fps : {2.6645352591003757e-14f, 1e-5f, 0.999f}) {
    SCOPED_TRACE(fps);
    for (int f = 0; f < 3; ++f) {
      FrameData d;
      d.session = "a";
      d.seq = seq++;
      d.fps = fps;
      d.skeleton = &m->skeleton;
      d.positions = m->frame(f);
      d.num_positions = static_cast<size_t>(m->num_joints()) * 3;
      const std::string_view b = encoder.EncodeFrame(d);
      IngestResult r =
          manager.OnMessage("frame.a", b.data(), b.size(), now_us += 8333);
      EXPECT_EQ(r.session, nullptr);
      EXPECT_EQ(r.reason, DropReason::kBadFps);
    }
  }
  EXPECT_EQ(manager.num_sessions(), 0u);
  EXPECT_EQ(manager.counters().frames_accepted, 0u);
  // The lowest rate allowed still works.
  FrameData d;
  d.session = "a";
  d.seq = seq++;
  d.fps = 1;
  d.skeleton = &m->skeleton;
  d.positions = m->frame(0);
  d.num_positions = static_cast<size_t>(m->num_joints()) * 3;
  const std::string_view b = encoder.EncodeFrame(d);
  EXPECT_NE(manager.OnMessage("frame.a", b.data(), b.size(), now_us).session,
            nullptr);
}

}  // namespace
}  // namespace kinematch
