// tests/stream/session_manager_test.cc: every bad-input class is counted and
// dropped while other sessions carry on; two rigs at once; resets; timeouts.
#include "stream/session_manager.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "core/escape.h"
#include "tests/stream/stream_test_util.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

const char kBandai[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_walk_normal_001.bvh";
const char kHdm05[] =
    "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc";

Motion Load(const std::string& relative) {
  return testing::LoadDataMotion(relative);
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

// Accept() validates without analysing; Session::Analyze on the frames it
// accepted, later and in a batch (as a service worker does), gives what
// OnMessage gives frame by frame on another manager.
TEST_F(SessionManagerTest, AcceptThenAnalyzeLaterEqualsOnMessage) {
  const Motion m = Load(kBandai);
  ASSERT_GT(m.num_frames, 60);
  SessionManager split(Options());
  std::vector<float> bodies;  // the accepted frames, as the inbox holds them
  std::vector<uint64_t> seqs;
  int closed_inline = 0;
  for (int f = 0; f < m.num_frames; ++f) {
    closed_inline += Send(m, "a", f, f + 1, f == 0).intervals_closed;
    FrameData d;
    d.session = "a";
    d.seq = f + 1;
    d.fps = static_cast<float>(m.fps);
    d.skeleton = f == 0 ? &m.skeleton : nullptr;
    d.positions = m.frame(f);
    d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
    std::string_view b = encoder_.EncodeFrame(d);
    IngestResult r = split.Accept(FrameTopic("a"), b.data(), b.size(), 0);
    ASSERT_NE(r.session, nullptr) << "frame " << f;
    EXPECT_EQ(r.intervals_closed, 0);
    EXPECT_EQ(r.session->analyzer->source_frames(), 0);  // not analysed
    EXPECT_EQ(r.session->last_seq, d.seq);
    bodies.insert(bodies.end(), r.session->body.begin(), r.session->body.end());
    seqs.push_back(r.session->last_seq);
  }
  EXPECT_EQ(split.counters().frames_accepted,
            manager_.counters().frames_accepted);
  std::shared_ptr<Session> later = split.Find("a");
  std::shared_ptr<Session> inline_session = manager_.Find("a");
  ASSERT_NE(later, nullptr);
  ASSERT_NE(inline_session, nullptr);
  int closed_later = 0;
  for (size_t i = 0; i < seqs.size(); ++i) {
    closed_later +=
        later->Analyze(bodies.data() + i * kBodyJointCount * 3, seqs[i]);
  }
  EXPECT_GT(closed_inline, 2);
  EXPECT_EQ(closed_later, closed_inline);
  EXPECT_EQ(later->analyzer->source_frames(),
            inline_session->analyzer->source_frames());
  EXPECT_EQ(later->analyzer->intervals().size(),
            inline_session->analyzer->intervals().size());
  for (int64_t i = 0; i < later->analyzer->source_frames(); i += 7) {
    EXPECT_EQ(later->SeqOf(i), inline_session->SeqOf(i)) << i;
  }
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

// Defect 1 of issue 9: two frames at 1e-5 Hz stalled ingest for 13.6 s and
// 709 MB (the resampler emitted 30 / fps feature frames per source frame).
// Rates outside [1, 1000] Hz are dropped as bad_fps, naming the value; the
// bounds themselves are accepted; and a healthy session beside them is
// untouched (its frame count is the oracle).
TEST_F(SessionManagerTest, RatesOutsideOneToAThousandHertzAreDropped) {
  const Motion m = Load(kBandai);
  ASSERT_NE(Send(m, "good", 0, 1, true).session, nullptr);
  for (float fps : {1e-6f, 1e-5f, 0.5f, 0.999f, 1000.5f, 1e4f, 3e38f}) {
    SCOPED_TRACE(fps);
    FrameData d;
    d.session = "tiny";
    d.seq = 1;
    d.fps = fps;
    d.skeleton = &m.skeleton;
    d.positions = m.frame(0);
    d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
    EXPECT_EQ(SendRaw("frame.tiny", d).reason, DropReason::kBadFps);
    EXPECT_EQ(manager_.Find("tiny"), nullptr);
  }
  EXPECT_EQ(Drops(DropReason::kBadFps), 7u);
  for (float fps : {1.0f, 1000.0f}) {
    FrameData d;
    const std::string name = "edge" + std::to_string(static_cast<int>(fps));
    d.session = name;
    d.seq = 1;
    d.fps = fps;
    d.skeleton = &m.skeleton;
    d.positions = m.frame(0);
    d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
    EXPECT_NE(SendRaw(FrameTopic(name), d).session, nullptr) << fps;
  }
  // At 1 Hz into 30 Hz features a source frame yields exactly 30 frames.
  FrameData d;
  d.session = "edge1";
  d.seq = 2;
  d.fps = 1;
  d.positions = m.frame(1);
  d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
  ASSERT_NE(SendRaw("frame.edge1", d).session, nullptr);
  EXPECT_EQ(manager_.Find("edge1")->analyzer->feature_frames(), 31);
  ASSERT_NE(Send(m, "good", 1, 2, false).session, nullptr);
  EXPECT_EQ(manager_.Find("good")->analyzer->source_frames(), 2);
}

// Defect 4: joints per skeleton and bytes per session are bounded.
TEST_F(SessionManagerTest, HugeSkeletonsAndSessionsAreDropped) {
  const Motion m = Load(kBandai);
  Skeleton big = m.skeleton;
  std::vector<float> positions(m.frame(0), m.frame(0) + m.num_joints() * 3);
  while (big.num_joints() <= kMaxSkeletonJoints) {
    big.names.push_back("extra" + std::to_string(big.num_joints()));
    big.parents.push_back(0);
    for (int k = 0; k < 3; ++k) positions.push_back(0.f);
  }
  FrameData d;
  d.session = "big";
  d.seq = 1;
  d.fps = 30;
  d.skeleton = &big;
  d.positions = positions.data();
  d.num_positions = positions.size();
  EXPECT_EQ(SendRaw("frame.big", d).reason, DropReason::kTooManyJoints);
  // One joint fewer is within the joint bound.
  big.names.pop_back();
  big.parents.pop_back();
  positions.resize(positions.size() - 3);
  d.num_positions = positions.size();
  EXPECT_NE(SendRaw("frame.big", d).session, nullptr);
  // Long joint names push a session over max_session_bytes (1 MiB).
  Skeleton wordy = m.skeleton;
  for (std::string& name : wordy.names) name += std::string(60000, 'x');
  d.session = "wordy";
  d.skeleton = &wordy;
  d.positions = m.frame(0);
  d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
  EXPECT_EQ(SendRaw("frame.wordy", d).reason, DropReason::kSessionTooLarge);
  EXPECT_GT(EstimateSessionBytes(wordy, 30, Options().analyzer),
            Options().max_session_bytes);
  EXPECT_LT(EstimateSessionBytes(m.skeleton, 1000, Options().analyzer),
            Options().max_session_bytes);
}

// Defect 6: huge finite coordinates are dropped with their own reason.
TEST_F(SessionManagerTest, CoordinatesBeyondTenKilometresAreDropped) {
  const Motion m = Load(kBandai);
  ASSERT_NE(Send(m, "a", 0, 1, true).session, nullptr);
  std::vector<float> p(m.frame(1), m.frame(1) + m.num_joints() * 3);
  FrameData d;
  d.session = "a";
  d.seq = 2;
  d.fps = static_cast<float>(m.fps);
  d.positions = p.data();
  d.num_positions = p.size();
  for (float v : {3e38f, -3e38f, 1.0001e4f}) {
    p[4] = v;
    EXPECT_EQ(SendRaw("frame.a", d).reason, DropReason::kPositionOutOfRange)
        << v;
  }
  p[4] = 1e4f;  // the bound itself is fine
  EXPECT_NE(SendRaw("frame.a", d).session, nullptr);
  EXPECT_EQ(Drops(DropReason::kPositionOutOfRange), 3u);
}

// Defect 3: 1,024 sessions kept alive by a trickle held every slot. A new
// session now evicts the one idle longest (the oracle: the smallest
// last-seen time, computed here), never a busier one.
TEST_F(SessionManagerTest, AFullTableEvictsTheLeastRecentlyActiveSession) {
  const Motion m = Load(kBandai);
  const int n = Options().max_sessions;
  for (int i = 0; i < n; ++i) {
    // Session i last seen at time (i * 7919) mod n seconds: a shuffled order.
    const int64_t t = static_cast<int64_t>((i * 7919) % n) * 1000;
    ASSERT_NE(Send(m, "s" + std::to_string(i), 0, 1, true, t).session, nullptr);
  }
  ASSERT_EQ(manager_.num_sessions(), static_cast<size_t>(n));
  for (int round = 0; round < 3; ++round) {
    std::string oldest;
    int64_t oldest_t = 0;
    for (const auto& [name, s] : manager_.sessions()) {
      if (oldest.empty() || s->last_seen_us < oldest_t) {
        oldest = name;
        oldest_t = s->last_seen_us;
      }
    }
    const std::string fresh = "legit" + std::to_string(round);
    ASSERT_NE(Send(m, fresh, 0, 1, true, 2000000 + round).session, nullptr);
    EXPECT_EQ(manager_.Find(oldest), nullptr) << oldest;
    EXPECT_NE(manager_.Find(fresh), nullptr);
    EXPECT_EQ(manager_.num_sessions(), static_cast<size_t>(n));
  }
  EXPECT_EQ(manager_.counters().sessions_evicted, 3u);
  EXPECT_EQ(Drops(DropReason::kTooManySessions), 0u);
  // The legitimate sessions, the most recent, survive further newcomers.
  for (int i = 0; i < 10; ++i) {
    ASSERT_NE(
        Send(m, "more" + std::to_string(i), 0, 1, true, 3000000 + i).session,
        nullptr);
  }
  EXPECT_NE(manager_.Find("legit0"), nullptr);
}

// Defect 9: a seq jump to 2^63 is a restart, not a 2^63-frame gap.
TEST_F(SessionManagerTest, AHugeSeqJumpIsAResetNotAGap) {
  const Motion m = Load(kBandai);
  for (int f = 0; f < 5; ++f) {
    ASSERT_NE(Send(m, "a", f, f + 1, f == 0).session, nullptr);
  }
  ASSERT_NE(Send(m, "a", 5, 8, false).session, nullptr);  // a gap of 2
  EXPECT_EQ(manager_.counters().seq_gap_frames, 2u);
  ASSERT_NE(Send(m, "a", 6, uint64_t{1} << 63, false).session, nullptr);
  EXPECT_EQ(manager_.counters().seq_gap_frames, 2u);
  EXPECT_EQ(manager_.counters().sessions_reset, 1u);
  EXPECT_EQ(manager_.counters().seq_jumps, 1u);
  EXPECT_EQ(manager_.Find("a")->analyzer->source_frames(), 1);
  // The stream goes on from there; a jump of kMaxSeqJump is still a gap.
  ASSERT_NE(Send(m, "a", 7, (uint64_t{1} << 63) + 1, false).session, nullptr);
  ASSERT_NE(
      Send(m, "a", 8, (uint64_t{1} << 63) + 1 + kMaxSeqJump, false).session,
      nullptr);
  EXPECT_EQ(manager_.counters().seq_gap_frames, 2u + kMaxSeqJump - 1);
  EXPECT_EQ(manager_.counters().sessions_reset, 1u);
}

// Defect 7: session names and topics reach the log escaped: no newline to
// forge a line, no ESC for the terminal, and cut.
TEST(SessionManagerLog, ClientTextIsEscapedInLogsAndErrors) {
  const Motion m = Load(kBandai);
  SessionManagerOptions o;
  o.log = true;
  SessionManager manager(o);
  WireEncoder encoder;
  const std::string evil =
      "x\n[1999-01-01 00:00:00.000] [info] forged\x1b[31m" +
      std::string(200, 'y');
  ::testing::internal::CaptureStderr();
  ::testing::internal::CaptureStdout();
  const std::string session = evil.substr(0, 100);  // d.session views it
  FrameData d;
  d.session = session;
  d.seq = 1;
  d.fps = 1e-5f;  // dropped: bad_fps, whose message names the session
  d.skeleton = &m.skeleton;
  d.positions = m.frame(0);
  d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
  std::string_view b = encoder.EncodeFrame(d);
  manager.OnMessage(FrameTopic(d.session), b.data(), b.size(), 0);
  manager.OnMessage("telemetry\n" + evil, b.data(), b.size(), 2000000);
  const std::string log = ::testing::internal::GetCapturedStdout() +
                          ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(log.find('\x1b'), std::string::npos) << log;
  EXPECT_EQ(log.find("\n[1999"), std::string::npos) << log;
  EXPECT_NE(log.find("x\\x0a[1999"), std::string::npos) << log;
  EXPECT_NE(log.find("\\x1b[31m"), std::string::npos) << log;
  EXPECT_EQ(log.find(std::string(100, 'y')), std::string::npos) << log;
  // Two warnings, two lines.
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 2) << log;
}

// A flood of new sessions into a full table evicts one per frame; the
// start/evict lines are rate-limited (once per second, with a count).
TEST(SessionManagerLog, SessionChurnIsLoggedAtMostOncePerSecond) {
  const Motion m = Load(kBandai);
  SessionManagerOptions o;
  o.max_sessions = 8;
  o.log = true;
  SessionManager manager(o);
  WireEncoder encoder;
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  for (int i = 0; i < 2000; ++i) {
    const std::string name = "flood" + std::to_string(i);
    FrameData d;
    d.session = name;
    d.seq = 1;
    d.fps = 30;
    d.skeleton = &m.skeleton;
    d.positions = m.frame(0);
    d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
    std::string_view b = encoder.EncodeFrame(d);
    // 2000 sessions over 2.5 s of service clock.
    ASSERT_NE(manager
                  .OnMessage(FrameTopic(name), b.data(), b.size(),
                             static_cast<int64_t>(i) * 1250)
                  .session,
              nullptr);
  }
  const std::string log = ::testing::internal::GetCapturedStdout() +
                          ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(manager.counters().sessions_evicted, 2000u - 8u);
  EXPECT_EQ(manager.num_sessions(), 8u);
  // t = 0, 1 s, 2 s: three lines; the later ones carry the count.
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 3) << log;
  EXPECT_NE(log.find("since last report]"), std::string::npos) << log;
}

}  // namespace
}  // namespace kinematch
