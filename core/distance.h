// core/distance.h: the squared Euclidean distance every kernel compares with.
//
// One definition, vectorised by Eigen: its packet sums reorder the
// additions, so results equal a plain left-to-right loop only to rounding
// (the tests' scalar references allow for that).
//
// Thread safety: pure functions.

#ifndef KINEMATCH_CORE_DISTANCE_H_
#define KINEMATCH_CORE_DISTANCE_H_

#include <Eigen/Core>

namespace kinematch {

// |x - y|^2 over n floats.
inline float SquaredL2(const float* x, const float* y, int n) {
  using V = Eigen::Map<const Eigen::VectorXf>;
  return (V(x, n) - V(y, n)).squaredNorm();
}

// sum_k w[k] (x[k] - y[k])^2 over n floats.
inline float WeightedSquaredL2(const float* x, const float* y, const float* w,
                               int n) {
  using V = Eigen::Map<const Eigen::VectorXf>;
  return (V(w, n).array() * (V(x, n) - V(y, n)).array().square()).sum();
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_DISTANCE_H_
