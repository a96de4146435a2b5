// core/distance.h: the squared Euclidean distance every kernel compares with.
//
// One definition, vectorised by Eigen: its packet sums reorder the
// additions, so results equal a plain left-to-right loop only to rounding
// (the tests' scalar references allow for that).
//
// SquaredL2Block is the dense form for a DTW cost matrix: a few query rows
// against every candidate row at once, vectorised across candidates, with
// an AVX2 + FMA build chosen at run time on x86-64 CPUs that have them (the
// default build targets baseline x86-64, whose SSE2 is 4 floats wide).
//
// Thread safety: pure functions.

#ifndef KINEMATCH_CORE_DISTANCE_H_
#define KINEMATCH_CORE_DISTANCE_H_

#include <Eigen/Core>
#include <cstddef>

namespace kinematch {

// |x - y|^2 over n floats.
inline float SquaredL2(const float* x, const float* y, int n) {
  using V = Eigen::Map<const Eigen::VectorXf>;
  return (V(x, n) - V(y, n)).squaredNorm();
}

// The most query rows SquaredL2Block takes per call, and the multiple of
// columns it takes (pad the candidate side with columns of zeros).
constexpr int kL2BlockRows = 4;
constexpr int kL2BlockColumns = 8;

// out[r * n + j] = |x_r - y_j|^2 for r < rows, j < n, where x_r is row r of
// x (rows x w, row-major) and y_j column j of yt (w x n: the candidate rows
// transposed). Each sum runs over k in order, so it equals the scalar loop
// to the rounding of one fused multiply-add per term.
// REQUIRES: 1 <= rows <= kL2BlockRows; n a multiple of kL2BlockColumns; out
// holds rows x n floats and does not overlap x or yt.
void SquaredL2Block(const float* x, int rows, const float* yt, int n, int w,
                    float* out);

// SquaredL2Block over columns of a wider transposed array: term k of column
// j at yt[k * stride + j] (a tile of a w x stride array starting at column
// yt - base), the same sums. REQUIRES: stride >= n, and SquaredL2Block's.
void SquaredL2BlockStrided(const float* x, int rows, const float* yt,
                           size_t stride, int n, int w, float* out);

namespace internal {
// SquaredL2Block's baseline build, whatever the CPU (for tests).
void SquaredL2BlockBaseline(const float* x, int rows, const float* yt, int n,
                            int w, float* out);
// Whether SquaredL2Block takes its AVX2 + FMA build on this CPU.
bool SquaredL2BlockUsesAvx2();
}  // namespace internal

}  // namespace kinematch

#endif  // KINEMATCH_CORE_DISTANCE_H_
