// Evaluation only: `kinematch bench` and `kinematch eval` measure with it;
// build, query and serve never call it.
// core/recall.h: recall of an approximate top k against exhaustive search,
// the two conventions `kinematch bench query` and `kinematch eval` report.
//
//   exact recall@k   the share of the exhaustive top k that the approximate
//                    top k also returns (by motion id);
//   epsilon-recall   the ANN-benchmarks convention (Aumüller et al., "ANN-
//                    Benchmarks", 2018): the share of the approximate top k
//                    whose exhaustive distance is <= (1 + eps) x the
//                    exhaustive k-th distance. A returned motion counts when
//                    it is as close as the k-th true neighbour up to eps, so
//                    near-ties (many motions within a per cent of each
//                    other) do not count as misses.
//
// The exhaustive distance of a returned motion is the score exhaustive
// search gives it (Database::ExhaustiveHit): DTW of the query's frames over
// the whole motion (clip) or its best window, as the match mode says,
// divided by the query length, with the window charge and the hub
// correction (core/search.h, Hit::score); not the approximate search's own
// score. Both are divided by k (the number of exhaustive hits), so
// returning fewer than k hits loses recall.
//
// Thread safety: pure functions.

#ifndef KINEMATCH_CORE_RECALL_H_
#define KINEMATCH_CORE_RECALL_H_

#include <cstddef>
#include <vector>

namespace kinematch {

// exhaustive_ids: the exhaustive top k (motion ids); found_ids: the
// approximate top hits. 0 when exhaustive_ids is empty.
inline double ExactRecall(const std::vector<int>& exhaustive_ids,
                          const std::vector<int>& found_ids) {
  if (exhaustive_ids.empty()) return 0;
  int common = 0;
  for (int id : exhaustive_ids) {
    for (int f : found_ids) {
      if (f == id) {
        ++common;
        break;
      }
    }
  }
  return static_cast<double>(common) / exhaustive_ids.size();
}

// found_exhaustive_distances: the exhaustive distance of each approximate
// hit's motion (any order); kth_distance: the exhaustive k-th distance;
// k: the number of exhaustive hits (the denominator). 0 when k <= 0.
inline double EpsilonRecall(
    const std::vector<float>& found_exhaustive_distances, float kth_distance,
    int k, double eps) {
  if (k <= 0) return 0;
  const double bound = (1.0 + eps) * static_cast<double>(kth_distance);
  int close = 0;
  for (float d : found_exhaustive_distances) close += d <= bound;
  if (close > k) close = k;
  return static_cast<double>(close) / k;
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_RECALL_H_
