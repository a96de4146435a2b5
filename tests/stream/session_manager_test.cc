// tests/stream/session_manager_test.cc: every bad-input class is counted and
// dropped while other sessions carry on; two rigs at once; resets; timeouts.
#include "stream/session_manager.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

const char kBandai[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_walk_normal_001.bvh";
const char kHdm05[] =
    "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc";

Motion Load(const std::string& relative) {
  StatusOr<Motion> m = LoadMotionFile(testing::DataPath(relative));
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return m.ok() ? std::move(m.value()) : Motion();
}

class SessionManagerTest : public ::testing::Test {
 protected:
  SessionManagerTest() : manager_(Options()) {}
  static SessionManagerOptions Options() {
    SessionManagerOptions o;
    o.analyzer.window_seconds = 2.0;
    o.idle_timeout_seconds = 1.0;
    o.log = false;
    return o;
  }
  // Sends frame f of m as session `name` (skeleton attached if asked).
  IngestResult Send(const Motion& m, const std::string& name, int f,
                    uint64_t seq, bool skeleton, int64_t now_us = 0) {
    FrameData d;
    d.session = name;
    d.seq = seq;
    d.fps = static_cast<float>(m.fps);
    d.skeleton = skeleton ? &m.skeleton : nullptr;
    d.positions = m.frame(f);
    d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
    std::string_view b = encoder_.EncodeFrame(d);
    return manager_.OnMessage(FrameTopic(name), b.data(), b.size(), now_us);
  }
  IngestResult SendRaw(const std::string& topic, const FrameData& d) {
    std::string_view b = encoder_.EncodeFrame(d);
    return manager_.OnMessage(topic, b.data(), b.size(), 0);
  }
  uint64_t Drops(DropReason r) const {
    return manager_.counters().drops[static_cast<int>(r)];
  }

  WireEncoder encoder_;
  SessionManager manager_;
};

TEST_F(SessionManagerTest, AcceptsAStreamAndClosesIntervals) {
  const Motion m = Load(kBandai);
  ASSERT_GT(m.num_frames, 60);
  int closed = 0;
  for (int f = 0; f < m.num_frames; ++f) {
    IngestResult r = Send(m, "a", f, f + 1, f == 0);
    ASSERT_NE(r.session, nullptr) << "frame " << f;
    closed += r.intervals_closed;
  }
  EXPECT_GT(closed, 2);
  EXPECT_EQ(manager_.counters().frames_accepted,
            static_cast<uint64_t>(m.num_frames));
  EXPECT_EQ(manager_.counters().dropped_total(), 0u);
  EXPECT_EQ(manager_.num_sessions(), 1u);
}

TEST_F(SessionManagerTest, EveryBadInputClassIsCountedAndDropped) {
  const Motion m = Load(kBandai);
  ASSERT_GT(m.num_frames, 10);
  // A healthy session "good" interleaved with every kind of bad input.
  uint64_t good_seq = 1;
  ASSERT_NE(Send(m, "good", 0, good_seq++, true).session, nullptr);

  // Undecodable buffer.
  const std::string junk = "definitely not a flatbuffer";
  EXPECT_EQ(manager_.OnMessage("frame.x", junk.data(), junk.size(), 0).reason,
            DropReason::kUndecodable);
  // Unknown topic.
  FrameData d;
  d.session = "good";
  d.seq = 100;
  d.fps = 30;
  d.positions = m.frame(0);
  d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
  EXPECT_EQ(SendRaw("telemetry.good", d).reason, DropReason::kUnknownTopic);
  // Session in the payload differs from the topic.
  EXPECT_EQ(SendRaw("frame.other", d).reason, DropReason::kSessionMismatch);
  // Frame before any skeleton.
  EXPECT_EQ(Send(m, "fresh", 1, 1, false).reason, DropReason::kNoSkeleton);
  // Wrong position count.
  d.seq = good_seq;
  d.num_positions -= 3;
  EXPECT_EQ(SendRaw("frame.good", d).reason, DropReason::kWrongPositionCount);
  // NaN.
  std::vector<float> nan(m.frame(1), m.frame(1) + m.num_joints() * 3);
  nan[7] = std::numeric_limits<float>::quiet_NaN();
  d.positions = nan.data();
  d.num_positions = nan.size();
  EXPECT_EQ(SendRaw("frame.good", d).reason, DropReason::kNonFinite);
  nan[7] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(SendRaw("frame.good", d).reason, DropReason::kNonFinite);
  // Seq going backwards (and repeating).
  ASSERT_NE(Send(m, "good", 1, good_seq++, false).session, nullptr);
  EXPECT_EQ(Send(m, "good", 2, good_seq - 1, false).reason,
            DropReason::kSeqBackwards);
  EXPECT_EQ(Send(m, "good", 2, 1, false).reason, DropReason::kSeqBackwards);
  // Bad skeleton (parents inconsistent) and an unmappable rig.
  Skeleton broken = m.skeleton;
  broken.parents[1] = 5;
  d.skeleton = &broken;
  d.session = "rig";
  d.positions = m.frame(0);
  d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
  EXPECT_EQ(SendRaw("frame.rig", d).reason, DropReason::kBadSkeleton);
  Skeleton alien = m.skeleton;
  for (size_t j = 0; j < alien.names.size(); ++j) {
    alien.names[j] = "bone" + std::to_string(j);
  }
  d.skeleton = &alien;
  EXPECT_EQ(SendRaw("frame.rig", d).reason, DropReason::kUnmappableSkeleton);
  // Bad fps on a first frame.
  d.skeleton = &m.skeleton;
  d.fps = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(SendRaw("frame.rig", d).reason, DropReason::kBadFps);
  // A malformed multipart (reported by the subscriber).
  manager_.CountMalformed();

  for (DropReason r :
       {DropReason::kUndecodable, DropReason::kUnknownTopic,
        DropReason::kSessionMismatch, DropReason::kNoSkeleton,
        DropReason::kWrongPositionCount, DropReason::kSeqBackwards,
        DropReason::kBadSkeleton, DropReason::kUnmappableSkeleton,
        DropReason::kBadFps, DropReason::kMalformedMessage}) {
    EXPECT_GE(Drops(r), 1u) << DropReasonName(r);
  }
  EXPECT_EQ(Drops(DropReason::kNonFinite), 2u);
  EXPECT_EQ(Drops(DropReason::kSeqBackwards), 2u);
  // The good session carried on through all of it.
  for (int f = 2; f < m.num_frames; ++f) {
    ASSERT_NE(Send(m, "good", f, good_seq++, false).session, nullptr);
  }
  auto good = manager_.Find("good");
  ASSERT_NE(good, nullptr);
  EXPECT_EQ(good->analyzer->source_frames(), m.num_frames);
  EXPECT_EQ(manager_.num_sessions(), 1u);
}

TEST_F(SessionManagerTest, SeqGapsAreCountedNotDropped) {
  const Motion m = Load(kBandai);
  ASSERT_NE(Send(m, "a", 0, 10, true).session, nullptr);
  ASSERT_NE(Send(m, "a", 1, 15, false).session, nullptr);
  EXPECT_EQ(manager_.counters().seq_gap_frames, 4u);
}

TEST_F(SessionManagerTest, TwoSessionsWithDifferentRigsAtOnce) {
  const Motion bvh = Load(kBandai);
  const Motion amc = Load(kHdm05);
  ASSERT_NE(bvh.num_joints(), amc.num_joints());
  int closed_bvh = 0, closed_amc = 0;
  // HDM05 runs at 120 Hz, Bandai at 30 Hz: four AMC frames per BVH frame.
  const int n = std::min(bvh.num_frames, amc.num_frames / 4);
  for (int f = 0; f < n; ++f) {
    IngestResult r = Send(bvh, "bandai", f, f + 1, f == 0);
    ASSERT_NE(r.session, nullptr);
    closed_bvh += r.intervals_closed;
    for (int k = 0; k < 4; ++k) {
      IngestResult q =
          Send(amc, "hdm05", 4 * f + k, 4 * f + k + 1, f == 0 && k == 0);
      ASSERT_NE(q.session, nullptr);
      closed_amc += q.intervals_closed;
    }
  }
  EXPECT_EQ(manager_.num_sessions(), 2u);
  EXPECT_GT(closed_bvh, 0);
  EXPECT_GT(closed_amc, 0);
  auto a = manager_.Find("bandai");
  auto b = manager_.Find("hdm05");
  EXPECT_EQ(a->skeleton.num_joints(), bvh.num_joints());
  EXPECT_EQ(b->skeleton.num_joints(), amc.num_joints());
  AnalyzedMotion wa, wb;
  EXPECT_TRUE(a->analyzer->BuildWindow(&wa));
  EXPECT_TRUE(b->analyzer->BuildWindow(&wb));
  EXPECT_EQ(manager_.counters().dropped_total(), 0u);
}

TEST_F(SessionManagerTest, ChangedSkeletonResetsThatSessionOnly) {
  const Motion bvh = Load(kBandai);
  const Motion amc = Load(kHdm05);
  for (int f = 0; f < 20; ++f) {
    ASSERT_NE(Send(bvh, "a", f, f + 1, f == 0).session, nullptr);
    ASSERT_NE(Send(bvh, "b", f, f + 1, f == 0).session, nullptr);
  }
  // The same skeleton again is not a change.
  ASSERT_NE(Send(bvh, "a", 20, 21, true).session, nullptr);
  EXPECT_EQ(manager_.counters().sessions_reset, 0u);
  EXPECT_EQ(manager_.Find("a")->analyzer->source_frames(), 21);
  // Session a switches to the HDM05 rig; seq may restart after a reset.
  ASSERT_NE(Send(amc, "a", 0, 1, true).session, nullptr);
  EXPECT_EQ(manager_.counters().sessions_reset, 1u);
  EXPECT_EQ(manager_.Find("a")->analyzer->source_frames(), 1);
  EXPECT_EQ(manager_.Find("a")->skeleton.num_joints(), amc.num_joints());
  EXPECT_EQ(manager_.Find("b")->analyzer->source_frames(), 20);
  // Old-rig frames on a are now the wrong size.
  EXPECT_EQ(Send(bvh, "a", 21, 2, false).reason,
            DropReason::kWrongPositionCount);
  ASSERT_NE(Send(bvh, "b", 20, 21, false).session, nullptr);
}

TEST_F(SessionManagerTest, QuietSessionsAreDroppedAfterTheTimeout) {
  const Motion m = Load(kBandai);
  ASSERT_NE(Send(m, "old", 0, 1, true, 0).session, nullptr);
  ASSERT_NE(Send(m, "new", 0, 1, true, 900000).session, nullptr);
  EXPECT_EQ(manager_.DropIdle(1500000), 1);
  EXPECT_EQ(manager_.Find("old"), nullptr);
  EXPECT_NE(manager_.Find("new"), nullptr);
  EXPECT_EQ(manager_.counters().sessions_expired, 1u);
  // Coming back needs a skeleton again.
  EXPECT_EQ(Send(m, "old", 1, 2, false, 1600000).reason,
            DropReason::kNoSkeleton);
}

}  // namespace
}  // namespace kinematch
