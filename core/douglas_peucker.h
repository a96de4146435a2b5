// core/douglas_peucker.h: the knots of Douglas-Peucker simplification over
// a sampled curve, for any distance of a sample from a chord (the ring
// angles of a kinetic interval, a reconstructed root track).
//
// Thread safety: a function of its arguments; its work stack is
// thread_local.

#ifndef KINEMATCH_CORE_DOUGLAS_PEUCKER_H_
#define KINEMATCH_CORE_DOUGLAS_PEUCKER_H_

#include <utility>
#include <vector>

namespace kinematch {

// Replaces *knots with the knot indices of samples 0..n-1 in increasing
// order, first 0 and last n - 1 (none for n <= 0, only 0 for n == 1), such
// that every sample between two consecutive knots a < b is within
// `tolerance` of their chord. chord(a, b) returns the error function of
// that chord: error(i), for a < i < b, a sample's distance (any measure
// that `tolerance` is in, e.g. squared). A chord with a sample farther than
// `tolerance` is split at its farthest sample (the first of equals).
template <typename Chord>
void DouglasPeuckerKnots(int n, double tolerance, Chord chord,
                         std::vector<int>* knots) {
  knots->clear();
  if (n <= 0) return;
  knots->push_back(0);
  if (n == 1) return;
  // Explicit stack of chords [a, b]; right halves are pushed first so that
  // knots come out in order.
  thread_local std::vector<std::pair<int, int>> stack;
  stack.clear();
  stack.emplace_back(0, n - 1);
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    const auto error = chord(a, b);
    double worst = -1;
    int worst_i = -1;
    for (int i = a + 1; i < b; ++i) {
      const double e = error(i);
      if (e > worst) {
        worst = e;
        worst_i = i;
      }
    }
    if (worst_i >= 0 && worst > tolerance) {
      stack.emplace_back(worst_i, b);
      stack.emplace_back(a, worst_i);
    } else {
      knots->push_back(b);
    }
  }
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_DOUGLAS_PEUCKER_H_
