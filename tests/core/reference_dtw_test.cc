// The whole-clip DTW reference (core/reference_dtw.h) against a hand-computed
// case, a naive O(nm) full-matrix DP with the band written from its
// definition in floating point, and (unconstrained) every monotone path
// enumerated.
#include "core/reference_dtw.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core/features.h"
#include "tests/core/standing_body.h"

namespace kinematch {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

SeqView View(const std::vector<float>& v, int dims) {
  return SeqView{v.data(), static_cast<int>(v.size()) / dims, dims};
}

// The band from its definition: distance from the straight line (0, 0) ->
// (L-1, S-1), measured along the longer clip, at most w.
bool OracleInBand(int i, int j, int n, int m, int w) {
  const int L = std::max(n, m), S = std::min(n, m);
  if (S == 1) return true;
  const double p = n >= m ? i : j, q = n >= m ? j : i;
  return std::fabs(p - q * (L - 1.0) / (S - 1.0)) <= w + 1e-9;
}

double Cost(const std::vector<float>& a, const std::vector<float>& b, int i,
            int j, int stride, int dims) {
  double s = 0;
  for (int k = 0; k < dims; ++k) {
    const double d = a[i * stride + k] - b[j * stride + k];
    s += d * d;
  }
  return s;
}

// Full n x m matrix, symmetric2, cells outside the band at +inf.
double NaiveWholeClipDtw(const std::vector<float>& a,
                         const std::vector<float>& b, int stride, int dims,
                         int w) {
  const int n = static_cast<int>(a.size()) / stride;
  const int m = static_cast<int>(b.size()) / stride;
  std::vector<std::vector<double>> D(n, std::vector<double>(m, kInf));
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      if (!OracleInBand(i, j, n, m, w)) continue;
      const double c = Cost(a, b, i, j, stride, dims);
      if (i == 0 && j == 0) {
        D[i][j] = c;
        continue;
      }
      double best = kInf;
      if (i > 0 && j > 0) best = std::min(best, D[i - 1][j - 1] + 2 * c);
      if (i > 0) best = std::min(best, D[i - 1][j] + c);
      if (j > 0) best = std::min(best, D[i][j - 1] + c);
      D[i][j] = best;
    }
  }
  return D[n - 1][m - 1] / (n + m);
}

// Minimum over every monotone path from (0, 0) to (n-1, m-1), by depth-first
// enumeration (tiny sizes only).
void Enumerate(const std::vector<float>& a, const std::vector<float>& b, int n,
               int m, int i, int j, double sum, double* best) {
  if (i == n - 1 && j == m - 1) {
    *best = std::min(*best, sum);
    return;
  }
  if (i + 1 < n && j + 1 < m) {
    Enumerate(a, b, n, m, i + 1, j + 1,
              sum + 2 * Cost(a, b, i + 1, j + 1, 1, 1), best);
  }
  if (i + 1 < n) {
    Enumerate(a, b, n, m, i + 1, j, sum + Cost(a, b, i + 1, j, 1, 1), best);
  }
  if (j + 1 < m) {
    Enumerate(a, b, n, m, i, j + 1, sum + Cost(a, b, i, j + 1, 1, 1), best);
  }
}

std::vector<float> Random(std::mt19937* rng, int frames, int dims) {
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> v(static_cast<size_t>(frames) * dims);
  for (float& x : v) x = u(*rng);
  return v;
}

TEST(ReferenceDtwTest, HandComputedCase) {
  // a = 0, 1, 2 and b = 0, 2 (one channel). L = 3, S = 2: w = max(ceil(0.6),
  // ceil(2 / 2)) = 1, so the band is |i - 2j| <= 1: cells (0,0) (1,0) (1,1)
  // (2,1). Costs 0, 1, 1, 0. D(0,0) = 0, D(1,0) = 1, D(1,1) = min(0 + 2, 1 +
  // 1) = 2, D(2,1) = min(D(1,0) + 2 * 0, D(1,1) + 0) = 1; 1 / (3 + 2) = 0.2.
  const std::vector<float> a = {0, 1, 2}, b = {0, 2};
  WholeClipDtwOptions o;
  EXPECT_EQ(WholeClipBandHalfWidth(3, 2, o), 1);
  EXPECT_TRUE(InWholeClipBand(1, 0, 3, 2, 1));
  EXPECT_FALSE(InWholeClipBand(2, 0, 3, 2, 1));
  EXPECT_FALSE(InWholeClipBand(0, 1, 3, 2, 1));
  int64_t cells = 0;
  EXPECT_FLOAT_EQ(WholeClipDtw(View(a, 1), View(b, 1), 1, o, nullptr, &cells),
                  0.2f);
  EXPECT_EQ(cells, 4);
  // Symmetric in its arguments.
  EXPECT_FLOAT_EQ(WholeClipDtw(View(b, 1), View(a, 1), 1, o, nullptr, nullptr),
                  0.2f);
}

TEST(ReferenceDtwTest, ComparesOnlyTheLeadingDims) {
  // Frames of 2 floats; only the first is compared, the second differs wildly.
  const std::vector<float> a = {0, 100, 1, -100, 2, 7}, b = {0, -5, 2, 9};
  WholeClipDtwOptions o;
  EXPECT_FLOAT_EQ(WholeClipDtw(View(a, 2), View(b, 2), 1, o, nullptr, nullptr),
                  0.2f);
}

TEST(ReferenceDtwTest, ItselfIsZeroAndEmptyIsInfinite) {
  std::mt19937 rng(3);
  const std::vector<float> a = Random(&rng, 40, 15);
  WholeClipDtwOptions o;
  EXPECT_EQ(WholeClipDtw(View(a, 15), View(a, 15), 15, o, nullptr, nullptr), 0);
  EXPECT_TRUE(std::isinf(WholeClipDtw(View(a, 15), SeqView{a.data(), 0, 15}, 15,
                                      o, nullptr, nullptr)));
}

TEST(ReferenceDtwTest, BandMatchesItsDefinition) {
  WholeClipDtwOptions o;
  for (int n = 1; n <= 40; ++n) {
    for (int m = 1; m <= 40; ++m) {
      const int w = WholeClipBandHalfWidth(n, m, o);
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < m; ++j) {
          ASSERT_EQ(InWholeClipBand(i, j, n, m, w), OracleInBand(i, j, n, m, w))
              << n << "x" << m << " w " << w << " cell " << i << "," << j;
        }
      }
      // 20 % of the longer clip, rounded up, at least.
      EXPECT_GE(w, static_cast<int>(std::ceil(0.2 * std::max(n, m) - 1e-9)));
    }
  }
}

TEST(ReferenceDtwTest, MatchesNaiveFullMatrixDp) {
  std::mt19937 rng(11);
  WholeClipDtwOptions o;
  std::vector<float> scratch;  // reused across pairs of every size
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 1 + static_cast<int>(rng() % 60);
    const int m = 1 + static_cast<int>(rng() % 60);
    const int stride = 3 + static_cast<int>(rng() % 3);
    const int dims = 1 + static_cast<int>(rng() % stride);
    const std::vector<float> a = Random(&rng, n, stride);
    const std::vector<float> b = Random(&rng, m, stride);
    const int w = WholeClipBandHalfWidth(n, m, o);
    const double want = NaiveWholeClipDtw(a, b, stride, dims, w);
    ASSERT_TRUE(std::isfinite(want)) << n << "x" << m;  // a path always exists
    int64_t cells = 0;
    const float got = WholeClipDtw(View(a, stride), View(b, stride), dims, o,
                                   &scratch, &cells);
    EXPECT_NEAR(got, want, 1e-4 * std::max(1.0, want))
        << "trial " << trial << ": " << n << "x" << m;
    int64_t band = 0;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < m; ++j) band += OracleInBand(i, j, n, m, w);
    }
    EXPECT_EQ(cells, band);
  }
}

TEST(ReferenceDtwTest, FullBandEqualsEveryPathEnumerated) {
  std::mt19937 rng(5);
  WholeClipDtwOptions o;
  o.band_fraction = 1.0;  // the band holds every cell
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 1 + static_cast<int>(rng() % 6);
    const int m = 1 + static_cast<int>(rng() % 6);
    const std::vector<float> a = Random(&rng, n, 1), b = Random(&rng, m, 1);
    double best = kInf;
    Enumerate(a, b, n, m, 0, 0, Cost(a, b, 0, 0, 1, 1), &best);
    EXPECT_NEAR(WholeClipDtw(View(a, 1), View(b, 1), 1, o, nullptr, nullptr),
                best / (n + m), 1e-5)
        << n << "x" << m;
  }
}

TEST(ReferenceDtwTest, ReferencePoseIsTheF15PoseAt30Hz) {
  // The standing body at 120 Hz, walking along +X and swinging its wrists.
  BodyMotion body;
  body.fps = 120;
  body.num_frames = 90;
  for (int f = 0; f < body.num_frames; ++f) {
    for (int j = 0; j < kBodyJointCount; ++j) {
      const float t = f / 120.0f;
      body.positions.push_back(testing::kStandingBody[j][0] + 0.8f * t);
      body.positions.push_back(testing::kStandingBody[j][1]);
      body.positions.push_back(testing::kStandingBody[j][2] +
                               (j == kLWrist ? 0.2f * std::sin(6 * t) : 0));
    }
  }
  NormalizeOptions o;  // F15 at 30 Hz
  const FeatureSequence seq = NormalizeMotion(body, o);
  const std::vector<float> pose = ReferencePose(body);
  ASSERT_EQ(pose.size(), static_cast<size_t>(seq.num_frames) * kReferenceDims);
  for (int f = 0; f < seq.num_frames; ++f) {
    for (int k = 0; k < kReferenceDims; ++k) {
      EXPECT_EQ(pose[f * kReferenceDims + k], seq.feature(f)[k]);
    }
  }
}

}  // namespace
}  // namespace kinematch
