// tests/tools/performance_test.cc: the performance protocol's join and its
// scoring (tools/eval/performance.h) on small hand-made motions and
// MatchSet streams, against figures worked out by hand.
#include "tools/eval/performance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace kinematch::tools {
namespace {

// One joint ("root") at x = x0 + f, y = 1, z = z0, for `frames` frames.
Motion Line(int frames, double fps, float x0, float z0) {
  Motion m;
  m.skeleton.names = {"root"};
  m.skeleton.parents = {-1};
  m.skeleton.offsets = {Eigen::Vector3f::Zero()};
  m.fps = fps;
  m.num_frames = frames;
  for (int f = 0; f < frames; ++f) {
    m.positions.insert(m.positions.end(), {x0 + f, 1.0f, z0});
  }
  return m;
}

TEST(Performance, JoinMovesBlendsAndMarksTheBoundary) {
  // Two 10-frame clips at the stream rate, a 2-frame blend.
  PerformanceStream p;
  ASSERT_TRUE(BuildPerformance({Line(10, 10, 0, 0), Line(10, 10, 100, 50)},
                               {"a", "b"}, {"A", "B"}, 10, 0.2, &p)
                  .ok());
  // 10 + 10 - 2 frames; b's first frame is moved onto a's frame 8 (x 8,
  // z 0); the blend fades from a to the moved b over frames 8 and 9.
  ASSERT_EQ(p.motion.num_frames, 18);
  auto x = [&](int f) { return p.motion.frame(f)[0]; };
  auto z = [&](int f) { return p.motion.frame(f)[2]; };
  EXPECT_FLOAT_EQ(x(7), 7);
  // Frame 8: a at 8, moved b at 8 (its frame 0), weight 1/3: 8.
  EXPECT_FLOAT_EQ(x(8), 8);
  // Frame 9: a at 9, moved b at 9, weight 2/3: 9.
  EXPECT_FLOAT_EQ(x(9), 9);
  // Frame 10 is moved b's frame 2: x 8 + 2, z 0.
  EXPECT_FLOAT_EQ(x(10), 10);
  EXPECT_FLOAT_EQ(z(10), 0);
  EXPECT_FLOAT_EQ(p.motion.frame(17)[1], 1);
  ASSERT_EQ(p.spans.size(), 2u);
  EXPECT_EQ(p.spans[0].begin, 0);
  EXPECT_EQ(p.spans[0].end, 9);  // the blend's middle
  EXPECT_EQ(p.spans[1].begin, 9);
  EXPECT_EQ(p.spans[1].end, 18);
  EXPECT_EQ(p.spans[1].label, "B");
}

TEST(Performance, JoinResamplesAndRefusesOtherRigs) {
  PerformanceStream p;
  // 30 Hz -> 120 Hz: 4 (frames - 1) + 1 frames, linear in between.
  ASSERT_TRUE(
      BuildPerformance({Line(10, 30, 0, 0)}, {"a"}, {"A"}, 120, 0.1, &p).ok());
  EXPECT_EQ(p.motion.num_frames, 37);
  EXPECT_FLOAT_EQ(p.motion.frame(2)[0], 0.5f);
  Motion other = Line(10, 10, 0, 0);
  other.skeleton.names = {"hips"};
  EXPECT_FALSE(BuildPerformance({Line(10, 10, 0, 0), other}, {"a", "b"},
                                {"A", "B"}, 10, 0.2, &p)
                   .ok());
}

TEST(Performance, ScoresMatchSetsAndEventsByTheClipAtTheirSeq) {
  // Clips A [0, 40) and B [40, 100) at 10 Hz (seq = frame + 1).
  const std::vector<ClipSpan> spans = {{"a", "A", 0, 40}, {"b", "B", 40, 100}};
  auto m = [](uint64_t seq, const char* label) {
    ReceivedMatch r;
    r.seq = seq;
    r.window_first_seq = seq > 10 ? seq - 9 : 1;
    r.window_frames = static_cast<uint32_t>(seq - r.window_first_seq + 1);
    r.label = label;
    return r;
  };
  const std::vector<ReceivedMatch> sets = {
      m(11, "B"), m(21, "A"), m(31, "A"), m(40, "A"),  // A: right at 2 s
      m(46, "A"), m(56, "B"), m(66, "B"), m(76, "A"),  // B: right at 1.5 s
      m(86, "B"), m(96, "")};                          // ends on nothing
  const std::vector<ReceivedEvent> events = {
      {true, "A", 12, 30},   // 0.5 s later (frame 16): A, right
      {false, "A", 12, 50},  // ends are not scored
      {true, "B", 37, 60},   // starts 0.3 s before B: finds B; frame 41: B
      {true, "A", 71, 80},   // frame 75: B, wrong
  };
  const PerformanceScore s = ScorePerformance(spans, sets, events, 10);
  EXPECT_EQ(s.clips, 2);
  EXPECT_EQ(s.matchsets, 10);
  // Last MatchSet of A (seq 40, frame 39) names A; of B (seq 96) nothing.
  EXPECT_EQ(s.end_right, 1);
  // Second halves: A from frame 20 (half of 40, >= 5): seqs 21, 31, 40, all
  // A; B from frame 70: seqs 76 (A), 86 (B), 96 (none).
  EXPECT_EQ(s.second_half, 6);
  EXPECT_EQ(s.second_half_right, 4);
  // Onsets: A first right at frame 20: 2.0 s; B at frame 55: 1.5 s.
  ASSERT_EQ(s.onsets.size(), 2u);
  EXPECT_DOUBLE_EQ(s.onsets[0], 2.0);
  EXPECT_DOUBLE_EQ(s.onsets[1], 1.5);
  EXPECT_DOUBLE_EQ(s.onset_percentile(50), 2.0);
  EXPECT_EQ(s.events, 3);
  EXPECT_EQ(s.events_right, 2);
  EXPECT_EQ(s.clips_found, 2);
  EXPECT_DOUBLE_EQ(s.recall(), 1.0);
  // Heard at the Started events' last_seq: A at frame 29 (2.9 s into A), B
  // at frame 59 (1.9 s into B).
  ASSERT_EQ(s.event_delays.size(), 2u);
  EXPECT_DOUBLE_EQ(s.event_delays[0], 2.9);
  EXPECT_DOUBLE_EQ(s.event_delays[1], 1.9);
  // A clip never named counts as never.
  const PerformanceScore never =
      ScorePerformance(spans, {m(11, "A")}, {}, 10, false);
  EXPECT_TRUE(std::isinf(never.onsets[1]));
  EXPECT_EQ(never.events, 0);
}

// The event log's categories, judged 0.5 s after the event's start as the
// precision is: clips A [0, 40), B [40, 100), C [100, 130) at 10 Hz.
TEST(Performance, EventCategoryNamesTheClipAHalfSecondIn) {
  const std::vector<ClipSpan> spans = {
      {"a", "A", 0, 40}, {"b", "B", 40, 100}, {"c", "C", 100, 130}};
  auto category = [&](const char* label, uint64_t first_seq, int* clip) {
    return std::string(
        EventCategory(spans, {true, label, first_seq, first_seq}, 10, clip));
  };
  int clip = -1;
  EXPECT_EQ(category("B", 37, &clip), "right");  // frame 36 + 5 = 41: B
  EXPECT_EQ(clip, 1);
  EXPECT_EQ(category("A", 37, &clip), "late");  // A after B began
  EXPECT_EQ(category("C", 37, &clip), "early");
  EXPECT_EQ(category("D", 37, &clip), "other");
  EXPECT_EQ(category("A", 35, &clip), "right");  // frame 39: still A
  EXPECT_EQ(clip, 0);
  EXPECT_EQ(category("B", 35, &clip), "early");
  EXPECT_EQ(category("C", 120, &clip), "right");  // past the end: the last
  EXPECT_EQ(clip, 2);
  EXPECT_EQ(category("B", 120, &clip), "late");
  EXPECT_EQ(EventCategory({}, {true, "A", 1, 1}, 10, &clip),
            std::string("other"));
}

// --perform-inprocess asks for the in-process replay, and the runs' serve
// flags are split as for the streamed protocol.
TEST(Performance, FlagsSelectTheReplayAndSplitTheRuns) {
  PerformanceFlags pf;
  Flags flags("eval", "");
  pf.Register(&flags);
  ASSERT_EQ(flags.Parse({"--perform-inprocess", "--perform-runs",
                         "a=;b=--switch-exclusive 3 --window-mode fixed"}),
            -1);
  PerformanceConfig c;
  ASSERT_EQ(pf.ToConfig(&c), "");
  EXPECT_TRUE(c.inprocess);
  ASSERT_EQ(c.runs.size(), 2u);
  EXPECT_EQ(c.run_names[1], "b");
  EXPECT_EQ(c.runs[1], (std::vector<std::string>{"--switch-exclusive", "3",
                                                 "--window-mode", "fixed"}));
  PerformanceFlags streamed;
  Flags plain("eval", "");
  streamed.Register(&plain);
  ASSERT_EQ(plain.Parse({}), -1);
  PerformanceConfig d;
  ASSERT_EQ(streamed.ToConfig(&d), "");
  EXPECT_FALSE(d.inprocess);
}

}  // namespace
}  // namespace kinematch::tools
