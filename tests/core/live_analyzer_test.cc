// tests/core/live_analyzer_test.cc: the live (frame by frame) analysis equals
// the batch one (AnalyzeMotion) on the same real frames, bit for bit.
#include "core/live_analyzer.h"

#include <gtest/gtest.h>

#include <cstring>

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

}  // namespace
}  // namespace kinematch
