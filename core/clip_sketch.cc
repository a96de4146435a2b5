#include "core/clip_sketch.h"

#include <algorithm>

#include "core/distance.h"

namespace kinematch {

void ClipSketch(SeqView seq, float* out) {
  const int n = seq.length, d = seq.dims;
  for (int k = 0; k < kSketchFrames; ++k) {
    const int a = std::min(
        n - 1, static_cast<int>(static_cast<int64_t>(k) * n / kSketchFrames));
    const int b = std::max(a + 1, static_cast<int>(static_cast<int64_t>(k + 1) *
                                                   n / kSketchFrames));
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

float SketchDistance(const float* a, const float* b, int dims) {
  return SquaredL2(a, b, kSketchFrames * dims) / kSketchFrames;
}

}  // namespace kinematch
