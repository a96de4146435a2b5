// tests/core/ddtw_test.cc: DTW / DDTW (and ClipDtwDistance) against a plain
// full-matrix reference.

#include "core/ddtw.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <vector>

namespace kinematch {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

struct Seq {
  std::vector<float> data;
  int length = 0;
  int dims = 0;
  SeqView view() const { return SeqView{data.data(), length, dims}; }
  SeqView window(int start, int end) const {
    return SeqView{data.data() + static_cast<size_t>(start) * dims, end - start,
                   dims};
  }
};

Seq RandomSeq(int length, int dims, std::mt19937* rng) {
  std::normal_distribution<float> normal(0.0f, 1.0f);
  Seq s;
  s.length = length;
  s.dims = dims;
  s.data.resize(static_cast<size_t>(length) * dims);
  // A random walk looks more like motion than white noise.
  for (int k = 0; k < dims; ++k) {
    float x = 0;
    for (int i = 0; i < length; ++i) {
      x += normal(*rng);
      s.data[static_cast<size_t>(i) * dims + k] = x;
    }
  }
  return s;
}

// The reference: a plain (m+1) x (n+1) matrix, band |i - j| <= w (w < 0 =
// none), `warp_penalty` added to a vertical or horizontal step, ties
// diagonal > vertical > horizontal, like the kernel.
float NaiveDtw(SeqView a, SeqView b, int w, DtwNormalization norm,
               float warp_penalty = 0) {
  const int m = a.length, n = b.length;
  std::vector<std::vector<float>> D(m + 1, std::vector<float>(n + 1, kInf));
  std::vector<std::vector<int>> L(m + 1, std::vector<int>(n + 1, 0));
  D[0][0] = 0;
  for (int i = 1; i <= m; ++i) {
    for (int j = 1; j <= n; ++j) {
      if (w >= 0 && std::abs(i - j) > w) continue;
      float cost = 0;
      for (int k = 0; k < a.dims; ++k) {
        const float d =
            a.data[(i - 1) * a.dims + k] - b.data[(j - 1) * b.dims + k];
        cost += d * d;
      }
      float best = D[i - 1][j - 1];
      int len = L[i - 1][j - 1];
      if (D[i - 1][j] + warp_penalty < best) {
        best = D[i - 1][j] + warp_penalty;
        len = L[i - 1][j];
      }
      if (D[i][j - 1] + warp_penalty < best) {
        best = D[i][j - 1] + warp_penalty;
        len = L[i][j - 1];
      }
      D[i][j] = cost + best;
      L[i][j] = len + 1;
    }
  }
  switch (norm) {
    case DtwNormalization::kNone:
      return D[m][n];
    case DtwNormalization::kPathLength:
      return D[m][n] / L[m][n];
    case DtwNormalization::kSumOfLengths:
      return D[m][n] / (m + n);
  }
  return D[m][n];
}

// Eq. 6 written out, endpoints copied from their neighbours.
Seq NaiveDerivative(const Seq& s) {
  Seq d = s;
  const int n = s.length, k = s.dims;
  for (int i = 1; i + 1 < n; ++i) {
    for (int c = 0; c < k; ++c) {
      const float prev = s.data[(i - 1) * k + c];
      const float x = s.data[i * k + c];
      const float next = s.data[(i + 1) * k + c];
      d.data[i * k + c] = ((x - prev) + (next - prev) / 2) / 2;
    }
  }
  for (int c = 0; c < k; ++c) {
    d.data[c] = d.data[k + c];
    d.data[(n - 1) * k + c] = d.data[(n - 2) * k + c];
  }
  return d;
}

void ExpectClose(float expected, float actual) {
  EXPECT_NEAR(expected, actual, 1e-5f * std::max(1.0f, std::fabs(expected)));
}

DtwOptions Band(double fraction, int frames, DtwNormalization norm) {
  DtwOptions o;
  o.band_fraction = fraction;
  o.band_frames = frames;
  o.normalization = norm;
  return o;
}

TEST(Dtw, MatchesFullMatrixReference) {
  std::mt19937 rng(7);
  DtwScratch scratch;
  const int sizes[][2] = {{1, 1},   {1, 7},   {5, 5},  {13, 9},
                          {40, 40}, {64, 50}, {17, 90}};
  const DtwNormalization norms[] = {DtwNormalization::kNone,
                                    DtwNormalization::kPathLength,
                                    DtwNormalization::kSumOfLengths};
  for (const auto& size : sizes) {
    for (int dims : {1, 3, 7}) {
      const Seq a = RandomSeq(size[0], dims, &rng);
      const Seq b = RandomSeq(size[1], dims, &rng);
      for (DtwNormalization norm : norms) {
        for (double fraction : {-1.0, 0.1, 0.3}) {
          for (int frames : {-1, 0, 4}) {
            const DtwOptions o = Band(fraction, frames, norm);
            const int w = DtwBandHalfWidth(a.length, b.length, o);
            const float expected = NaiveDtw(a.view(), b.view(), w, norm);
            const float actual =
                DtwDistance(a.view(), b.view(), o, &scratch, kInf, nullptr);
            ASSERT_TRUE(std::isfinite(actual));
            ExpectClose(expected, actual);
          }
        }
      }
    }
  }
}

TEST(Dtw, UnconstrainedEqualsReferenceWithoutBand) {
  std::mt19937 rng(8);
  DtwScratch scratch;
  const Seq a = RandomSeq(30, 3, &rng);
  const Seq b = RandomSeq(45, 3, &rng);
  ExpectClose(
      NaiveDtw(a.view(), b.view(), -1, DtwNormalization::kNone),
      DtwDistance(a.view(), b.view(), DtwOptions(), &scratch, kInf, nullptr));
}

TEST(Dtw, BandIsWidenedToLengthDifference) {
  DtwOptions o = Band(-1, 0, DtwNormalization::kNone);
  EXPECT_EQ(DtwBandHalfWidth(10, 30, o), 20);
  EXPECT_EQ(DtwBandHalfWidth(30, 30, o), 0);
  o = Band(0.2, -1, DtwNormalization::kNone);
  EXPECT_EQ(DtwBandHalfWidth(1000, 1000, o), 200);
  EXPECT_EQ(DtwBandHalfWidth(9, 10, o), 2);    // ceil(0.2 * 10)
  o = Band(0.2, 50, DtwNormalization::kNone);  // the narrower wins
  EXPECT_EQ(DtwBandHalfWidth(1000, 1000, o), 50);
  EXPECT_EQ(DtwBandHalfWidth(7, 5, DtwOptions()), 7);

  std::mt19937 rng(9);
  DtwScratch scratch;
  const Seq a = RandomSeq(10, 2, &rng);
  const Seq b = RandomSeq(30, 2, &rng);
  const float d =
      DtwDistance(a.view(), b.view(), Band(-1, 0, DtwNormalization::kNone),
                  &scratch, kInf, nullptr);
  ASSERT_TRUE(std::isfinite(d));
  ExpectClose(NaiveDtw(a.view(), b.view(), 20, DtwNormalization::kNone), d);
}

TEST(Dtw, IdenticalWindowsScoreZero) {
  std::mt19937 rng(10);
  DtwScratch scratch;
  const Seq a = RandomSeq(50, 3, &rng);
  for (double fraction : {-1.0, 0.0, 0.1}) {
    const DtwOptions o = Band(fraction, -1, DtwNormalization::kPathLength);
    EXPECT_EQ(0.0f,
              DtwDistance(a.view(), a.view(), o, &scratch, kInf, nullptr));
    EXPECT_EQ(0.0f,
              DdtwDistance(a.view(), a.view(), o, &scratch, kInf, nullptr));
  }
}

TEST(Dtw, CellsCountedAreBandCells) {
  std::mt19937 rng(11);
  DtwScratch scratch;
  const int sizes[][2] = {{20, 20}, {20, 35}, {50, 31}, {1, 9}};
  for (const auto& size : sizes) {
    const Seq a = RandomSeq(size[0], 2, &rng);
    const Seq b = RandomSeq(size[1], 2, &rng);
    for (int frames : {-1, 0, 3, 10}) {
      const DtwOptions o = Band(-1, frames, DtwNormalization::kNone);
      const int w = DtwBandHalfWidth(a.length, b.length, o);
      int64_t expected = 0;
      for (int i = 0; i < a.length; ++i) {
        for (int j = 0; j < b.length; ++j) expected += std::abs(i - j) <= w;
      }
      DtwStats stats;
      DtwDistance(a.view(), b.view(), o, &scratch, kInf, &stats);
      EXPECT_EQ(expected, stats.cells)
          << size[0] << "x" << size[1] << " w=" << w;
      EXPECT_EQ(1, stats.calls);
      EXPECT_EQ(0, stats.abandoned);
    }
  }
}

TEST(Dtw, EarlyAbandonNeverChangesResultBelowThreshold) {
  std::mt19937 rng(12);
  DtwScratch scratch;
  int64_t abandoned = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Seq a = RandomSeq(20 + trial, 3, &rng);
    const Seq b = RandomSeq(25 + trial % 7, 3, &rng);
    const DtwNormalization norm = static_cast<DtwNormalization>(trial % 3);
    const DtwOptions o = Band(trial % 2 ? 0.25 : -1.0, -1, norm);
    const float exact =
        DtwDistance(a.view(), b.view(), o, &scratch, kInf, nullptr);
    for (float factor : {0.1f, 0.5f, 0.99f, 1.0f, 1.01f, 2.0f}) {
      const float threshold = exact * factor;
      DtwStats stats;
      const float got =
          DtwDistance(a.view(), b.view(), o, &scratch, threshold, &stats);
      if (exact <= threshold) {
        EXPECT_EQ(exact, got);
      } else {
        EXPECT_TRUE(got == exact || std::isinf(got));
      }
      abandoned += stats.abandoned;
    }
  }
  EXPECT_GT(abandoned, 0);  // the abandon path was exercised
}

TEST(Ddtw, DerivativeOfLinearRampIsTheSlope) {
  for (int n : {2, 3, 4, 25}) {
    Seq s;
    s.length = n;
    s.dims = 2;
    for (int i = 0; i < n; ++i) {
      s.data.push_back(1.5f + 0.25f * i);
      s.data.push_back(-3.0f - 2.0f * i);
    }
    std::vector<float> d;
    DerivativeTransform(s.view(), &d);
    ASSERT_EQ(d.size(), s.data.size());
    for (int i = 0; i < n; ++i) {
      EXPECT_NEAR(0.25f, d[2 * i], 1e-5f) << n << " " << i;
      EXPECT_NEAR(-2.0f, d[2 * i + 1], 1e-5f) << n << " " << i;
    }
  }
  Seq one;
  one.length = 1;
  one.dims = 3;
  one.data = {1, 2, 3};
  std::vector<float> d;
  DerivativeTransform(one.view(), &d);
  EXPECT_EQ(std::vector<float>(3, 0.0f), d);
  DerivativeTransform(SeqView{nullptr, 0, 3}, &d);
  EXPECT_TRUE(d.empty());
}

TEST(Ddtw, MatchesReferenceOnDerivatives) {
  std::mt19937 rng(13);
  DtwScratch scratch;
  for (int trial = 0; trial < 12; ++trial) {
    const Seq a = RandomSeq(5 + 3 * trial, 1 + trial % 4, &rng);
    const Seq b = RandomSeq(9 + 2 * trial, 1 + trial % 4, &rng);
    std::vector<float> da;
    DerivativeTransform(a.view(), &da);
    const Seq na = NaiveDerivative(a);
    for (size_t t = 0; t < da.size(); ++t)
      ASSERT_NEAR(na.data[t], da[t], 1e-5f);
    const DtwOptions o =
        Band(trial % 2 ? 0.2 : -1.0, -1, DtwNormalization::kNone);
    const int w = DtwBandHalfWidth(a.length, b.length, o);
    ExpectClose(
        NaiveDtw(na.view(), NaiveDerivative(b).view(), w, o.normalization),
        DdtwDistance(a.view(), b.view(), o, &scratch, kInf, nullptr));
  }
}

TEST(Ddtw, IgnoresConstantOffset) {
  std::mt19937 rng(14);
  DtwScratch scratch;
  const Seq a = RandomSeq(40, 3, &rng);
  Seq b = a;
  for (float& x : b.data) x += 5.0f;
  EXPECT_GT(
      DtwDistance(a.view(), b.view(), DtwOptions(), &scratch, kInf, nullptr),
      1.0f);
  EXPECT_NEAR(
      0.0f,
      DdtwDistance(a.view(), b.view(), DtwOptions(), &scratch, kInf, nullptr),
      1e-6f);
}

TEST(Subsequence, FindsPlantedCopyInNoise) {
  std::mt19937 rng(15);
  DtwScratch scratch;
  const Seq query = RandomSeq(30, 3, &rng);
  Seq series = RandomSeq(200, 3, &rng);
  const int at = 77;
  std::copy(query.data.begin(), query.data.end(), series.data.begin() + at * 3);
  DtwStats stats;
  const SubsequenceMatch match = BestSubsequence(
      query.view(), series.view(), DtwOptions(), &scratch, kInf, &stats);
  EXPECT_EQ(0.0f, match.distance);
  EXPECT_EQ(at, match.start);
  EXPECT_EQ(at + 30, match.end);
  EXPECT_EQ(30 * 200, stats.cells);
}

TEST(Subsequence, FindsTimeWarpedNoisyCopy) {
  std::mt19937 rng(16);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  DtwScratch scratch;
  const Seq query = RandomSeq(30, 2, &rng);
  Seq series = RandomSeq(150, 2, &rng);
  for (float& x : series.data) x += 40.0f;  // far from the query's values
  // Plant the query stretched to 44 frames (odd frames twice, except the
  // last: open end would rightly stop before a duplicated last frame).
  const int at = 60;
  int f = at;
  for (int i = 0; i < 30; ++i) {
    for (int rep = 0; rep < (i % 2 && i != 29 ? 2 : 1); ++rep, ++f) {
      for (int k = 0; k < 2; ++k)
        series.data[f * 2 + k] = query.data[i * 2 + k] + noise(rng);
    }
  }
  const SubsequenceMatch match = BestSubsequence(
      query.view(), series.view(), DtwOptions(), &scratch, kInf, nullptr);
  EXPECT_EQ(at, match.start);
  EXPECT_EQ(f, match.end);
  EXPECT_LT(match.distance, 1.0f);
}

TEST(Subsequence, EqualsBruteForceOverAllWindows) {
  std::mt19937 rng(17);
  DtwScratch scratch;
  for (int trial = 0; trial < 6; ++trial) {
    const Seq query = RandomSeq(4 + trial, 2, &rng);
    const Seq series = RandomSeq(30 + 3 * trial, 2, &rng);
    float best = kInf;
    int best_start = -1, best_end = -1;
    for (int e = 1; e <= series.length; ++e) {
      for (int s = 0; s < e; ++s) {
        const float d = NaiveDtw(query.view(), series.window(s, e), -1,
                                 DtwNormalization::kNone);
        if (d < best) {
          best = d;
          best_start = s;
          best_end = e;
        }
      }
    }
    const SubsequenceMatch match = BestSubsequence(
        query.view(), series.view(), DtwOptions(), &scratch, kInf, nullptr);
    ExpectClose(best, match.distance);
    EXPECT_EQ(best_start, match.start);
    EXPECT_EQ(best_end, match.end);
    // The reported window really scores the reported distance.
    ExpectClose(match.distance,
                NaiveDtw(query.view(), series.window(match.start, match.end),
                         -1, DtwNormalization::kNone));
    // Abandoning above the result changes nothing; below it gives nothing.
    const SubsequenceMatch same =
        BestSubsequence(query.view(), series.view(), DtwOptions(), &scratch,
                        match.distance, nullptr);
    EXPECT_EQ(match.distance, same.distance);
    EXPECT_EQ(match.start, same.start);
    const SubsequenceMatch none =
        BestSubsequence(query.view(), series.view(), DtwOptions(), &scratch,
                        match.distance * 0.5f, nullptr);
    EXPECT_TRUE(std::isinf(none.distance));
  }
}

TEST(Subsequence, BestKFindsNonOverlappingPlantedCopies) {
  std::mt19937 rng(18);
  DtwScratch scratch;
  const Seq query = RandomSeq(20, 3, &rng);
  Seq series = RandomSeq(300, 3, &rng);
  for (float& x : series.data) x += 30.0f;
  for (int at : {40, 200}) {
    std::copy(query.data.begin(), query.data.end(),
              series.data.begin() + at * 3);
  }
  std::vector<SubsequenceMatch> out;
  BestSubsequences(query.view(), series.view(), 3, DtwOptions(), &scratch, kInf,
                   nullptr, &out);
  ASSERT_EQ(3u, out.size());
  EXPECT_EQ(0.0f, out[0].distance);
  EXPECT_EQ(0.0f, out[1].distance);
  EXPECT_EQ(40, std::min(out[0].start, out[1].start));
  EXPECT_EQ(200, std::max(out[0].start, out[1].start));
  EXPECT_GT(out[2].distance, 0.0f);
  for (size_t x = 0; x < out.size(); ++x) {
    for (size_t y = x + 1; y < out.size(); ++y) {
      EXPECT_TRUE(out[x].end <= out[y].start || out[y].end <= out[x].start);
    }
  }
}

TEST(Subsequence, DdtwFindsOffsetCopy) {
  std::mt19937 rng(19);
  DtwScratch scratch;
  const Seq query = RandomSeq(25, 3, &rng);
  Seq series = RandomSeq(120, 3, &rng);
  const int at = 50;
  for (int t = 0; t < 25 * 3; ++t)
    series.data[at * 3 + t] = query.data[t] + 3.0f;
  const SubsequenceMatch match = DdtwBestSubsequence(
      query.view(), series.view(), DtwOptions(), &scratch, kInf, nullptr);
  // Interior derivatives agree exactly; the window's first and last frames
  // see the noise beside the copy, so allow a frame either side.
  EXPECT_NEAR(at, match.start, 1);
  EXPECT_NEAR(at + 25, match.end, 1);
}

TEST(LowerBounds, NeverExceedTheDistance) {
  std::mt19937 rng(20);
  DtwScratch scratch;
  int keogh_positive = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const Seq a = RandomSeq(10 + trial % 17, 1 + trial % 3, &rng);
    const Seq b = RandomSeq(12 + trial % 11, 1 + trial % 3, &rng);
    const DtwOptions o = Band(trial % 2 ? 0.1 : 0.3, trial % 5 == 0 ? 2 : -1,
                              static_cast<DtwNormalization>(trial % 3));
    const float d = DtwDistance(a.view(), b.view(), o, &scratch, kInf, nullptr);
    const float slack = 1e-4f * std::max(1.0f, d);
    EXPECT_LE(LbKim(a.view(), b.view(), o), d + slack);
    const float keogh = LbKeogh(a.view(), b.view(), o, &scratch);
    EXPECT_LE(keogh, d + slack);
    keogh_positive += keogh > 0;
  }
  EXPECT_GT(keogh_positive, 30);  // the bound is not vacuous
}

TEST(DtwOptions, Validation) {
  std::string error;
  EXPECT_TRUE(DtwOptions().IsValid(&error));
  DtwOptions o;
  o.band_fraction = std::nan("");
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_FALSE(error.empty());
  o.band_fraction = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(o.IsValid(&error));
}

// ClipDtwDistance and DtwDistance (no band, no normalisation), which share
// one recurrence, against the full-matrix reference with a warp penalty: the
// same cost to rounding when they run to the end, ClipDtwDistance +inf only
// when that cost exceeds the bound, and never above the bound otherwise; its
// held-frame charge abandons no later than DtwDistance's row minima, and
// somewhere earlier. Random sequences, clips from 1 frame to longer than the
// query.
TEST(ClipDtw, EqualsTheReferenceAndAbandonsOnlyAboveTheBound) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  const int d = 4;
  int abandoned_early = 0;
  for (int trial = 0; trial < 80; ++trial) {
    const int n = 5 + trial % 37;
    const int m = 1 + (trial * 7) % 50;
    std::vector<float> q(static_cast<size_t>(n) * d),
        c(static_cast<size_t>(m) * d);
    for (float& x : q) x = value(rng);
    for (float& x : c) x = value(rng);
    const SeqView qv{q.data(), n, d}, cv{c.data(), m, d};
    DtwOptions options;
    options.warp_penalty = 0.05f * (trial % 5);
    DtwScratch scratch;
    const float want =
        NaiveDtw(qv, cv, -1, DtwNormalization::kNone, options.warp_penalty);
    // Equal to the rounding of the cells (the block kernel's are fused).
    const float tol = 1e-5f * std::max(1.0f, want);
    EXPECT_NEAR(DtwDistance(qv, cv, options, &scratch, kInf, nullptr), want,
                tol)
        << trial;
    int64_t cells = 0;
    EXPECT_NEAR(
        ClipDtwDistance(qv, cv, options.warp_penalty, kInf, &scratch, &cells),
        want, tol)
        << trial;
    EXPECT_EQ(cells, static_cast<int64_t>(n) * m);
    EXPECT_NEAR(
        ClipDtwDistance(qv, cv, options.warp_penalty, want * 1.001f, &scratch),
        want, tol)
        << trial;
    cells = 0;
    EXPECT_EQ(ClipDtwDistance(qv, cv, options.warp_penalty, want * 0.999f,
                              &scratch, &cells),
              kInf)
        << trial;
    EXPECT_LE(cells, static_cast<int64_t>(n) * m);
    // DtwDistance's row minima abandon no earlier.
    DtwStats stats;
    DtwDistance(qv, cv, options, &scratch, want * 0.5f, &stats);
    int64_t half = 0;
    ClipDtwDistance(qv, cv, options.warp_penalty, want * 0.5f, &scratch, &half);
    EXPECT_LE(half, stats.cells) << trial;
    abandoned_early += half < stats.cells;
  }
  // The held-frame charge abandons earlier somewhere.
  EXPECT_GT(abandoned_early, 0);
}

// A clip much shorter than the query pays p per held frame: a 3-frame clip
// equal to the query's first frames, the rest of the query equal to the
// clip's last frame, costs exactly (n - 3) p; bounds under that floor
// abandon on the first row.
TEST(ClipDtw, ShortClipPaysItsHeldFramesAndAbandonsOnTheFloor) {
  const int n = 20, d = 1;
  std::vector<float> q(n, 2.0f);
  q[0] = 0;
  q[1] = 1;
  const std::vector<float> c = {0, 1, 2};
  const SeqView qv{q.data(), n, d}, cv{c.data(), 3, d};
  const float p = 0.1f;
  DtwScratch scratch;
  EXPECT_NEAR(ClipDtwDistance(qv, cv, p, kInf, &scratch), (n - 3) * p, 1e-5);
  int64_t cells = 0;
  EXPECT_EQ(ClipDtwDistance(qv, cv, p, (n - 3) * p * 0.9f, &scratch, &cells),
            kInf);
  EXPECT_EQ(cells, 3);
}

// ClipDtwDistance with the query's boxes (BuildClipQueryBoxes) against
// itself without them, the oracle: the same cost, bit for bit, whenever it
// is within the bound (the bound equal to the cost included: the slack for
// rounding never abandons it), +inf only when the cost exceeds the bound,
// and never more cells. Random sequences, some shifted apart so that the
// boxes' gaps bite, and constant ones, where every cell equals the gap
// (the bound is tight, so only the slack keeps an equal bound from
// abandoning). Queries of 5 to 41 frames (blocks of 4 and a shorter last),
// clips of 1 to 50.
TEST(ClipDtw, QueryBoxesGiveTheSameCostAndAbandonOnlyAboveTheBound) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  const int d = 5;
  int fewer_cells = 0, no_cells = 0;
  for (int trial = 0; trial < 120; ++trial) {
    const int n = 5 + trial % 37;
    const int m = 1 + (trial * 7) % 50;
    std::vector<float> q(static_cast<size_t>(n) * d),
        c(static_cast<size_t>(m) * d);
    const bool constant = trial % 4 == 3;
    const float shift = trial % 3 == 0 ? 0.0f : 0.5f * (trial % 3);
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < d; ++k) {
        q[static_cast<size_t>(i) * d + k] = constant ? 0.25f * k : value(rng);
      }
    }
    for (int j = 0; j < m; ++j) {
      for (int k = 0; k < d; ++k) {
        c[static_cast<size_t>(j) * d + k] =
            (constant ? -0.125f * k : value(rng)) + shift;
      }
    }
    const SeqView qv{q.data(), n, d}, cv{c.data(), m, d};
    const float p = 0.05f * (trial % 5);
    ClipQueryBoxes boxes;
    BuildClipQueryBoxes(qv, &boxes);
    DtwScratch scratch;
    int64_t plain_cells = 0, box_cells = 0;
    const float want = ClipDtwDistance(qv, cv, p, kInf, &scratch);
    ASSERT_TRUE(std::isfinite(want)) << trial;
    EXPECT_EQ(ClipDtwDistance(qv, cv, p, kInf, &scratch, nullptr, &boxes), want)
        << trial;
    EXPECT_EQ(ClipDtwDistance(qv, cv, p, want, &scratch, nullptr, &boxes), want)
        << trial;
    for (const float f : {0.999f, 0.9f, 0.5f}) {
      const float bound = want * f;
      plain_cells = box_cells = 0;
      const float plain =
          ClipDtwDistance(qv, cv, p, bound, &scratch, &plain_cells);
      const float boxed =
          ClipDtwDistance(qv, cv, p, bound, &scratch, &box_cells, &boxes);
      if (want > bound) {
        EXPECT_EQ(boxed, kInf) << trial;
      } else {
        EXPECT_EQ(boxed, want) << trial;  // want == 0: every bound >= 0
      }
      EXPECT_EQ(plain, boxed) << trial;
      EXPECT_LE(box_cells, plain_cells) << trial;
      fewer_cells += box_cells < plain_cells;
      no_cells += box_cells == 0;
    }
  }
  // The boxes abandon earlier somewhere, and somewhere before any cell.
  EXPECT_GT(fewer_cells, 20);
  EXPECT_GT(no_cells, 5);
}

}  // namespace
}  // namespace kinematch
