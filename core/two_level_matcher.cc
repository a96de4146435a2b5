#include "core/two_level_matcher.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "core/ddtw.h"

namespace kinematch {

bool TwoLevelOptions::IsValid(std::string* error) const {
  if (!(w_d >= 0 && w_i >= 0 && value_weight >= 0) || !std::isfinite(w_d) ||
      !std::isfinite(w_i) || !std::isfinite(value_weight)) {
    *error = "w_d, w_i and value_weight must be finite and >= 0";
    return false;
  }
  for (float w : joint_weights) {
    if (!(w >= 0) || !std::isfinite(w)) {
      *error = "joint weights must be finite and >= 0";
      return false;
    }
  }
  if (max_samples < 0) {
    *error = "max_samples must be >= 0";
    return false;
  }
  return true;
}

float ArcPairDistance(const KineticInterval& a, const KineticInterval& b,
                      const std::vector<float>& joint_weights, int max_samples,
                      int64_t* samples) {
  const int tracks = static_cast<int>(std::min(a.arcs.size(), b.arcs.size()));
  int m = std::max(1, std::min(a.length(), b.length()));
  if (max_samples > 0) m = std::min(m, max_samples);
  double sum = 0;
  for (int k = 0; k < m; ++k) {
    const float s = (k + 0.5f) / m;
    for (int t = 0; t < tracks; ++t) {
      const float w = t < static_cast<int>(joint_weights.size())
                          ? joint_weights[t]
                          : 1.0f;
      if (w == 0) continue;
      const Eigen::Vector3f pa = a.arcs[t].Evaluate(s, a.length());
      const Eigen::Vector3f pb = b.arcs[t].Evaluate(s, b.length());
      sum += w * (pa - pb).squaredNorm();
    }
  }
  if (samples != nullptr) *samples += static_cast<int64_t>(m) * tracks;
  return static_cast<float>(sum / m);
}

TwoLevelResult MatchTwoLevel(const IntervalView& query,
                             const IntervalView& candidate,
                             const TwoLevelOptions& options,
                             TwoLevelScratch* scratch) {
  assert(query.count >= 1 && candidate.count >= 1);
  assert(query.dims == candidate.dims);
  const int m = query.count, n = candidate.count, d = query.dims;
  TwoLevelResult result;

  // Level 1: (D)DTW on the interval means.
  DerivativeTransform(SeqView{query.means, m, d}, &scratch->dq);
  DerivativeTransform(SeqView{candidate.means, n, d}, &scratch->dc);
  const float alpha = options.value_weight;
  const float inv_mean_len =
      static_cast<float>(m) /
      std::max(1, query.intervals[m - 1].end - query.intervals[0].start);
  auto cell = [&](int i, int j) {
    const float* dq = scratch->dq.data() + static_cast<size_t>(i) * d;
    const float* dc = scratch->dc.data() + static_cast<size_t>(j) * d;
    const float* q = query.means + static_cast<size_t>(i) * d;
    const float* c = candidate.means + static_cast<size_t>(j) * d;
    float der = 0, val = 0;
    for (int k = 0; k < d; ++k) {
      const float x = dq[k] - dc[k];
      const float y = q[k] - c[k];
      der += x * x;
      val += y * y;
    }
    if (!options.length_weighted) return der + alpha * val;
    const float w = 0.5f * (query.intervals[i].length() +
                            candidate.intervals[j].length()) * inv_mean_len;
    return w * (der + alpha * val);
  };
  scratch->cost.assign(static_cast<size_t>(m) * n, 0.0f);
  float* D = scratch->cost.data();
  const float kInf = std::numeric_limits<float>::infinity();
  const float penalty = options.warp_penalty;
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      const float c = cell(i, j);
      float best;
      if (i == 0 && j == 0) {
        best = 0;
      } else if (i == 0) {
        best = options.open_begin_end ? 0 : D[j - 1] + penalty;
      } else if (j == 0) {
        best = D[static_cast<size_t>(i - 1) * n] + penalty;
      } else {
        best = std::min({D[static_cast<size_t>(i - 1) * n + j] + penalty,
                         D[static_cast<size_t>(i) * n + j - 1] + penalty,
                         D[static_cast<size_t>(i - 1) * n + j - 1]});
      }
      D[static_cast<size_t>(i) * n + j] = c + best;
    }
  }
  result.cells += static_cast<int64_t>(m) * n;
  result.cell_dims += static_cast<int64_t>(m) * n * d * 2;

  int end = n - 1;
  if (options.open_begin_end) {
    float best = kInf;
    for (int j = 0; j < n; ++j) {
      const float v = D[static_cast<size_t>(m - 1) * n + j];
      if (v < best) {
        best = v;
        end = j;
      }
    }
  }
  const float sim = D[static_cast<size_t>(m - 1) * n + end];

  // Level 2 along the path, walked back from (m-1, end).
  int64_t samples = 0;
  double refine = 0;
  int i = m - 1, j = end;
  while (true) {
    const KineticInterval& a = query.intervals[i];
    const KineticInterval& b = candidate.intervals[j];
    const int la = std::max(1, a.length()), lb = std::max(1, b.length());
    const float ratio = static_cast<float>(std::max(la, lb)) /
                        static_cast<float>(std::min(la, lb));
    refine += ratio * ArcPairDistance(a, b, options.joint_weights,
                                      options.max_samples, &samples);
    if (i == 0 && (options.open_begin_end || j == 0)) break;
    if (i == 0) {
      --j;
      continue;
    }
    if (j == 0) {
      --i;
      continue;
    }
    const float up = D[static_cast<size_t>(i - 1) * n + j] + penalty;
    const float left = D[static_cast<size_t>(i) * n + j - 1] + penalty;
    const float diag = D[static_cast<size_t>(i - 1) * n + j - 1];
    if (diag <= up && diag <= left) {
      --i;
      --j;
    } else if (up <= left) {
      --i;
    } else {
      --j;
    }
  }
  result.first = j;
  result.last = end + 1;
  result.cells += samples;
  result.cell_dims += samples * 3 * 2;
  const float inv_m = 1.0f / m;
  result.level1 = sim * inv_m;
  result.level2 = static_cast<float>(refine) * inv_m;
  result.distance = options.w_d * result.level1 + options.w_i * result.level2;
  return result;
}

}  // namespace kinematch
