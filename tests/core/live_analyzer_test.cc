// tests/core/live_analyzer_test.cc: the live (frame by frame) analysis equals
// the batch one (AnalyzeMotion) on the same real frames, bit for bit.
#include "core/live_analyzer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/database.h"
#include "tests/core/real_body.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::LoadBody;

bool SameFloats(const float* a, const float* b, size_t n) {
  return std::memcmp(a, b, n * sizeof(float)) == 0;
}

void ExpectSameArc(const ArcFeature& a, const ArcFeature& b) {
  EXPECT_TRUE(SameFloats(a.normal.data(), b.normal.data(), 3));
  EXPECT_TRUE(SameFloats(a.u.data(), b.u.data(), 3));
  EXPECT_TRUE(SameFloats(a.center.data(), b.center.data(), 3));
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.sphere_radius, b.sphere_radius);
  EXPECT_TRUE(SameFloats(a.p_start.data(), b.p_start.data(), 3));
  EXPECT_TRUE(SameFloats(a.p_end.data(), b.p_end.data(), 3));
  EXPECT_EQ(a.theta_start, b.theta_start);
  EXPECT_EQ(a.theta_end, b.theta_end);
  EXPECT_EQ(a.knot_frames, b.knot_frames);
  EXPECT_EQ(a.knot_thetas, b.knot_thetas);
}

void ExpectSameInterval(const KineticInterval& a, const KineticInterval& b,
                        int shift_b) {
  ASSERT_EQ(a.start, b.start - shift_b);
  ASSERT_EQ(a.end, b.end - shift_b);
  ASSERT_EQ(a.arcs.size(), b.arcs.size());
  for (size_t j = 0; j < a.arcs.size(); ++j)
    ExpectSameArc(a.arcs[j], b.arcs[j]);
}

// Whole stream, window off, Finish(): everything equals AnalyzeMotion.
void CheckIncrementalEqualsBatch(const std::string& file) {
  const BodyMotion body = LoadBody(file);
  ASSERT_GT(body.num_frames, 0);
  LiveAnalyzerOptions options;
  options.window_seconds = 0;  // keep everything
  const AnalyzedMotion batch = AnalyzeMotion(body, options.analysis);

  LiveAnalyzer live(options, body.fps);
  int closed = 0;
  for (int f = 0; f < body.num_frames; ++f) {
    closed += live.AddFrame(body.positions.data() +
                            static_cast<size_t>(f) * kBodyJointCount * 3);
  }
  live.Finish();
  AnalyzedMotion incremental;
  ASSERT_TRUE(live.BuildWindow(&incremental));
  EXPECT_EQ(live.window_start(), 0);

  ASSERT_EQ(incremental.seq.num_frames, batch.seq.num_frames);
  ASSERT_EQ(incremental.seq.features.size(), batch.seq.features.size());
  EXPECT_TRUE(SameFloats(incremental.seq.features.data(),
                         batch.seq.features.data(), batch.seq.features.size()));
  EXPECT_TRUE(SameFloats(incremental.seq.tracks.data(), batch.seq.tracks.data(),
                         batch.seq.tracks.size()));
  EXPECT_EQ(incremental.seq.body_size, batch.seq.body_size);

  ASSERT_EQ(incremental.intervals.size(), batch.intervals.size());
  EXPECT_GT(batch.intervals.size(), 3u);
  EXPECT_GE(closed, static_cast<int>(batch.intervals.size()) - 1);
  for (size_t i = 0; i < batch.intervals.size(); ++i) {
    ExpectSameInterval(incremental.intervals[i], batch.intervals[i], 0);
  }
  ASSERT_EQ(incremental.segments.size(), batch.segments.size());
  EXPECT_GT(batch.segments.size(), 1u);
  for (size_t s = 0; s < batch.segments.size(); ++s) {
    EXPECT_EQ(incremental.segments[s].start, batch.segments[s].start);
    EXPECT_EQ(incremental.segments[s].end, batch.segments[s].end);
  }
  EXPECT_EQ(incremental.interval_means, batch.interval_means);
  EXPECT_EQ(incremental.segment_descriptors, batch.segment_descriptors);
}

TEST(LiveAnalyzer, IncrementalEqualsBatchOnBandaiBvh) {
  CheckIncrementalEqualsBatch(
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_walk_normal_001.bvh");
}

TEST(LiveAnalyzer, IncrementalEqualsBatchOnHdm05Amc) {
  CheckIncrementalEqualsBatch(
      "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc");
}

// Sliding window with compaction: every closed interval in every window is
// a batch interval (same boundaries and arcs, shifted by the window start),
// and the window never exceeds its length plus one open interval.
TEST(LiveAnalyzer, SlidingWindowHoldsWholeBatchIntervals) {
  const BodyMotion body = LoadBody(
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_dance-short_normal_001.bvh");
  ASSERT_GT(body.num_frames, 0);
  LiveAnalyzerOptions options;
  options.window_seconds = 2.0;
  const AnalyzedMotion batch = AnalyzeMotion(body, options.analysis);
  LiveAnalyzer live(options, body.fps);
  AnalyzedMotion window;
  int windows = 0;
  for (int f = 0; f < body.num_frames; ++f) {
    live.AddFrame(body.positions.data() +
                  static_cast<size_t>(f) * kBodyJointCount * 3);
    if (f % 7 != 0 || !live.BuildWindow(&window)) continue;
    ++windows;
    const int w0 = live.window_start();
    EXPECT_EQ(window.seq.num_frames, live.window_end() - w0);
    // Features equal the batch frames from w0.
    ASSERT_LE(live.window_end(), batch.seq.num_frames);
    EXPECT_TRUE(SameFloats(window.seq.features.data(), batch.seq.feature(w0),
                           window.seq.features.size()));
    // The closed intervals are batch intervals; the last may be provisional.
    size_t k = 0;
    while (k < batch.intervals.size() && batch.intervals[k].start < w0) ++k;
    for (size_t i = 0; i < window.intervals.size(); ++i) {
      const KineticInterval& iv = window.intervals[i];
      EXPECT_GE(iv.start, 0);
      EXPECT_LE(iv.end, window.seq.num_frames);
      if (k + i < batch.intervals.size() &&
          batch.intervals[k + i].end <= live.window_end() &&
          i + 1 < window.intervals.size()) {
        ExpectSameInterval(iv, batch.intervals[k + i], w0);
      }
    }
    for (const FrameRange& r : window.segments) {
      EXPECT_GE(r.start, 0);
      EXPECT_LE(r.end, window.seq.num_frames);
      EXPECT_LT(r.start, r.end);
    }
    EXPECT_EQ(window.interval_means.size(),
              window.intervals.size() * window.seq.dims);
  }
  EXPECT_GT(windows, 10);
  // Bounded memory: only about two windows of frames are held.
  EXPECT_LE(live.feature_frames() - live.held_start(),
            2 * static_cast<int>(options.window_seconds * 30) + 64);
}

bool SameWindow(const AnalyzedMotion& a, const AnalyzedMotion& b) {
  if (a.seq.features != b.seq.features || a.seq.tracks != b.seq.tracks ||
      a.intervals.size() != b.intervals.size() ||
      a.segments.size() != b.segments.size() ||
      a.interval_means != b.interval_means) {
    return false;
  }
  for (size_t i = 0; i < a.intervals.size(); ++i) {
    if (a.intervals[i].start != b.intervals[i].start ||
        a.intervals[i].end != b.intervals[i].end) {
      return false;
    }
  }
  for (size_t i = 0; i < a.segments.size(); ++i) {
    if (a.segments[i].start != b.segments[i].start ||
        a.segments[i].end != b.segments[i].end) {
      return false;
    }
  }
  return true;
}

// Suffix windows (BuildWindowFrom): from the fixed window's own start it is
// BuildWindow's window exactly; from every boundary Boundaries() lists, its
// features are the batch frames from SnapStart(), its intervals tile the
// window from frame 0 to its end (less a tail too short to be an interval),
// and those wholly closed before the tail
// are the batch intervals (a head cut from a closed interval is refitted).
TEST(LiveAnalyzer, SuffixWindowsStartAtBoundariesAndTile) {
  const BodyMotion body = LoadBody(
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_dance-short_normal_001.bvh");
  ASSERT_GT(body.num_frames, 0);
  LiveAnalyzerOptions options;
  options.window_seconds = 3.0;
  const AnalyzedMotion batch = AnalyzeMotion(body, options.analysis);
  LiveAnalyzer live(options, body.fps);
  AnalyzedMotion fixed, suffix;
  std::vector<int> starts;
  int suffixes = 0;
  for (int f = 0; f < body.num_frames; ++f) {
    live.AddFrame(body.positions.data() +
                  static_cast<size_t>(f) * kBodyJointCount * 3);
    if (f % 5 != 0 || !live.BuildWindow(&fixed)) continue;
    const int w_fixed = live.window_start();
    EXPECT_EQ(live.FixedWindowStart(), w_fixed);
    ASSERT_TRUE(live.BuildWindowFrom(w_fixed, &suffix));
    EXPECT_EQ(live.window_start(), w_fixed);
    EXPECT_TRUE(SameWindow(fixed, suffix)) << "frame " << f;
    const int now = live.feature_frames();
    live.Boundaries(w_fixed, now, true, true, &starts);
    EXPECT_TRUE(std::is_sorted(starts.begin(), starts.end()));
    for (int b : starts) {
      EXPECT_GE(b, w_fixed);
      EXPECT_LE(b, now);
      if (!live.BuildWindowFrom(b, &suffix)) continue;
      ++suffixes;
      const int w0 = live.window_start();
      EXPECT_EQ(w0, live.SnapStart(b));
      EXPECT_GE(w0, b);
      EXPECT_EQ(suffix.seq.num_frames, now - w0);
      EXPECT_TRUE(SameFloats(suffix.seq.features.data(), batch.seq.feature(w0),
                             suffix.seq.features.size()));
      ASSERT_FALSE(suffix.intervals.empty());
      EXPECT_EQ(suffix.intervals.front().start, 0);
      // An open tail shorter than an interval's minimum is no interval yet
      // (as in BuildWindow).
      EXPECT_LE(suffix.intervals.back().end, suffix.seq.num_frames);
      EXPECT_GT(suffix.intervals.back().end + options.analysis.ki.min_frames,
                suffix.seq.num_frames);
      for (size_t i = 1; i < suffix.intervals.size(); ++i) {
        EXPECT_EQ(suffix.intervals[i].start, suffix.intervals[i - 1].end);
      }
      for (const KineticInterval& iv : suffix.intervals) {
        EXPECT_EQ(iv.arcs.size(), static_cast<size_t>(suffix.seq.num_tracks));
        // A window interval that starts on a batch boundary and ends before
        // the open tail is that batch interval.
        for (const KineticInterval& bi : batch.intervals) {
          if (bi.start == iv.start + w0 && bi.end == iv.end + w0 &&
              &iv != &suffix.intervals.back()) {
            ExpectSameInterval(iv, bi, w0);
          }
        }
      }
      EXPECT_EQ(suffix.interval_means.size(),
                suffix.intervals.size() * suffix.seq.dims);
    }
  }
  EXPECT_GT(suffixes, 50);
}

// history_seconds: BuildWindowFrom reaches back past the sliding window, up
// to the history (SnapStart clamps there), its features the batch frames
// from its start; BuildWindow keeps the window; without a history the
// window is the limit.
TEST(LiveAnalyzer, HistoryLetsASuffixWindowStartBeforeTheSlidingWindow) {
  const BodyMotion body = LoadBody(
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_dance-short_normal_001.bvh");
  ASSERT_GT(body.num_frames, 0);
  LiveAnalyzerOptions options;
  options.window_seconds = 1.0;
  const int fps = static_cast<int>(options.analysis.normalize.fps);
  const AnalyzedMotion batch = AnalyzeMotion(body, options.analysis);
  LiveAnalyzerOptions longer = options;
  longer.history_seconds = 3.0;
  std::string error;
  ASSERT_TRUE(longer.IsValid(&error)) << error;
  LiveAnalyzer live(options, body.fps), held(longer, body.fps);
  AnalyzedMotion fixed_a, fixed_b, from;
  int checked = 0;
  for (int f = 0; f < body.num_frames; ++f) {
    const float* frame =
        body.positions.data() + static_cast<size_t>(f) * kBodyJointCount * 3;
    live.AddFrame(frame);
    held.AddFrame(frame);
    if (f % 7 != 0 || !live.BuildWindow(&fixed_a)) continue;
    ASSERT_TRUE(held.BuildWindow(&fixed_b));
    EXPECT_TRUE(SameWindow(fixed_a, fixed_b)) << "frame " << f;
    const int now = held.feature_frames();
    if (now < 4 * fps) continue;
    EXPECT_EQ(live.HistoryStart(), now - fps);
    EXPECT_EQ(held.HistoryStart(), now - 3 * fps);
    const int want = now - 2 * fps;  // inside the history, before the window
    ASSERT_TRUE(held.BuildWindowFrom(want, &from));
    const int w0 = held.window_start();
    EXPECT_EQ(w0, held.SnapStart(want));
    EXPECT_GE(w0, want);
    EXPECT_LT(w0, now - fps);
    EXPECT_EQ(from.seq.num_frames, now - w0);
    EXPECT_TRUE(SameFloats(from.seq.features.data(), batch.seq.feature(w0),
                           from.seq.features.size()));
    EXPECT_GE(live.SnapStart(want), now - fps);
    ++checked;
  }
  EXPECT_GT(checked, 10);
  longer.history_seconds = -1;
  EXPECT_FALSE(longer.IsValid(&error));
}

}  // namespace
}  // namespace kinematch
