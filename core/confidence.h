// core/confidence.h: a confidence in [0, 1] for every hit, calibrated
// against the distances at which a database finds unrelated motions.
//
// The null distribution: at build time, `samples` query-like windows are cut
// from database motions (motion, length and position drawn from a fixed
// seed), each is searched against the database with its own motion and
// every motion of its own label excluded (only its own motion when it has
// no label), and the top hit's distance is kept (its Hit::score: the
// distance less the hub correction, core/hubness.h, when the database has
// radii; so a database's radii are set before it is calibrated, and a hit's
// confidence is read from its score). The sorted distances are
// summarised as `quantiles` evenly spaced quantiles q_0 (the smallest) ..
// q_{K-1} (the largest). A hit at distance d then has
//   confidence(d) = share of that null distribution lying above d,
// linearly interpolated between the quantiles: 1 at or below q_0 (so d = 0
// gives 1), 0 at or above q_{K-1}, non-increasing in d. It reads like one
// minus a p-value: a query whose class is absent from the index gets a
// confidence spread evenly over [0, 1]; a threshold C keeps such a query's
// top hit with probability about 1 - C. docs/design.md says why this
// calibration and what it costs.
//
// What is calibrated is a score, not the raw distance: the hit's distance
// relative to how much the query moves, score = distance / (spread + floor),
// spread = QuerySpread of the query's feature frames (their mean squared
// distance to the query's mean frame) and floor = spread_floor (0.03). A
// DTW distance grows with the motion compared: in a library of HDM05 and
// Bandai takes, cross-actor HDM05 matches of the right class lie at ~5x
// the distance of Bandai same-actor matches of the wrong one, so no
// threshold on the raw distance serves both; relative to the query's own
// spread they do (mixed protocol: ROC AUC 0.872 -> 0.92, docs/design.md,
// "Confidence"). The floor keeps a query that hardly moves (a frozen pose)
// from scoring any distance as close. A calibration read from an index
// written before scores (layout version 1) has spread_floor 0: its score is
// the distance, as it was calibrated.
//
// An index without a calibration (built before it existed) gives every hit
// kConfidenceUnknown (-1); rebuild the index to get confidences.
//
// Thread safety: a ConfidenceCalibration is an immutable value;
// CalibrateConfidence reads the database only (its threads each search with
// their own scratch).

#ifndef KINEMATCH_CORE_CONFIDENCE_H_
#define KINEMATCH_CORE_CONFIDENCE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/ddtw.h"
#include "core/search.h"
#include "core/status.h"

namespace kinematch {

class Database;

// The "nothing close" threshold: a top hit below it means the index holds
// nothing close to the query. Chosen on the three real protocols with each
// query's class left in and left out of the library (`kinematch eval`,
// docs/design.md "Nothing close"): the highest threshold that rejects at
// most 5 % of present-class queries on every protocol. At 0.75 the present /
// absent shares rejected are 0.000 / 0.846 (hdm05-xsubject), 0.000 / 0.500
// (bandai2-content) and 0.035 / 0.775 (mixed); 0.8 rejects 7.4 % of mixed's
// present-class queries, and the old 0.4 rejected only 16-59 % of the
// absent ones. Bandai-2's classes lie close to one another (walk, walk-left,
// walk-right...), so its absent-class queries are the hardest to reject.
constexpr float kDefaultMinConfidence = 0.75f;

// The seed `kinematch build` calibrates with.
constexpr uint64_t kDefaultCalibrationSeed = 20261215;
// The spread floor `kinematch build` calibrates with (squared feature units,
// per frame; a query's spread is ~0.1 for most HDM05 and Bandai clips).
constexpr float kDefaultSpreadFloor = 0.03f;

// Mean over the frames of the squared L2 distance of each frame to the
// frames' mean: 0 for a frozen pose. `sums` is scratch (resized to dims).
// 0 for no frames.
float QuerySpread(SeqView frames, std::vector<double>* sums);

struct CalibrationOptions {
  uint64_t seed = kDefaultCalibrationSeed;
  int samples = 256;       // windows searched (>= 2)
  int quantiles = 101;     // stored quantiles (>= 2): percentiles
  double min_seconds = 1;  // window lengths, uniform in [min, max] seconds;
  double max_seconds = 8;  // a shorter motion is taken whole
  int threads = 1;         // searches in parallel (the result is the same)
  // The score's floor (see the file comment; > 0).
  float spread_floor = kDefaultSpreadFloor;
  // How the windows are searched: the offline defaults, top hit only.
  SearchOptions search;

  CalibrationOptions() { search.top_k = 1; }
  bool IsValid(std::string* error) const;
};

class ConfidenceCalibration {
 public:
  // Summarises a null sample of top-hit scores (any order; non-finite
  // values are dropped) into `quantiles` quantiles (linear interpolation
  // between order statistics). InvalidArgument when fewer than 2 finite
  // scores, quantiles < 2 or a spread_floor that is negative or not finite.
  static StatusOr<ConfidenceCalibration> FromSample(std::vector<float> scores,
                                                    int quantiles,
                                                    uint64_t seed,
                                                    float spread_floor);
  // From stored quantiles (the index file): Corruption unless there are >= 2,
  // all finite, >= 0 and non-decreasing, and the floor finite and >= 0.
  static StatusOr<ConfidenceCalibration> FromQuantiles(
      std::vector<float> quantiles, uint32_t samples, uint64_t seed,
      float spread_floor);

  // The score of a hit at `distance` for a query of QuerySpread `spread`:
  // distance / (spread + spread_floor), or the distance itself when
  // spread_floor is 0 (a version-1 calibration).
  float Score(float distance, float spread) const {
    return spread_floor_ > 0 ? distance / (spread + spread_floor_) : distance;
  }
  // Confidence(Score(distance, spread)).
  float Confidence(float distance, float spread) const {
    return Confidence(Score(distance, spread));
  }
  // Of a score: in [0, 1]; non-increasing in the score; 1 for score <= 0
  // and for score <= q_0 < q_{K-1}, 0 for score >= q_{K-1} and for NaN.
  float Confidence(float score) const;

  const std::vector<float>& quantiles() const { return quantiles_; }
  uint32_t samples() const { return samples_; }  // null scores summarised
  uint64_t seed() const { return seed_; }
  float spread_floor() const { return spread_floor_; }

 private:
  std::vector<float> quantiles_;
  uint32_t samples_ = 0;
  uint64_t seed_ = 0;
  float spread_floor_ = 0;
};

// Draws the windows and searches them (see the file comment). REQUIRES:
// db.has_index() (two-level search). InvalidArgument when the options are
// invalid or fewer than 2 windows found a hit (a database of one motion, or
// of one label).
StatusOr<ConfidenceCalibration> CalibrateConfidence(
    const Database& db, const CalibrationOptions& o);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_CONFIDENCE_H_
