#include "core/clip_sketch.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/distance.h"

namespace kinematch {

void PiecewiseMeans(SeqView seq, int rows, float* out) {
  const int n = seq.length, d = seq.dims;
  for (int k = 0; k < rows; ++k) {
    const int a =
        std::min(n - 1, static_cast<int>(static_cast<int64_t>(k) * n / rows));
    const int b = std::max(
        a + 1, static_cast<int>(static_cast<int64_t>(k + 1) * n / rows));
    float* row = out + static_cast<size_t>(k) * d;
    std::fill(row, row + d, 0.0f);
    for (int f = a; f < b; ++f) {
      const float* x = seq.data + static_cast<size_t>(f) * d;
      for (int j = 0; j < d; ++j) row[j] += x[j];
    }
    const float inv = 1.0f / static_cast<float>(b - a);
    for (int j = 0; j < d; ++j) row[j] *= inv;
  }
}

void ClipSketch(SeqView seq, float* out) {
  PiecewiseMeans(seq, kSketchFrames, out);
}

float ShortClipEstimate(const float* query_means, int query_rows,
                        int query_frames, const float* clip_sketch,
                        int clip_frames, int dims, float warp_penalty) {
  double sum = 0;
  for (int r = 0; r < query_rows; ++r) {
    const float* x = query_means + static_cast<size_t>(r) * dims;
    float best = std::numeric_limits<float>::infinity();
    for (int k = 0; k < kSketchFrames; ++k) {
      best = std::min(
          best,
          SquaredL2(x, clip_sketch + static_cast<size_t>(k) * dims, dims));
    }
    sum += best;
  }
  const double u = static_cast<double>(query_frames) / query_rows;
  return static_cast<float>(
      (u * sum + warp_penalty * std::abs(query_frames - clip_frames)) /
      query_frames);
}

float SketchDistance(const float* a, const float* b, int dims) {
  return SquaredL2(a, b, kSketchFrames * dims) / kSketchFrames;
}

float SketchDtwDistance(const float* query_sketch, int query_frames,
                        const float* clip_sketch, int clip_frames, int dims,
                        float warp_penalty, float abandon_above, int* rows) {
  constexpr int K = kSketchFrames;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const float u = static_cast<float>(query_frames) / K;
  const float v = static_cast<float>(clip_frames) / K;
  const float p = warp_penalty;
  const float diag_w = std::max(u, v), diag_p = p * std::abs(u - v);
  const float up_p = p * u, left_p = p * v;
  // Every later query row is entered by a diagonal or an upward step.
  const float per_row = std::min(diag_p, up_p);
  // The bound on the raw cost (abandon_above is per query frame), a little
  // loose so that rounding never abandons a result equal to the bound.
  const float bound =
      abandon_above * static_cast<float>(query_frames) * (1.0f + 1e-5f);
  // The clip's rows transposed (dimension-major, K floats each), so that one
  // query row's distances to all K clip rows are one vectorisable loop;
  // wider sketches take the per-pair distance.
  constexpr int kMaxDims = 64;
  float clip_t[kMaxDims * K];
  const bool transposed = dims <= kMaxDims;
  if (transposed) {
    for (int b = 0; b < K; ++b) {
      for (int j = 0; j < dims; ++j) {
        clip_t[j * K + b] = clip_sketch[static_cast<size_t>(b) * dims + j];
      }
    }
  }
  float prev[K], cur[K], dist[K];
  for (int a = 0; a < K; ++a) {
    const float* q = query_sketch + static_cast<size_t>(a) * dims;
    if (transposed) {
      for (int b = 0; b < K; ++b) dist[b] = 0.0f;
      for (int j = 0; j < dims; ++j) {
        const float x = q[j];
        const float* column = clip_t + j * K;
        for (int b = 0; b < K; ++b) {
          const float t = column[b] - x;
          dist[b] += t * t;
        }
      }
    } else {
      for (int b = 0; b < K; ++b) {
        dist[b] =
            SquaredL2(q, clip_sketch + static_cast<size_t>(b) * dims, dims);
      }
    }
    // Row 0 starts at (0, 0) and runs left to right; later rows come from
    // the row below (diagonal or upward) or their left neighbour.
    if (a == 0) {
      cur[0] = diag_w * dist[0] + diag_p;
      for (int b = 1; b < K; ++b) {
        cur[b] = cur[b - 1] + (v * dist[b] + left_p);
      }
    } else {
      cur[0] = prev[0] + (u * dist[0] + up_p);
      for (int b = 1; b < K; ++b) {
        const float from_below =
            std::min(prev[b - 1] + (diag_w * dist[b] + diag_p),
                     prev[b] + (u * dist[b] + up_p));
        cur[b] = std::min(from_below, cur[b - 1] + (v * dist[b] + left_p));
      }
    }
    float row_min = cur[0];
    for (int b = 1; b < K; ++b) row_min = std::min(row_min, cur[b]);
    if (rows != nullptr) *rows = a + 1;
    if (row_min + per_row * (K - 1 - a) > bound) return kInf;
    std::copy(cur, cur + K, prev);
  }
  const float result = prev[K - 1] / static_cast<float>(query_frames);
  return result > abandon_above ? kInf : result;
}

}  // namespace kinematch
