#include "core/reference_dtw.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/features.h"

namespace kinematch {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// floor(a / b) and ceil(a / b) for b > 0 and any sign of a.
int64_t FloorDiv(int64_t a, int64_t b) {
  return a >= 0 ? a / b : -((-a + b - 1) / b);
}
int64_t CeilDiv(int64_t a, int64_t b) { return -FloorDiv(-a, b); }

// Columns [*lo, *hi] of row i in the band (n rows, m columns).
void BandRow(int i, int n, int m, int w, int* lo, int* hi) {
  const int64_t L = std::max(n, m), S = std::min(n, m);
  if (S == 1) {
    *lo = 0;
    *hi = m - 1;
    return;
  }
  int64_t l, h;
  if (n >= m) {
    // p = i, q = j: |i (S-1) - j (L-1)| <= w (S-1).
    l = CeilDiv(i * (S - 1) - w * (S - 1), L - 1);
    h = FloorDiv(i * (S - 1) + w * (S - 1), L - 1);
  } else {
    // p = j, q = i: |j (S-1) - i (L-1)| <= w (S-1).
    l = CeilDiv(i * (L - 1) - w * (S - 1), S - 1);
    h = FloorDiv(i * (L - 1) + w * (S - 1), S - 1);
  }
  *lo = static_cast<int>(std::max<int64_t>(0, l));
  *hi = static_cast<int>(std::min<int64_t>(m - 1, h));
}

float SquaredDistance(const float* x, const float* y, int dims) {
  float s = 0;
  for (int k = 0; k < dims; ++k) {
    const float d = x[k] - y[k];
    s += d * d;
  }
  return s;
}

}  // namespace

bool WholeClipDtwOptions::IsValid(std::string* error) const {
  if (!(band_fraction > 0 && band_fraction <= 1)) {
    if (error) *error = "band_fraction must be in (0, 1]";
    return false;
  }
  return true;
}

int WholeClipBandHalfWidth(int n, int m, const WholeClipDtwOptions& options) {
  const int L = std::max(n, m), S = std::min(n, m);
  if (S <= 1) return L;
  // The small epsilon keeps 0.2 * 15 = 3.0000000000000004 at 3.
  const int w = static_cast<int>(std::ceil(options.band_fraction * L - 1e-9));
  const int reach =
      static_cast<int>(CeilDiv(L - 1, 2 * static_cast<int64_t>(S - 1)));
  return std::max({w, reach, 1});
}

bool InWholeClipBand(int i, int j, int n, int m, int half_width) {
  int lo, hi;
  BandRow(i, n, m, half_width, &lo, &hi);
  return j >= lo && j <= hi;
}

float WholeClipDtw(SeqView a, SeqView b, int dims,
                   const WholeClipDtwOptions& options,
                   std::vector<float>* scratch, int64_t* cells) {
  const int n = a.length, m = b.length;
  if (n == 0 || m == 0) return kInf;
  const int w = WholeClipBandHalfWidth(n, m, options);
  std::vector<float> local;
  std::vector<float>& rows = scratch ? *scratch : local;
  // Every read below is of a cell written for this pair (the previous row
  // within its band, this row left of j), so stale contents never matter.
  rows.resize(2 * static_cast<size_t>(m));
  float* prev = rows.data();
  float* cur = rows.data() + m;
  int prev_lo = 0, prev_hi = -1;
  int64_t computed = 0;
  for (int i = 0; i < n; ++i) {
    int lo, hi;
    BandRow(i, n, m, w, &lo, &hi);
    const float* ai = a.frame(i);
    for (int j = lo; j <= hi; ++j) {
      const float c = SquaredDistance(ai, b.frame(j), dims);
      float best;
      if (i == 0 && j == 0) {
        best = c;
      } else {
        const float diag =
            i > 0 && j > 0 && j - 1 >= prev_lo && j - 1 <= prev_hi
                ? prev[j - 1] + 2 * c
                : kInf;
        const float up =
            i > 0 && j >= prev_lo && j <= prev_hi ? prev[j] + c : kInf;
        const float left = j > lo ? cur[j - 1] + c : kInf;
        best = std::min({diag, up, left});
      }
      cur[j] = best;
    }
    computed += hi - lo + 1;
    std::swap(prev, cur);
    prev_lo = lo;
    prev_hi = hi;
  }
  if (cells) *cells += computed;
  return prev[m - 1] / static_cast<float>(n + m);
}

std::vector<float> ReferencePose(const BodyMotion& motion) {
  NormalizeOptions o;
  o.feature_set = FeatureSet::kF15;
  o.fps = kReferenceFps;
  const FeatureSequence seq = NormalizeMotion(motion, o);
  std::vector<float> out;
  out.reserve(static_cast<size_t>(seq.num_frames) * kReferenceDims);
  for (int f = 0; f < seq.num_frames; ++f) {
    const float* p = seq.feature(f);
    out.insert(out.end(), p, p + kReferenceDims);
  }
  return out;
}

}  // namespace kinematch
