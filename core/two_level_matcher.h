// core/two_level_matcher.h: two-level matching on kinetic intervals (paper §4).
//
// Level 1 aligns the query's sequence of per-interval mean feature vectors
// with a candidate's by DDTW (eq. 6–7): O((m/K)(n/L)) cells instead of the
// O(mn) of frame-level DTW. Level 2 refines the score along the level-1
// path: each matched pair of intervals (KI_i with N frames, KI_j with M
// frames) is resampled on its arcs at min(N, M) instants and compared with a
// per-joint weighted Euclidean distance, scaled by the speed ratio. Eq. 9:
//   Sim' = w_d * Sim + w_i * sum over the path of ratio * arc_distance.
//
// Where the paper is ambiguous we chose (and measured, see docs/design.md):
//   - the speed ratio is max(N, M) / min(N, M) >= 1, so that a speed
//     mismatch costs the same whichever motion is the faster one (the text's
//     N / M is asymmetric);
//   - the arc distance of a pair is the mean over its samples of
//     sum_s omega_s |S_i - S_j|^2, sampled at the interval midpoints of
//     (k + 0.5) / m, with arcs evaluated from their fitted planes and angles;
//   - level 1 may add a value term (plain DTW on the means) to the
//     derivative term: DDTW alone is blind to a constant offset, which on
//     short interval sequences confuses a raised arm with a lowered one.
//   - with open_begin_end the candidate side is free at both ends
//     (subsequence matching: the query may match any stretch of a longer
//     database motion); with open_end alone its start is aligned and its
//     end free (prefix matching: the query against the best prefix of the
//     candidate, the live window of a motion under way against the start
//     of a whole take); otherwise both sequences are aligned whole.
//
// Thread safety: pure functions; each thread brings its own scratch.

#ifndef KINEMATCH_CORE_TWO_LEVEL_MATCHER_H_
#define KINEMATCH_CORE_TWO_LEVEL_MATCHER_H_

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/ddtw.h"
#include "core/enum_names.h"
#include "core/kinetic_interval.h"

namespace kinematch {

// Level 2 (kArcs) compares arcs at this many instants, (k + 0.5) / 8 of each
// interval. The paper's grain is min(N, M) frames; with intervals capped at
// 10 feature frames (DatabaseOptions) that is 8–10, and a fixed grain lets
// the database side be sampled once (SampleArcs) instead of per query.
constexpr int kArcSamples = 8;

// A borrowed run of kinetic intervals: their frame ranges, mean feature
// vectors and sampled arcs. Does NOT own its data.
struct IntervalView {
  const float* means = nullptr;           // count x dims
  const FrameRange* intervals = nullptr;  // count, in frame order
  int count = 0;
  int dims = 0;
  int tracks = 0;  // feature joints (the first 3 * tracks dims are poses)
  // The motion's frames (frames x dims) that intervals[].start/end index;
  // needed by Level2::kFrames and kCorridor.
  const float* frames = nullptr;
  // SampleArcs() output for these intervals (count x tracks x kArcSamples
  // x 3); needed by Level2::kArcs.
  const float* samples = nullptr;
  // Optional (nullptr: computed per match), count x dims: the rows, at this
  // run's first interval, of DerivativeTransform of a run of intervals that
  // contains this one (the whole motion's, as a database keeps it; or this
  // run's own). Rows 1 .. count - 2 are then this run's own transform, and
  // its end rows copy their neighbours, as the run's own transform does;
  // a run of 1 or 2 intervals is transformed per match. So a query matched
  // against many candidates, and each candidate region, is not transformed
  // per match.
  const float* derivs = nullptr;
  // Optional (nullptr: built per match), count x 2 dims: Level1Rows() of
  // this run for level1_value_weight, read only by a match whose
  // value_weight equals it (a query matched against many candidates).
  const float* level1_rows = nullptr;
  float level1_value_weight = 0;
};

// Level 1's rows of `v`: row i = [derivative_i, sqrt(value_weight) x
// mean_i], 2 x dims floats (the cell cost of level 1 is the squared
// distance between a query row and a candidate row). *derivs: scratch for
// a run transformed here (IntervalView::derivs).
void Level1Rows(const IntervalView& v, float value_weight,
                std::vector<float>* out, std::vector<float>* derivs);

// Evaluates every arc of `count` intervals at the kArcSamples instants:
// out = count x tracks x kArcSamples x 3 floats.
void SampleArcs(const KineticInterval* intervals, int count,
                std::vector<float>* out);

// What level 2 resamples along the level-1 path.
enum class Level2 {
  // The fitted arcs of each track, evaluated at min(N, M) instants (the
  // paper's reading): compares bone directions only.
  kArcs,
  // The stored normalised frames of both intervals, linearly resampled to
  // min(N, M) instants: also compares root-relative positions and the root
  // speed channels. Measured better on real data (docs/design.md).
  kFrames,
  // Frame-level DTW (with the warp penalty) restricted to the corridor of
  // frame pairs that the level-1 path matched, widened by corridor_margin
  // frames: the refinement a multiresolution DTW would do.
  kCorridor,
};
// "arcs", "frames", "corridor", and "0", "1", "2" (--level2's old
// spelling).
template <>
struct EnumNames<Level2> : EnumNamesBase<Level2> {
  static constexpr const char* kNames[] = {"arcs", "frames", "corridor"};
  static constexpr Level2 kLast = Level2::kCorridor;
  static constexpr EnumAlias<Level2> kAliases[] = {
      {Level2::kArcs, "0"}, {Level2::kFrames, "1"}, {Level2::kCorridor, "2"}};
  static constexpr const char* kUnknown = "arcs";  // the default's
};

// Defaults: the values measured best for retrieval (kinematch eval; see
// docs/design.md), which SearchOptions::match inherits, so search and a
// direct MatchTwoLevel call agree unless told otherwise.
struct TwoLevelOptions {
  float w_d = 1.0f;  // weight of the level-1 (DDTW) score
  float w_i = 1.0f;  // weight of the level-2 (arc interpolation) score
  // Weight of the plain value term added to level 1's derivative cost
  // (DDTW alone is blind to a constant offset).
  float value_weight = 8.0f;
  // Per-track weights omega (empty: 1 for every track); level 2 weighs each
  // track's arc distance, the corridor each track's three pose channels.
  std::vector<float> joint_weights;
  // Added to each non-diagonal level-1 (interval) step: keeps a query from
  // folding many of its intervals onto one candidate interval.
  float interval_warp_penalty = 1.0f;
  // Subsequence alignment (free ends on the candidate side).
  bool open_begin_end = true;
  // Prefix alignment, read when open_begin_end is false: the candidate's
  // first interval (frame) is aligned with the query's, its end is free.
  bool open_end = false;
  // Cap on the resampling grain (min(N, M) samples), bounding level-2 work
  // on very long intervals. 0 = no cap.
  int max_samples = 16;
  Level2 level2 = Level2::kArcs;
  // kCorridor: frames added on each side of the matched intervals, and the
  // cost of a non-diagonal frame step (also exhaustive search's, see
  // SearchOptions).
  int corridor_margin = 1;
  // kCorridor: neighbouring candidate intervals added on each side of those
  // the level-1 path matched (a coarse path may be off by one interval).
  int corridor_intervals = 1;
  // 0.1 (was 0.2): measured with `kinematch eval --frame-warp-penalty` on the
  // three protocols (docs/design.md, "Clip sketches"): 0.2 kept tempo
  // changes too dear (an exhausted walk-turn-right matched straight walks,
  // a grabHighR by another actor lost to raise-up-right-hand takes); 0.05
  // and below let the query fold and lose mAP.
  float frame_warp_penalty = 0.1f;
  // The paper's two-level matching as Table 1 times it: level 1 pure DDTW on
  // the interval means (no value term, no step penalty), level 2 on arcs,
  // both motions aligned whole (`kinematch match`, `bench match`).
  static TwoLevelOptions Paper();

  // Every field: weights and penalties finite and >= 0, counts >= 0, level2
  // a Level2.
  bool IsValid(std::string* error) const;
};

struct TwoLevelResult {
  float distance = 0;  // Sim', divided by the number of query intervals
  float level1 = 0;    // Sim (same normalisation)
  float level2 = 0;    // the interpolation sum (same normalisation)
  int first = 0;       // candidate intervals matched: [first, last)
  int last = 0;
  // kCorridor: the candidate frames of the best frame-level path, [first_frame,
  // last_frame), in the candidate's frame numbering; -1 otherwise.
  int first_frame = -1;
  int last_frame = -1;
  int64_t cells = 0;      // level-1 cells + level-2 sample comparisons
  int64_t cell_dims = 0;  // floats compared
};

struct TwoLevelScratch {
  std::vector<float> dq, dc;  // derivatives
  // Level-1 rows [derivative, sqrt(alpha) x mean]: the query's (m x 2d) and
  // the candidate's transposed (2d x n); `cells` the cost rows being filled.
  std::vector<float> lq, lc, cells;
  std::vector<float> cost;              // m x n accumulated costs
  std::vector<int> start;               // m x n path starts (subsequence)
  std::vector<int> jlo, jhi;            // level-1 path: candidate range per row
  std::vector<float> row0, row1, row2;  // corridor DP rows
  std::vector<float> dim_weights;       // corridor: sqrt(omega) per dimension
  // Corridor: each query row's candidate frames [lo, hi); the candidate's
  // frames transposed (d x stride); a block of query rows (weighted) and
  // their cell costs.
  std::vector<int> corridor_lo, corridor_hi;
  // Corridor: every row's cells (for the best path's first frame), row r
  // at corridor_offset[r].
  std::vector<float> corridor_hist;
  std::vector<int> corridor_offset;
  std::vector<float> corridor_t, corridor_x, corridor_cells;
};

// The level-1 alignment a finished match took: enough to score the same
// pair again with the frame corridor without refilling level 1 (the
// search's re-ranked head, core/search.cc).
struct Level1Path {
  float sim = 0;              // level-1 cost along it (not normalised)
  int first = 0, last = 0;    // candidate intervals matched: [first, last)
  std::vector<int> jlo, jhi;  // per query interval: its candidate intervals
};

// REQUIRES: query.count >= 1, candidate.count >= 1, equal dims and tracks;
// samples on both sides for Level2::kArcs, frames for kFrames / kCorridor;
// abandon_above not NaN.
// path, when not null, receives the level-1 path of a match that was not
// abandoned (and is left as it was otherwise).
//
// Early abandon: returns distance = +inf (and first_frame -1) as soon as it
// proves that distance > abandon_above: a level-1 row minimum, or with
// kCorridor a corridor row minimum, already exceeds it (costs and step
// penalties are >= 0, so row minima never decrease). A distance <=
// abandon_above is never changed; +inf disables it (the overload without
// it). A search passes the bound of the hits it keeps, per candidate.
TwoLevelResult MatchTwoLevel(const IntervalView& query,
                             const IntervalView& candidate,
                             const TwoLevelOptions& options,
                             float abandon_above, TwoLevelScratch* scratch,
                             Level1Path* path = nullptr);
inline TwoLevelResult MatchTwoLevel(const IntervalView& query,
                                    const IntervalView& candidate,
                                    const TwoLevelOptions& options,
                                    TwoLevelScratch* scratch,
                                    Level1Path* path = nullptr) {
  return MatchTwoLevel(query, candidate, options,
                       std::numeric_limits<float>::infinity(), scratch, path);
}

// What MatchTwoLevel returns with options.level2 = Level2::kCorridor for
// this pair, given the Level1Path an earlier MatchTwoLevel of the same pair
// found with the same level-1 options (value_weight, interval_warp_penalty,
// open_begin_end, open_end): the same distance and frames, with only the
// corridor's cells counted, abandoned against abandon_above as MatchTwoLevel
// is. REQUIRES: frames on both sides; path from that match.
TwoLevelResult MatchCorridorOnPath(const IntervalView& query,
                                   const IntervalView& candidate,
                                   const TwoLevelOptions& options,
                                   const Level1Path& path, float abandon_above,
                                   TwoLevelScratch* scratch);
inline TwoLevelResult MatchCorridorOnPath(const IntervalView& query,
                                          const IntervalView& candidate,
                                          const TwoLevelOptions& options,
                                          const Level1Path& path,
                                          TwoLevelScratch* scratch) {
  return MatchCorridorOnPath(query, candidate, options, path,
                             std::numeric_limits<float>::infinity(), scratch);
}

// DD_msm + DD_msi (paper §7.1, the middle column of Table 1): level 1 is
// DDTW on the interval means (classic steps, both motions whole, path traced
// back as MatchTwoLevel traces it); then every matched pair of intervals on
// the path is compared by full DDTW of its frames (sum-of-lengths
// normalised). distance = (level 1 + the pair distances) / a.count.
// REQUIRES: a.count, b.count >= 1, equal dims, frames on both sides.
struct DdtwOnIntervalsResult {
  float distance = 0;
  int64_t cells = 0;  // level-1 cells + frame cells of the pairs
};
DdtwOnIntervalsResult MatchDdtwOnIntervals(const IntervalView& a,
                                           const IntervalView& b,
                                           TwoLevelScratch* scratch,
                                           DtwScratch* dtw_scratch);

// Level2::kFrames distance of frames [a0, a1) of `a` against [b0, b1) of
// `b` (dims floats per frame): both linearly resampled to
// m = min(lengths) (capped by max_samples) instants, mean squared distance.
float FramePairDistance(const float* a, int a0, int a1, const float* b, int b0,
                        int b1, int dims, int max_samples, int64_t* samples);

// The level-2 distance of one pair of intervals from their fitted arcs, at
// min(N, M) instants (capped by max_samples): the scalar reference of the
// sampled kernel MatchTwoLevel uses (exposed for tests and `kinematch match`).
float ArcPairDistance(const KineticInterval& a, const KineticInterval& b,
                      const std::vector<float>& joint_weights, int max_samples,
                      int64_t* samples);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_TWO_LEVEL_MATCHER_H_
