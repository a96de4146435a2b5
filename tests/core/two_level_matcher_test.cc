#include "core/two_level_matcher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/ddtw.h"

namespace kinematch {
namespace {

// A synthetic analysed motion: random-walk frames (dims floats), one track
// on a unit sphere, intervals of the given lengths tiling the frames, their
// means and fitted arcs.
struct Synthetic {
  int dims = 0;
  std::vector<float> frames;
  std::vector<float> track;  // frames x 3
  std::vector<KineticInterval> intervals;
  std::vector<float> means;
  // Finish(): the intervals' frame ranges and sampled arcs.
  std::vector<FrameRange> ranges;
  std::vector<float> samples;

  void Finish() {
    ranges.clear();
    for (const KineticInterval& ki : intervals)
      ranges.push_back({ki.start, ki.end});
    SampleArcs(intervals.data(), static_cast<int>(intervals.size()), &samples);
  }
  // REQUIRES: Finish() after the last change.
  IntervalView View() const {
    return IntervalView{
        means.data(),  ranges.data(), static_cast<int>(ranges.size()), dims, 1,
        frames.data(), samples.data()};
  }
};

Synthetic MakeSynthetic(const std::vector<int>& lengths, int dims,
                        uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0, 0.1f);
  Synthetic s;
  s.dims = dims;
  int total = 0;
  for (int l : lengths) total += l;
  std::vector<float> x(dims, 0.0f);
  Eigen::Vector3f p(1, 0, 0);
  for (int f = 0; f < total; ++f) {
    for (int k = 0; k < dims; ++k) {
      x[k] += noise(rng);
      s.frames.push_back(x[k]);
    }
    p += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
    p.normalize();
    s.track.insert(s.track.end(), {p.x(), p.y(), p.z()});
  }
  int start = 0;
  for (int l : lengths) {
    KineticInterval ki;
    ki.start = start;
    ki.end = start + l;
    ki.arcs.push_back(FitArc(s.track.data() + 3 * start, l, 3, false, nullptr));
    std::vector<float> mean(dims, 0.0f);
    for (int f = start; f < start + l; ++f) {
      for (int k = 0; k < dims; ++k) mean[k] += s.frames[f * dims + k] / l;
    }
    s.means.insert(s.means.end(), mean.begin(), mean.end());
    s.intervals.push_back(ki);
    start += l;
  }
  s.Finish();
  return s;
}

// Eq. 6 written out plainly (interior points; endpoints copy neighbours).
std::vector<float> NaiveDerivative(const std::vector<float>& x, int n, int d) {
  std::vector<float> out(x.size(), 0.0f);
  if (n < 3) {
    for (int i = 0; i < n && n == 2; ++i) {
      for (int k = 0; k < d; ++k) out[i * d + k] = x[d + k] - x[k];
    }
    return out;
  }
  for (int i = 1; i < n - 1; ++i) {
    for (int k = 0; k < d; ++k) {
      out[i * d + k] = ((x[i * d + k] - x[(i - 1) * d + k]) +
                        (x[(i + 1) * d + k] - x[(i - 1) * d + k]) / 2) /
                       2;
    }
  }
  for (int k = 0; k < d; ++k) {
    out[k] = out[d + k];
    out[(n - 1) * d + k] = out[(n - 2) * d + k];
  }
  return out;
}

TEST(TwoLevelMatcher, IdenticalSequencesScoreZero) {
  const Synthetic a = MakeSynthetic({8, 12, 9, 15, 10}, 6, 1);
  TwoLevelOptions o;
  o.open_begin_end = false;
  TwoLevelScratch scratch;
  const TwoLevelResult r = MatchTwoLevel(a.View(), a.View(), o, &scratch);
  EXPECT_NEAR(r.distance, 0.0f, 1e-6);
  EXPECT_EQ(r.first, 0);
  EXPECT_EQ(r.last, 5);
}

TEST(TwoLevelMatcher, LevelOneEqualsNaiveDtwOnDerivativeAndValue) {
  const Synthetic a = MakeSynthetic({8, 12, 9, 15, 10, 7}, 5, 2);
  const Synthetic b = MakeSynthetic({11, 6, 14, 9}, 5, 3);
  TwoLevelOptions o;
  o.open_begin_end = false;
  o.w_i = 0;
  o.value_weight = 2.5f;
  o.interval_warp_penalty = 0.3f;
  TwoLevelScratch scratch;
  const TwoLevelResult r = MatchTwoLevel(a.View(), b.View(), o, &scratch);

  const int m = 6, n = 4, d = 5;
  const std::vector<float> da = NaiveDerivative(a.means, m, d);
  const std::vector<float> db = NaiveDerivative(b.means, n, d);
  auto cost = [&](int i, int j) {
    double c = 0;
    for (int k = 0; k < d; ++k) {
      c += std::pow(da[i * d + k] - db[j * d + k], 2) +
           2.5 * std::pow(a.means[i * d + k] - b.means[j * d + k], 2);
    }
    return c;
  };
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<std::vector<double>> D(m, std::vector<double>(n, inf));
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      double best = (i == 0 && j == 0) ? 0 : inf;
      if (i > 0 && j > 0) best = std::min(best, D[i - 1][j - 1]);
      if (i > 0) best = std::min(best, D[i - 1][j] + 0.3);
      if (j > 0) best = std::min(best, D[i][j - 1] + 0.3);
      D[i][j] = cost(i, j) + best;
    }
  }
  EXPECT_NEAR(r.level1, D[m - 1][n - 1] / m, 1e-4 * (1 + D[m - 1][n - 1]));
  EXPECT_FLOAT_EQ(r.distance, r.level1);
}

void ExpectLevelOneEqualsNaiveDtw(int m);

// Level 1 against a double-precision DP written out plainly, both ends
// aligned and free, at sizes that cross FillLevel1's row blocks
// (kL2BlockRows), its groups of four rows, pairs and last single row, and
// the column padding (kL2BlockColumns) unevenly.
TEST(TwoLevelMatcher, LevelOneEqualsNaiveDtwAtUnevenSizes) {
  for (int m : {2, 3, 4, 5, 6, 8, 11, 14}) {
    SCOPED_TRACE(m);
    ExpectLevelOneEqualsNaiveDtw(m);
  }
}

void ExpectLevelOneEqualsNaiveDtw(int m) {
  std::vector<int> la, lb;
  for (int i = 0; i < m; ++i) la.push_back(6 + (i * 5) % 7);
  for (int j = 0; j < 19; ++j) lb.push_back(5 + (j * 3) % 8);
  const Synthetic a = MakeSynthetic(la, 7, 4);
  const Synthetic b = MakeSynthetic(lb, 7, 5);
  const int n = 19, d = 7;
  const std::vector<float> da = NaiveDerivative(a.means, m, d);
  const std::vector<float> db = NaiveDerivative(b.means, n, d);
  const double alpha = 3, p = 0.2;
  auto cost = [&](int i, int j) {
    double c = 0;
    for (int k = 0; k < d; ++k) {
      c += std::pow(da[i * d + k] - db[j * d + k], 2) +
           alpha * std::pow(a.means[i * d + k] - b.means[j * d + k], 2);
    }
    return c;
  };
  for (bool open : {false, true}) {
    TwoLevelOptions o;
    o.open_begin_end = open;
    o.w_i = 0;
    o.value_weight = static_cast<float>(alpha);
    o.interval_warp_penalty = static_cast<float>(p);
    TwoLevelScratch scratch;
    const TwoLevelResult r = MatchTwoLevel(a.View(), b.View(), o, &scratch);
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<std::vector<double>> D(m, std::vector<double>(n, inf));
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) {
        double best = (i == 0 && (j == 0 || open)) ? 0 : inf;
        if (i > 0 && j > 0) best = std::min(best, D[i - 1][j - 1]);
        if (i > 0) best = std::min(best, D[i - 1][j] + p);
        if (j > 0) best = std::min(best, D[i][j - 1] + p);
        D[i][j] = cost(i, j) + best;
      }
    }
    const double want =
        open ? *std::min_element(D[m - 1].begin(), D[m - 1].end())
             : D[m - 1][n - 1];
    EXPECT_NEAR(r.level1, want / m, 1e-4 * (1 + want)) << "open " << open;
  }
}

// Prefix alignment (open_end without open_begin_end): level 1 against a
// double-precision DP written out plainly whose path starts at (0, 0) and
// may end in any column of the last row; the path found starts at the
// candidate's first interval and ends where that minimum lies.
TEST(TwoLevelMatcher, PrefixLevelOneEqualsNaiveDtwWithAFreeEnd) {
  std::vector<int> la, lb;
  for (int i = 0; i < 7; ++i) la.push_back(6 + (i * 5) % 7);
  for (int j = 0; j < 17; ++j) lb.push_back(5 + (j * 3) % 8);
  const int m = 7, n = 17, d = 4;
  for (uint32_t seed = 40; seed < 44; ++seed) {
    const Synthetic a = MakeSynthetic(la, d, seed);
    const Synthetic b = MakeSynthetic(lb, d, seed + 100);
    const std::vector<float> da = NaiveDerivative(a.means, m, d);
    const std::vector<float> db = NaiveDerivative(b.means, n, d);
    const double alpha = 2, p = 0.4;
    auto cost = [&](int i, int j) {
      double c = 0;
      for (int k = 0; k < d; ++k) {
        c += std::pow(da[i * d + k] - db[j * d + k], 2) +
             alpha * std::pow(a.means[i * d + k] - b.means[j * d + k], 2);
      }
      return c;
    };
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<std::vector<double>> D(m, std::vector<double>(n, inf));
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) {
        double best = (i == 0 && j == 0) ? 0 : inf;
        if (i > 0 && j > 0) best = std::min(best, D[i - 1][j - 1]);
        if (i > 0) best = std::min(best, D[i - 1][j] + p);
        if (j > 0) best = std::min(best, D[i][j - 1] + p);
        D[i][j] = cost(i, j) + best;
      }
    }
    const int end = static_cast<int>(
        std::min_element(D[m - 1].begin(), D[m - 1].end()) - D[m - 1].begin());
    TwoLevelOptions o;
    o.open_begin_end = false;
    o.open_end = true;
    o.w_i = 0;
    o.value_weight = static_cast<float>(alpha);
    o.interval_warp_penalty = static_cast<float>(p);
    TwoLevelScratch scratch;
    const TwoLevelResult r = MatchTwoLevel(a.View(), b.View(), o, &scratch);
    EXPECT_NEAR(r.level1, D[m - 1][end] / m, 1e-4 * (1 + D[m - 1][end]))
        << "seed " << seed;
    EXPECT_EQ(r.first, 0);
    EXPECT_EQ(r.last, end + 1);
    // Between the subsequence match (both ends free) and the whole match.
    o.open_begin_end = true;
    const float sub = MatchTwoLevel(a.View(), b.View(), o, &scratch).level1;
    o.open_begin_end = false;
    o.open_end = false;
    const float whole = MatchTwoLevel(a.View(), b.View(), o, &scratch).level1;
    EXPECT_LE(sub, r.level1 * (1 + 1e-5f));
    EXPECT_LE(r.level1, whole * (1 + 1e-5f));
  }
}

// The corridor with a prefix alignment, over one interval on each side (the
// corridor is the whole frame matrix): a plain frame DP from (0, 0) with
// the step penalty, the best cell of the last row.
TEST(TwoLevelMatcher, PrefixCorridorEqualsFrameDtwWithAFreeEnd) {
  const int m = 19, n = 47, d = 3;
  const float p = 0.2f;
  for (uint32_t seed = 50; seed < 54; ++seed) {
    const Synthetic q = MakeSynthetic({m}, d, seed);
    const Synthetic c = MakeSynthetic({n}, d, seed + 7);
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<std::vector<double>> D(m, std::vector<double>(n, inf));
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) {
        double cost = 0;
        for (int k = 0; k < d; ++k) {
          cost += std::pow(q.frames[i * d + k] - c.frames[j * d + k], 2);
        }
        double best = (i == 0 && j == 0) ? 0 : inf;
        if (i > 0 && j > 0) best = std::min(best, D[i - 1][j - 1]);
        if (i > 0) best = std::min(best, D[i - 1][j] + p);
        if (j > 0) best = std::min(best, D[i][j - 1] + p);
        D[i][j] = cost + best;
      }
    }
    const int end = static_cast<int>(
        std::min_element(D[m - 1].begin(), D[m - 1].end()) - D[m - 1].begin());
    TwoLevelOptions o;
    o.open_begin_end = false;
    o.open_end = true;
    o.level2 = Level2::kCorridor;
    o.corridor_margin = 0;
    o.frame_warp_penalty = p;
    o.w_d = 0;
    TwoLevelScratch scratch;
    const TwoLevelResult r = MatchTwoLevel(q.View(), c.View(), o, &scratch);
    EXPECT_NEAR(r.level2, D[m - 1][end] / m, 1e-4 * (1 + D[m - 1][end]))
        << "seed " << seed;
    EXPECT_EQ(r.first_frame, 0);
    EXPECT_EQ(r.last_frame, end + 1);
  }
}

TEST(TwoLevelMatcher, SubsequenceFindsAPlantedStretch) {
  const Synthetic c = MakeSynthetic({9, 10, 12, 8, 11, 10, 9, 13, 10}, 4, 4);
  // The query is intervals 3..6 of the candidate, re-based to frame 0.
  Synthetic q;
  q.dims = 4;
  const int first = 3, last = 7;
  const int f0 = c.intervals[first].start, f1 = c.intervals[last - 1].end;
  q.frames.assign(c.frames.begin() + f0 * 4, c.frames.begin() + f1 * 4);
  q.track.assign(c.track.begin() + f0 * 3, c.track.begin() + f1 * 3);
  for (int i = first; i < last; ++i) {
    KineticInterval ki = c.intervals[i];
    ki.start -= f0;
    ki.end -= f0;
    q.intervals.push_back(ki);
    q.means.insert(q.means.end(), c.means.begin() + i * 4,
                   c.means.begin() + (i + 1) * 4);
  }
  q.Finish();
  TwoLevelOptions o;
  o.interval_warp_penalty = 0.05f;
  TwoLevelScratch scratch;
  const TwoLevelResult r = MatchTwoLevel(q.View(), c.View(), o, &scratch);
  EXPECT_EQ(r.first, first);
  EXPECT_EQ(r.last, last);
  // The arcs of the matched pairs are the same arcs: level 2 is zero.
  EXPECT_NEAR(r.level2, 0.0f, 1e-6);
}

TEST(TwoLevelMatcher, CorridorOverEverythingEqualsFrameSubsequenceDtw) {
  // One interval on each side: the corridor is the whole frame matrix, so
  // level 2 must equal plain subsequence DTW with the same step penalty.
  const Synthetic q = MakeSynthetic({23}, 3, 5);
  const Synthetic c = MakeSynthetic({61}, 3, 6);
  TwoLevelOptions o;
  o.level2 = Level2::kCorridor;
  o.corridor_margin = 0;
  o.frame_warp_penalty = 0.2f;
  o.w_d = 0;
  TwoLevelScratch scratch;
  const TwoLevelResult r = MatchTwoLevel(q.View(), c.View(), o, &scratch);

  DtwOptions dtw;
  dtw.warp_penalty = 0.2f;
  DtwScratch ds;
  const SubsequenceMatch best = BestSubsequence(
      SeqView{q.frames.data(), 23, 3}, SeqView{c.frames.data(), 61, 3}, dtw,
      &ds, std::numeric_limits<float>::infinity(), nullptr);
  EXPECT_NEAR(r.level2, best.distance / 23, 1e-4 * (1 + best.distance));
  EXPECT_NEAR(r.distance, r.level2, 1e-6);
  // And the same window of candidate frames.
  EXPECT_EQ(r.first_frame, best.start);
  EXPECT_EQ(r.last_frame, best.end);
}

// The corridor on a given level-1 path (random staircases over several
// intervals, so that each row's corridor shifts against the last one's)
// against a plain frame DP over the whole matrix, the cells outside each
// row's corridor +inf: the rows of query interval i may use candidate frames
// from the start of interval jlo[i] - corridor_intervals to the end of
// jhi[i] + corridor_intervals, widened by corridor_margin frames, within the
// candidate's frames. The distance, and the best path's first and last
// frames (tracked forward here, walked back by CorridorStart there). Both
// ends free, and both aligned.
TEST(TwoLevelMatcher, CorridorOnAShiftingPathEqualsAMaskedFrameDp) {
  const double inf = std::numeric_limits<double>::infinity();
  std::mt19937 rng(31);
  int checked = 0;
  for (int trial = 0; trial < 24; ++trial) {
    const int d = 3;
    const Synthetic q = MakeSynthetic({7, 11, 5, 9, 8}, d, 60 + trial);
    const Synthetic c =
        MakeSynthetic({6, 9, 4, 12, 7, 10, 5, 8}, d, 90 + trial);
    const int m = static_cast<int>(q.intervals.size());
    const int n = static_cast<int>(c.intervals.size());
    Level1Path path;
    path.jlo.resize(m);
    path.jhi.resize(m);
    int j = static_cast<int>(rng() % 3);
    for (int i = 0; i < m; ++i) {
      path.jlo[i] = j;
      j = std::min(n - 1, j + static_cast<int>(rng() % 3));
      path.jhi[i] = j;
    }
    path.first = path.jlo[0];
    path.last = path.jhi[m - 1] + 1;
    TwoLevelOptions o;
    o.level2 = Level2::kCorridor;
    o.corridor_intervals = trial % 2;
    o.corridor_margin = trial % 3;
    o.frame_warp_penalty = 0.15f;
    o.open_begin_end = trial % 4 < 2;
    o.w_d = 0;
    const int qf = q.ranges.back().end, cf = c.ranges.back().end;
    std::vector<int> lo(qf), hi(qf);
    for (int i = 0; i < m; ++i) {
      const int jl = std::max(0, path.jlo[i] - o.corridor_intervals);
      const int jh = std::min(n - 1, path.jhi[i] + o.corridor_intervals);
      for (int r = q.ranges[i].start; r < q.ranges[i].end; ++r) {
        lo[r] = std::max(0, c.ranges[jl].start - o.corridor_margin);
        hi[r] = std::min(cf, c.ranges[jh].end + o.corridor_margin);
      }
    }
    // D and the first frame of each cell's best path.
    std::vector<std::vector<double>> D(qf, std::vector<double>(cf, inf));
    std::vector<std::vector<int>> S(qf, std::vector<int>(cf, 0));
    for (int r = 0; r < qf; ++r) {
      for (int f = lo[r]; f < hi[r]; ++f) {
        double cost = 0;
        for (int k = 0; k < d; ++k) {
          cost += std::pow(q.frames[r * d + k] - c.frames[f * d + k], 2);
        }
        double best = inf;
        int start = 0;
        if (r == 0) {
          if (o.open_begin_end || f == 0) {
            best = 0;
            start = f;
          }
        } else if (f > 0) {
          best = D[r - 1][f - 1];
          start = S[r - 1][f - 1];
        }
        if (r > 0 && D[r - 1][f] + o.frame_warp_penalty < best) {
          best = D[r - 1][f] + o.frame_warp_penalty;
          start = S[r - 1][f];
        }
        if (f > lo[r] && D[r][f - 1] + o.frame_warp_penalty < best) {
          best = D[r][f - 1] + o.frame_warp_penalty;
          start = S[r][f - 1];
        }
        D[r][f] = cost + best;
        S[r][f] = start;
      }
    }
    const int end = o.open_begin_end
                        ? static_cast<int>(std::min_element(D[qf - 1].begin(),
                                                            D[qf - 1].end()) -
                                           D[qf - 1].begin())
                        : cf - 1;
    const double want = D[qf - 1][end];
    TwoLevelScratch scratch;
    const TwoLevelResult r =
        MatchCorridorOnPath(q.View(), c.View(), o, path, &scratch);
    if (!std::isfinite(want)) {
      EXPECT_TRUE(std::isinf(r.distance)) << trial;
      continue;
    }
    ++checked;
    EXPECT_NEAR(r.level2, want / qf, 1e-4 * (1 + want / qf)) << trial;
    // The same path's ends (random costs: no near ties).
    EXPECT_EQ(r.first_frame, S[qf - 1][end]) << trial;
    EXPECT_EQ(r.last_frame, end + 1) << trial;
  }
  EXPECT_GT(checked, 12);
}

// The search's re-rank: the corridor scored on the path an arcs match found
// equals the corridor match computed from scratch (distance, both levels,
// frames), both ends free and aligned, with and without a level-1 share;
// only the corridor's cells are counted; abandoning gives +inf.
TEST(TwoLevelMatcher, CorridorOnAStoredPathEqualsTheFullCorridorMatch) {
  const Synthetic q = MakeSynthetic({8, 12, 9, 15, 10, 7}, 5, 8);
  const Synthetic c = MakeSynthetic({11, 6, 14, 9, 13, 8, 12, 10}, 5, 9);
  for (bool open : {false, true}) {
    for (float w_d : {0.0f, 0.5f}) {
      TwoLevelOptions arcs;
      arcs.open_begin_end = open;
      TwoLevelScratch scratch;
      Level1Path path;
      const TwoLevelResult first =
          MatchTwoLevel(q.View(), c.View(), arcs, &scratch, &path);
      ASSERT_TRUE(std::isfinite(first.distance));
      EXPECT_EQ(path.first, first.first);
      EXPECT_EQ(path.last, first.last);
      EXPECT_EQ(path.jlo.size(), 6u);
      TwoLevelOptions corridor = arcs;
      corridor.level2 = Level2::kCorridor;
      corridor.w_d = w_d;
      const TwoLevelResult full =
          MatchTwoLevel(q.View(), c.View(), corridor, &scratch);
      const TwoLevelResult reused =
          MatchCorridorOnPath(q.View(), c.View(), corridor, path, &scratch);
      EXPECT_FLOAT_EQ(reused.distance, full.distance);
      EXPECT_FLOAT_EQ(reused.level1, full.level1);
      EXPECT_FLOAT_EQ(reused.level2, full.level2);
      EXPECT_EQ(reused.first_frame, full.first_frame);
      EXPECT_EQ(reused.last_frame, full.last_frame);
      EXPECT_EQ(reused.cells, full.cells - 6 * 8);  // no level-1 cells
      EXPECT_TRUE(
          std::isinf(MatchCorridorOnPath(q.View(), c.View(), corridor, path,
                                         full.distance * 0.5f, &scratch)
                         .distance));
    }
  }
}

TEST(TwoLevelMatcher, AbandoningNeverChangesAResultWithinTheBound) {
  // Level 1 + arcs, and the corridor (with and without a level-1 share):
  // against thresholds around the true distance, a match either equals the
  // unabandoned one exactly or is +inf, and +inf only above the threshold.
  const Synthetic q = MakeSynthetic({8, 12, 9, 11, 10}, 4, 11);
  for (uint32_t seed = 20; seed < 26; ++seed) {
    const Synthetic c = MakeSynthetic({9, 7, 12, 10, 8, 11, 9, 10}, 4, seed);
    for (Level2 level2 : {Level2::kArcs, Level2::kCorridor}) {
      for (float w_d : {1.0f, 0.0f}) {
        TwoLevelOptions o;
        o.level2 = level2;
        o.w_d = w_d;
        o.value_weight = 8.0f;
        o.interval_warp_penalty = 1.0f;
        TwoLevelScratch scratch;
        const TwoLevelResult full =
            MatchTwoLevel(q.View(), c.View(), o, &scratch);
        ASSERT_TRUE(std::isfinite(full.distance));
        for (float f : {0.0f, 0.3f, 0.9f, 0.999f, 1.0f, 1.001f, 2.0f}) {
          SCOPED_TRACE(::testing::Message()
                       << "seed " << seed << " level2 "
                       << static_cast<int>(level2) << " w_d " << w_d
                       << " factor " << f);
          const float abandon_above = f * full.distance;
          const TwoLevelResult r =
              MatchTwoLevel(q.View(), c.View(), o, abandon_above, &scratch);
          if (full.distance <= abandon_above) {
            EXPECT_EQ(r.distance, full.distance);
            EXPECT_EQ(r.first, full.first);
            EXPECT_EQ(r.last, full.last);
            EXPECT_EQ(r.first_frame, full.first_frame);
            EXPECT_EQ(r.last_frame, full.last_frame);
          } else if (!std::isfinite(r.distance)) {
            EXPECT_EQ(r.first_frame, -1);
            EXPECT_LE(r.cells, full.cells);
          } else {
            EXPECT_EQ(r.distance, full.distance);  // not proven in time
          }
        }
        // Far below the distance it stops where a row can prove it: the
        // corridor rows, or level-1 rows that alone exceed the bound (the
        // arcs of level 2 are not abandoned).
        if (level2 == Level2::kCorridor ||
            w_d * full.level1 > 0.02f * full.distance) {
          EXPECT_FALSE(
              std::isfinite(MatchTwoLevel(q.View(), c.View(), o,
                                          0.01f * full.distance, &scratch)
                                .distance));
        }
      }
    }
  }
}

TEST(TwoLevelMatcher, PrecomputedQueryDerivativeGivesTheSameResult) {
  const Synthetic q = MakeSynthetic({8, 12, 9, 11}, 4, 3);
  const Synthetic c = MakeSynthetic({9, 7, 12, 10, 8}, 4, 4);
  TwoLevelOptions o;
  o.value_weight = 8.0f;
  TwoLevelScratch scratch;
  const TwoLevelResult plain = MatchTwoLevel(q.View(), c.View(), o, &scratch);
  std::vector<float> derivs;
  DerivativeTransform(SeqView{q.means.data(), 4, 4}, &derivs);
  IntervalView qv = q.View();
  qv.derivs = derivs.data();
  const TwoLevelResult fast = MatchTwoLevel(qv, c.View(), o, &scratch);
  EXPECT_EQ(fast.distance, plain.distance);
  EXPECT_EQ(fast.first, plain.first);
  EXPECT_EQ(fast.last, plain.last);
}

TEST(TwoLevelMatcher, PrebuiltLevelOneRowsGiveTheSameResult) {
  // The search builds the query's Level1Rows once; a match reading them
  // equals one building its own, bitwise, and rows built for another value
  // weight are not read (the match equals the plain one at its own weight,
  // which differs from the match at the rows' weight).
  const Synthetic q = MakeSynthetic({8, 12, 9, 11, 10}, 4, 13);
  const Synthetic c = MakeSynthetic({9, 7, 12, 10, 8, 11}, 4, 14);
  TwoLevelOptions o;
  o.value_weight = 8.0f;
  TwoLevelScratch scratch;
  const TwoLevelResult plain = MatchTwoLevel(q.View(), c.View(), o, &scratch);
  std::vector<float> rows, derivs;
  Level1Rows(q.View(), 8.0f, &rows, &derivs);
  ASSERT_EQ(rows.size(), 5u * 8);
  // Row 1 by hand: [DerivativeTransform row 1, sqrt(8) x mean 1].
  DerivativeTransform(SeqView{q.means.data(), 5, 4}, &derivs);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(rows[8 + k], derivs[4 + k]);
    EXPECT_FLOAT_EQ(rows[8 + 4 + k], std::sqrt(8.0f) * q.means[4 + k]);
  }
  IntervalView qv = q.View();
  qv.level1_rows = rows.data();
  qv.level1_value_weight = 8.0f;
  const TwoLevelResult fast = MatchTwoLevel(qv, c.View(), o, &scratch);
  EXPECT_EQ(fast.distance, plain.distance);
  EXPECT_EQ(fast.level1, plain.level1);
  EXPECT_EQ(fast.first, plain.first);
  EXPECT_EQ(fast.last, plain.last);
  TwoLevelOptions other = o;
  other.value_weight = 2.0f;
  const TwoLevelResult own = MatchTwoLevel(q.View(), c.View(), other, &scratch);
  const TwoLevelResult mismatched =
      MatchTwoLevel(qv, c.View(), other, &scratch);
  EXPECT_EQ(mismatched.distance, own.distance);
  EXPECT_NE(own.distance, plain.distance);
}

TEST(TwoLevelMatcher, WholeMotionDerivativesGiveEveryRegionItsOwnResult) {
  // A database keeps each motion's DerivativeTransform and hands a region
  // [a, b) of it rows a.. of that; the match must equal the region
  // transformed on its own (derivs = nullptr), bitwise, for regions at
  // either end, inside, the whole motion, and of 1 and 2 intervals (which
  // are transformed per match), on both sides.
  const Synthetic q = MakeSynthetic({8, 12, 9, 11, 10, 9}, 4, 31);
  const Synthetic c = MakeSynthetic({9, 7, 12, 10, 8, 11, 9, 10, 12, 8}, 4, 32);
  std::vector<float> qd, cd;
  DerivativeTransform(SeqView{q.means.data(), 6, 4}, &qd);
  DerivativeTransform(SeqView{c.means.data(), 10, 4}, &cd);
  auto region = [](const Synthetic& s, const std::vector<float>* derivs, int a,
                   int b) {
    IntervalView v = s.View();
    v.means += a * s.dims;
    v.intervals += a;
    v.samples += static_cast<size_t>(a) * kArcSamples * 3;
    v.count = b - a;
    v.derivs = derivs ? derivs->data() + a * s.dims : nullptr;
    return v;
  };
  TwoLevelScratch scratch;
  int compared = 0;
  for (bool open : {false, true}) {
    TwoLevelOptions o;
    o.open_begin_end = open;
    for (const auto& [qa, qb] : {std::pair{0, 6}, {1, 5}, {2, 4}, {3, 4}}) {
      for (const auto& [ca, cb] :
           {std::pair{0, 10}, {0, 4}, {3, 10}, {2, 7}, {4, 6}, {5, 6}}) {
        const TwoLevelResult own =
            MatchTwoLevel(region(q, nullptr, qa, qb),
                          region(c, nullptr, ca, cb), o, &scratch);
        const TwoLevelResult kept = MatchTwoLevel(
            region(q, &qd, qa, qb), region(c, &cd, ca, cb), o, &scratch);
        EXPECT_EQ(kept.distance, own.distance)
            << qa << "-" << qb << " vs " << ca << "-" << cb;
        EXPECT_EQ(kept.level1, own.level1);
        EXPECT_EQ(kept.first, own.first);
        EXPECT_EQ(kept.last, own.last);
        compared += std::isfinite(own.distance);
      }
    }
  }
  EXPECT_EQ(compared, 2 * 4 * 6);
  // And the whole-motion rows really differ from a region's own at its
  // ends (so the test above can fail): row 2 of c is not row 3's.
  EXPECT_NE(cd[2 * 4], cd[3 * 4]);
}

TEST(TwoLevelMatcher, CorridorScalesWithTheJointWeight) {
  // With no step penalty the optimal path does not depend on a common scale
  // of the local cost: weight 2 on the only track doubles the corridor DTW
  // (dims 0-2 are that track's pose channels; synthetic frames have 3 dims).
  const Synthetic q = MakeSynthetic({12, 11}, 3, 10);
  const Synthetic c = MakeSynthetic({20, 25}, 3, 11);
  TwoLevelOptions o;
  o.level2 = Level2::kCorridor;
  o.frame_warp_penalty = 0;
  o.corridor_intervals = 1;
  TwoLevelScratch scratch;
  const float plain = MatchTwoLevel(q.View(), c.View(), o, &scratch).level2;
  o.joint_weights = {2.0f};
  const float doubled = MatchTwoLevel(q.View(), c.View(), o, &scratch).level2;
  o.joint_weights = {0.0f};
  const float zero = MatchTwoLevel(q.View(), c.View(), o, &scratch).level2;
  EXPECT_GT(plain, 0.0f);
  EXPECT_NEAR(doubled, 2 * plain, 1e-5 * plain);
  EXPECT_EQ(zero, 0.0f);
}

TEST(FramePairDistance, HandComputedCase) {
  // a = [0, 2], b = [0, 1, 4]: m = 2 instants, at the ends of both:
  // (0-0)^2 and (2-4)^2, mean 2.
  const float a[] = {0, 2};
  const float b[] = {0, 1, 4};
  int64_t samples = 0;
  EXPECT_FLOAT_EQ(FramePairDistance(a, 0, 2, b, 0, 3, 1, 0, &samples), 2.0f);
  EXPECT_EQ(samples, 2);
}

TEST(ArcPairDistance, SameArcIsZeroAndGrowsWithSeparation) {
  const Synthetic s = MakeSynthetic({12, 12}, 2, 7);
  const KineticInterval& a = s.intervals[0];
  EXPECT_NEAR(ArcPairDistance(a, a, {}, 16, nullptr), 0.0f, 1e-10);
  // Evaluate() lies on the sphere of radius r: two arcs on the unit sphere
  // are at most 2 apart, so the mean squared distance is in [0, 4].
  const float d = ArcPairDistance(a, s.intervals[1], {}, 16, nullptr);
  EXPECT_GE(d, 0.0f);
  EXPECT_LE(d, 4.0f + 1e-4);
  // A zero weight removes the track.
  EXPECT_EQ(ArcPairDistance(a, s.intervals[1], {0.0f}, 16, nullptr), 0.0f);
}

TEST(TwoLevelMatcher, SampledLevelTwoEqualsEvaluatingTheArcs) {
  // One interval on each side: the path is the single pair, so level 2 is
  // its speed ratio times the arc distance. Intervals of >= kArcSamples
  // frames: ArcPairDistance (the scalar reference, evaluating the fitted
  // arcs) with that grain samples the instants SampleArcs stored.
  for (const auto& [la, lb] : {std::pair{8, 8}, {9, 14}, {16, 10}, {23, 8}}) {
    const Synthetic a = MakeSynthetic({la}, 3, 20 + la);
    const Synthetic b = MakeSynthetic({lb}, 3, 40 + lb);
    TwoLevelOptions o;
    o.open_begin_end = false;
    TwoLevelScratch scratch;
    const TwoLevelResult r = MatchTwoLevel(a.View(), b.View(), o, &scratch);
    const float ratio = static_cast<float>(std::max(la, lb)) / std::min(la, lb);
    const float want = ratio * ArcPairDistance(a.intervals[0], b.intervals[0],
                                               {}, kArcSamples, nullptr);
    EXPECT_NEAR(r.level2, want, 1e-5 * (1 + want)) << la << "x" << lb;
    EXPECT_GT(want, 0.0f);
  }
}

TEST(TwoLevelMatcher, DdtwOnIntervalsEqualsNaiveLevelOnePlusPairDdtw) {
  // Oracle: the full level-1 DDTW matrix on the means written out plainly
  // (classic steps, whole sequences), its path traced back from the corner
  // (diagonal on ties, then up), and every matched pair's frames compared
  // by DdtwDistance (tested against naive DTW in ddtw_test).
  for (uint32_t seed : {4u, 5u, 6u}) {
    const Synthetic a = MakeSynthetic({8, 12, 9, 15, 10, 7}, 4, seed);
    const Synthetic b = MakeSynthetic({11, 6, 14, 9, 13}, 4, seed + 10);
    const int m = 6, n = 5, d = 4;
    const std::vector<float> da = NaiveDerivative(a.means, m, d);
    const std::vector<float> db = NaiveDerivative(b.means, n, d);
    std::vector<double> D(m * n);
    const double inf = std::numeric_limits<double>::infinity();
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) {
        double c = 0;
        for (int k = 0; k < d; ++k)
          c += std::pow(da[i * d + k] - db[j * d + k], 2);
        double best = (i == 0 && j == 0) ? 0 : inf;
        if (i > 0) best = std::min(best, D[(i - 1) * n + j]);
        if (j > 0) best = std::min(best, D[i * n + j - 1]);
        if (i > 0 && j > 0) best = std::min(best, D[(i - 1) * n + j - 1]);
        D[i * n + j] = c + best;
      }
    }
    DtwOptions dtw;
    dtw.normalization = DtwNormalization::kSumOfLengths;
    DtwScratch ds;
    double total = D[m * n - 1];
    int i = m - 1, j = n - 1, pairs = 0;
    while (true) {
      const KineticInterval& ka = a.intervals[i];
      const KineticInterval& kb = b.intervals[j];
      total += DdtwDistance(
          SeqView{a.frames.data() + ka.start * d, ka.length(), d},
          SeqView{b.frames.data() + kb.start * d, kb.length(), d}, dtw, &ds,
          std::numeric_limits<float>::infinity(), nullptr);
      ++pairs;
      if (i == 0 && j == 0) break;
      if (i == 0) {
        --j;
      } else if (j == 0) {
        --i;
      } else {
        const double diag = D[(i - 1) * n + j - 1], up = D[(i - 1) * n + j],
                     left = D[i * n + j - 1];
        if (diag <= up && diag <= left) {
          --i;
          --j;
        } else if (up <= left) {
          --i;
        } else {
          --j;
        }
      }
    }
    TwoLevelScratch scratch;
    DtwScratch ds2;
    const DdtwOnIntervalsResult r =
        MatchDdtwOnIntervals(a.View(), b.View(), &scratch, &ds2);
    EXPECT_NEAR(r.distance, total / m, 1e-4 * (1 + total / m))
        << "seed " << seed;
    EXPECT_GE(pairs, std::max(m, n));
    EXPECT_GT(r.cells, m * n);
  }
}

TEST(TwoLevelOptions, RejectsNegativeWeights) {
  TwoLevelOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error));
  o.w_i = -1;
  EXPECT_FALSE(o.IsValid(&error));
  o.w_i = 1;
  o.joint_weights = {1, NAN};
  EXPECT_FALSE(o.IsValid(&error));
}

}  // namespace
}  // namespace kinematch
