// tests/core/gaussian_segmenter_test.cc: cuts against hand-made signals and a
// plain recompute-everything reference.

#include "core/gaussian_segmenter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace kinematch {
namespace {

// The reference: recomputes mu and sigma (1/N) of the open segment from its
// frames at every frame. Returns the segment boundaries [start, end).
std::vector<std::pair<int, int>> NaiveSegments(
    const std::vector<float>& x, int dims, const GaussianSegmenterOptions& o) {
  const int n = static_cast<int>(x.size()) / dims;
  std::vector<std::pair<int, int>> out;
  int start = 0;
  for (int f = 1; f < n; ++f) {
    const int len = f - start;
    bool cut = o.max_frames > 0 && len >= o.max_frames;
    if (!cut && len >= o.min_frames) {
      for (int k = 0; k < dims; ++k) {
        double mu = 0;
        for (int g = start; g < f; ++g) mu += x[g * dims + k];
        mu /= len;
        double var = 0;
        for (int g = start; g < f; ++g) {
          var += (x[g * dims + k] - mu) * (x[g * dims + k] - mu);
        }
        const double sigma = std::sqrt(var / len);
        if (!(std::fabs(x[f * dims + k] - mu) <
              o.range * std::max(sigma, o.sigma_floor))) {
          cut = true;
        }
      }
    }
    if (cut) {
      out.emplace_back(start, f);
      start = f;
    }
  }
  if (n > 0) out.emplace_back(start, n);
  return out;
}

std::vector<std::pair<int, int>> Bounds(const std::vector<GaussianSegment>& s) {
  std::vector<std::pair<int, int>> out;
  for (const GaussianSegment& g : s) out.emplace_back(g.start, g.end);
  return out;
}

// Piecewise-constant 3-D signal with bounded uniform noise.
std::vector<float> Steps(const std::vector<int>& lengths,
                         const std::vector<std::array<float, 3>>& levels,
                         float noise, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-noise, noise);
  std::vector<float> x;
  for (size_t s = 0; s < lengths.size(); ++s) {
    for (int f = 0; f < lengths[s]; ++f) {
      for (int k = 0; k < 3; ++k) x.push_back(levels[s][k] + u(rng));
    }
  }
  return x;
}

std::vector<float> RandomWalk(int n, int dims, float step, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, step);
  std::vector<float> x(static_cast<size_t>(n) * dims);
  std::vector<float> p(dims, 0.0f);
  for (int f = 0; f < n; ++f) {
    for (int k = 0; k < dims; ++k) x[f * dims + k] = p[k] += normal(rng);
  }
  return x;
}

TEST(GaussianSegmenter, CutsNoisyStepsExactlyAtTheSteps) {
  const std::vector<int> lengths = {40, 25, 60, 12, 30};
  // Steps on one axis at a time, both upwards and downwards.
  const std::vector<std::array<float, 3>> levels = {{0.0f, 1.0f, 0.0f},
                                                    {0.3f, 1.0f, 0.0f},
                                                    {0.3f, 0.7f, 0.0f},
                                                    {0.3f, 0.7f, 0.5f},
                                                    {-0.2f, 0.7f, 0.5f}};
  // Noise of +-1 cm under a 2 cm sigma floor: range * floor = 4 cm always
  // holds the noise, and every step (>= 30 cm) breaks it.
  const std::vector<float> x = Steps(lengths, levels, 0.01f, 1);
  GaussianSegmenterOptions o;  // range 2, min 8
  o.sigma_floor = 0.02;
  GaussianSegmenterStats stats;
  const std::vector<GaussianSegment> segments =
      SegmentGaussian(x.data(), static_cast<int>(x.size() / 3), 3, o, &stats);
  ASSERT_EQ(lengths.size(), segments.size());
  int start = 0;
  for (size_t s = 0; s < lengths.size(); ++s) {
    EXPECT_EQ(start, segments[s].start);
    EXPECT_EQ(start + lengths[s], segments[s].end);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(levels[s][k], segments[s].mean[k], 0.01f);
      EXPECT_LT(segments[s].stddev[k], 0.02f);
    }
    start += lengths[s];
  }
  EXPECT_EQ(static_cast<int>(lengths.size()), stats.segments);
  EXPECT_EQ(static_cast<int>(lengths.size()) - 1, stats.cuts_by_test);
  EXPECT_EQ(start, stats.frames);
}

TEST(GaussianSegmenter, TestWaitsForMinFrames) {
  // A step 3 frames into the second segment is not cut: the test only
  // starts once a segment has min_frames frames, and by then the segment's
  // sigma spans both levels. The 3-frame run is not a segment of its own.
  const std::vector<float> x =
      Steps({20, 3, 30}, {{{0, 0, 0}}, {{1, 0, 0}}, {{2, 0, 0}}}, 0.0f, 2);
  GaussianSegmenterOptions o;
  o.min_frames = 8;
  const std::vector<GaussianSegment> segments =
      SegmentGaussian(x.data(), 53, 3, o, nullptr);
  const std::vector<std::pair<int, int>> expected = {{0, 20}, {20, 53}};
  EXPECT_EQ(expected, Bounds(segments));
}

TEST(GaussianSegmenter, MinLengthRespectedAndSegmentsTile) {
  for (int min_frames : {1, 5, 12}) {
    for (double range : {1.0, 2.0, 3.0}) {
      const std::vector<float> x = RandomWalk(500, 3, 0.02f, 3 + min_frames);
      GaussianSegmenterOptions o;
      o.min_frames = min_frames;
      o.range = range;
      o.sigma_floor = 0.005;
      const std::vector<GaussianSegment> segments =
          SegmentGaussian(x.data(), 500, 3, o, nullptr);
      ASSERT_GT(segments.size(), 3u);
      int next = 0;
      for (size_t s = 0; s < segments.size(); ++s) {
        EXPECT_EQ(next, segments[s].start);
        if (s + 1 < segments.size()) {
          EXPECT_GE(segments[s].length(), min_frames);
        }
        next = segments[s].end;
      }
      EXPECT_EQ(500, next);
      EXPECT_EQ(NaiveSegments(x, 3, o), Bounds(segments));
    }
  }
}

TEST(GaussianSegmenter, MatchesRecomputingReference) {
  for (uint32_t seed = 10; seed < 14; ++seed) {
    for (int dims : {1, 3}) {
      const std::vector<float> x = RandomWalk(400, dims, 0.01f, seed);
      GaussianSegmenterOptions o;
      o.max_frames = seed % 2 ? 0 : 40;
      const std::vector<GaussianSegment> segments =
          SegmentGaussian(x.data(), 400, dims, o, nullptr);
      EXPECT_EQ(NaiveSegments(x, dims, o), Bounds(segments));
    }
  }
}

TEST(GaussianSegmenter, BatchEqualsIncremental) {
  const std::vector<float> x = RandomWalk(300, 3, 0.02f, 21);
  GaussianSegmenterOptions o;
  o.max_frames = 50;
  const std::vector<GaussianSegment> batch =
      SegmentGaussian(x.data(), 300, 3, o, nullptr);
  GaussianSegmenter segmenter(3, o);
  std::vector<GaussianSegment> incremental;
  GaussianSegment s;
  for (int f = 0; f < 300; ++f) {
    segmenter.AddFrame(x.data() + 3 * f);
    if (f % 7 == 0) {  // drain irregularly, as a live consumer would
      while (segmenter.PopSegment(&s)) incremental.push_back(s);
    }
  }
  segmenter.Finish();
  while (segmenter.PopSegment(&s)) incremental.push_back(s);
  ASSERT_EQ(batch.size(), incremental.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    EXPECT_EQ(batch[i].start, incremental[i].start);
    EXPECT_EQ(batch[i].end, incremental[i].end);
    EXPECT_EQ(batch[i].mean, incremental[i].mean);
    EXPECT_EQ(batch[i].stddev, incremental[i].stddev);
  }
  EXPECT_EQ(300, segmenter.frames_seen());
  EXPECT_FALSE(segmenter.PopSegment(&s));
}

TEST(GaussianSegmenter, FlatSignalIsOneSegmentOrCutByMaxFrames) {
  std::vector<float> x(3 * 100, 0.5f);
  GaussianSegmenterOptions o;
  EXPECT_EQ(1u, SegmentGaussian(x.data(), 100, 3, o, nullptr).size());
  o.max_frames = 30;
  GaussianSegmenterStats stats;
  const std::vector<std::pair<int, int>> expected = {
      {0, 30}, {30, 60}, {60, 90}, {90, 100}};
  EXPECT_EQ(expected, Bounds(SegmentGaussian(x.data(), 100, 3, o, &stats)));
  EXPECT_EQ(3, stats.cuts_by_max_frames);
  EXPECT_EQ(0, stats.cuts_by_test);
}

TEST(GaussianSegmenter, StatisticsArePopulationMeanAndStd) {
  const std::vector<float> x = {1, 3, 5, 7, 9, 11, 13, 15};
  GaussianSegmenterOptions o;
  o.min_frames = 8;
  const std::vector<GaussianSegment> s =
      SegmentGaussian(x.data(), 8, 1, o, nullptr);
  ASSERT_EQ(1u, s.size());
  EXPECT_FLOAT_EQ(8.0f, s[0].mean[0]);
  EXPECT_FLOAT_EQ(std::sqrt(21.0f), s[0].stddev[0]);  // 1/N, not 1/(N-1)
}

TEST(GaussianSegmenter, EmptyInputGivesNoSegments) {
  EXPECT_TRUE(
      SegmentGaussian(nullptr, 0, 3, GaussianSegmenterOptions(), nullptr)
          .empty());
}

TEST(GaussianSegmenterOptions, Validation) {
  std::string error;
  EXPECT_TRUE(GaussianSegmenterOptions().IsValid(&error));
  GaussianSegmenterOptions o;
  o.sigma_floor = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = GaussianSegmenterOptions();
  o.range = -1;
  EXPECT_FALSE(o.IsValid(&error));
  o = GaussianSegmenterOptions();
  o.min_frames = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = GaussianSegmenterOptions();
  o.max_frames = 4;  // < min_frames
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_FALSE(error.empty());
}

TEST(BodyCentroids, MeanJointPosition) {
  const std::vector<float> p = {0, 0, 0, 2, 4, 6,   // frame 0
                                1, 1, 1, 3, 3, 3};  // frame 1
  std::vector<float> c;
  BodyCentroids(p.data(), 2, 2, &c);
  const std::vector<float> expected = {1, 2, 3, 2, 2, 2};
  EXPECT_EQ(expected, c);
}

}  // namespace
}  // namespace kinematch
