// core/confidence.h: a confidence in [0, 1] for every hit, calibrated
// against the distances at which a database finds unrelated motions.
//
// The null distribution: at build time, `samples` query-like windows are cut
// from database motions (motion, length and position drawn from a fixed
// seed), each is searched against the database with its own motion and
// every motion of its own label excluded (only its own motion when it has
// no label), and the top hit's distance is kept. The sorted distances are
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

#include "core/search.h"
#include "core/status.h"

namespace kinematch {

class Database;

// The "nothing close" threshold: a top hit below it means the index holds
// nothing close to the query. Chosen on the real protocols (docs/design.md,
// "Confidence"): at most 5 % of queries whose class is in the index fall
// below it.
constexpr float kDefaultMinConfidence = 0.2f;

// The seed `kinematch build` calibrates with.
constexpr uint64_t kDefaultCalibrationSeed = 20261215;

struct CalibrationOptions {
  uint64_t seed = kDefaultCalibrationSeed;
  int samples = 256;       // windows searched (>= 2)
  int quantiles = 101;     // stored quantiles (>= 2): percentiles
  double min_seconds = 1;  // window lengths, uniform in [min, max] seconds;
  double max_seconds = 8;  // a shorter motion is taken whole
  int threads = 1;         // searches in parallel (the result is the same)
  // How the windows are searched: the offline defaults, top hit only.
  SearchOptions search;

  CalibrationOptions() { search.top_k = 1; }
  bool IsValid(std::string* error) const;
};

class ConfidenceCalibration {
 public:
  // Summarises a null sample of top-hit distances (any order; non-finite
  // values are dropped) into `quantiles` quantiles (linear interpolation
  // between order statistics). InvalidArgument when fewer than 2 finite
  // distances or quantiles < 2.
  static StatusOr<ConfidenceCalibration> FromSample(
      std::vector<float> distances, int quantiles, uint64_t seed);
  // From stored quantiles (the index file): Corruption unless there are >= 2,
  // all finite, >= 0 and non-decreasing.
  static StatusOr<ConfidenceCalibration> FromQuantiles(
      std::vector<float> quantiles, uint32_t samples, uint64_t seed);

  // In [0, 1]; non-increasing in distance; 1 for distance <= 0 and for
  // distance <= q_0 < q_{K-1}, 0 for distance >= q_{K-1} and for NaN.
  float Confidence(float distance) const;

  const std::vector<float>& quantiles() const { return quantiles_; }
  uint32_t samples() const { return samples_; }  // null distances summarised
  uint64_t seed() const { return seed_; }

 private:
  std::vector<float> quantiles_;
  uint32_t samples_ = 0;
  uint64_t seed_ = 0;
};

// Draws the windows and searches them (see the file comment). REQUIRES:
// db.has_index() (two-level search). InvalidArgument when the options are
// invalid or fewer than 2 windows found a hit (a database of one motion, or
// of one label).
StatusOr<ConfidenceCalibration> CalibrateConfidence(
    const Database& db, const CalibrationOptions& o);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_CONFIDENCE_H_
