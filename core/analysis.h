// core/analysis.h: analysing one motion for retrieval (paper §3, steps 1–2,
// and step 4 for a query).
//
// A body motion is normalised (core/features.h), cut into kinetic intervals
// (core/kinetic_interval.h) over its feature tracks and into Gaussian
// segments (core/gaussian_segmenter.h) of its feature-joint centroid; then
// its summaries are computed: the intervals' frame ranges and mean feature
// vectors, their arcs sampled for level 2, and the segments' mean feature
// vectors (the descriptors the index tree clusters). The live analyser
// (core/live_analyzer.h) runs the same steps frame by frame.
//
// AnalyzedMotion owns those arrays; MotionView borrows them, from an
// AnalyzedMotion (ViewOf) or from the database's columns
// (core/database.h), and is all that search (core/search.h) reads.
//
// Thread safety: pure functions of their arguments; AnalyzedMotion and
// MotionView are values.

#ifndef KINEMATCH_CORE_ANALYSIS_H_
#define KINEMATCH_CORE_ANALYSIS_H_

#include <string>
#include <vector>

#include "core/features.h"
#include "core/gaussian_segmenter.h"
#include "core/kinetic_interval.h"
#include "core/kmeans_tree.h"
#include "core/motion.h"
#include "core/share.h"
#include "core/span.h"
#include "core/two_level_matcher.h"

namespace kinematch {

struct DatabaseOptions {
  NormalizeOptions normalize;
  // Kinetic intervals on the normalised tracks: tau is in body sizes (1 body
  // size ≈ 1.5 m, so 0.01 ≈ 1.5 cm). ki.max_frames is derived from
  // interval_max_seconds (see EffectiveKiOptions), so leave it 0.
  KineticIntervalOptions ki;
  // Intervals also close after this long (0 = only by tau): level 1 of
  // two-level matching needs several intervals per query, and near-planar
  // stretches otherwise make a short query one or two intervals long
  // (kinematch eval: P@5 on hdm05-xsubject 0.937 -> 0.957, bandai2-content
  // 0.957 -> 0.969 with 1/3 s). In seconds so that `match` at 120 Hz cuts
  // like retrieval at 30 Hz.
  double interval_max_seconds = 1.0 / 3.0;
  // Gaussian segmentation of the normalised body centroid: range 2 sigmas,
  // sigma floor 0.005 body sizes. segmenter.min_frames is derived from
  // segment_min_seconds (see EffectiveSegmenterOptions), so leave it as is.
  GaussianSegmenterOptions segmenter = {/*range=*/2.0, /*min_frames=*/8,
                                        /*sigma_floor=*/0.005};
  double segment_min_seconds = 0.25;
  // What the k-means tree indexes: Gaussian segments (the paper's M_KI +
  // M_GS, default) or kinetic intervals (M_KI alone: many more, shorter
  // units; for the Table 2 comparison).
  enum class IndexUnit { kSegments = 0, kIntervals = 1 };
  IndexUnit index_unit = IndexUnit::kSegments;
  // Multilayer k-means tree over the units' descriptors (mean features):
  // branching 8, leaves of at most 16 units (iterations and seed are the
  // tree's defaults; an index file does not store them).
  KMeansTreeOptions tree = {/*branching=*/8, /*leaf_size=*/16};

  bool IsValid(std::string* error) const;
};

// Everything retrieval needs about one motion (a database entry or a query).
struct AnalyzedMotion {
  FeatureSequence seq;                     // normalised frames
  std::vector<KineticInterval> intervals;  // over seq.tracks
  std::vector<FrameRange> segments;        // Gaussian segments
  // Summaries (ComputeSummaries): the intervals' frame ranges, contiguous
  // for views; their mean feature vectors (intervals x seq.dims); their arcs
  // sampled for level 2 (SampleArcs: intervals x tracks x kArcSamples x 3);
  // the segments' mean feature vectors (segments x seq.dims).
  std::vector<FrameRange> interval_ranges;
  std::vector<float> interval_means;
  std::vector<float> interval_samples;
  std::vector<float> segment_descriptors;

  int num_intervals() const { return static_cast<int>(intervals.size()); }
};

// One motion as retrieval reads it: borrowed arrays, from an AnalyzedMotion
// (ViewOf) or from the database's columnar storage (Database::motion), which
// may be an index file mapped into memory. Does NOT own its data.
struct MotionView {
  int num_frames = 0;
  int dims = 0;          // floats per feature frame
  int num_tracks = 0;    // feature joints (3 pose floats each, then the root)
  double fps = 0;        // feature frame rate
  float body_size = 0;   // metres
  Span<float> features;  // num_frames x dims
  Span<FrameRange> intervals;  // kinetic intervals, in frame order
  Span<float> interval_means;  // intervals x dims
  // Optional (empty: computed where needed): DerivativeTransform of
  // interval_means (core/ddtw.h), as a database keeps it.
  Span<float> interval_derivs;
  Span<float> interval_samples;     // intervals x num_tracks x kArcSamples x 3
  Span<FrameRange> segments;        // Gaussian segments
  Span<float> segment_descriptors;  // segments x dims

  int num_intervals() const { return static_cast<int>(intervals.size()); }
  int num_segments() const { return static_cast<int>(segments.size()); }
  const float* feature(int f) const {
    return features.data() + static_cast<size_t>(f) * dims;
  }
};

// Intervals [first, last) of a motion as the two-level matcher reads them.
IntervalView IntervalsOf(const MotionView& m, int first, int last);

// The view of an analysed motion. REQUIRES: its summaries are computed
// (AnalyzeMotion and the live analyser do that). m must outlive the view.
MotionView ViewOf(const AnalyzedMotion& m);

// All of an analysed motion's intervals: IntervalsOf(ViewOf(m), 0,
// m.num_intervals()). m must outlive the view.
IntervalView AllIntervalsOf(const AnalyzedMotion& m);

// The kinetic-interval options in force: ki with max_frames set from
// interval_max_seconds at the feature rate.
KineticIntervalOptions EffectiveKiOptions(const DatabaseOptions& options);

// The Gaussian segmenter options in force: segmenter with min_frames set
// from segment_min_seconds at the feature rate.
GaussianSegmenterOptions EffectiveSegmenterOptions(
    const DatabaseOptions& options);

// The segmented signal: the centroid of a feature frame's joints (the first
// 3 * num_joints floats). AnalyzeMotion and the live analyser share it, so
// batch and incremental segments agree bit for bit.
void FeatureCentroid(const float* feature, int num_joints, float* out);

// Thread CPU seconds spent in each step of AnalyzeMotion (added to, so one
// struct can sum a whole build; a step that did not run adds 0).
struct AnalysisTimes {
  double normalize = 0;  // NormalizeMotion (step 1)
  double ki = 0;         // kinetic intervals with their Ceres fits (step 2)
  double gaussian = 0;   // Gaussian segmentation of the centroid
  double summaries = 0;  // ComputeSummaries
  void Add(const AnalysisTimes& o) {
    normalize += o.normalize;
    ki += o.ki;
    gaussian += o.gaussian;
    summaries += o.summaries;
  }
};

// Analyses a whole body motion (steps 1–2, or 4 for a query). With `times`,
// adds each step's thread CPU time to it (for `kinematch bench build`).
// With `share` (core/share.h), the interval arcs are fitted through it
// (SegmentKineticIntervals): the same result.
AnalyzedMotion AnalyzeMotion(const BodyMotion& motion,
                             const DatabaseOptions& options,
                             AnalysisTimes* times = nullptr,
                             const ShareFn& share = {});
// Fills interval_ranges, interval_means, interval_samples and
// segment_descriptors from seq, intervals and segments.
void ComputeSummaries(AnalyzedMotion* motion);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_ANALYSIS_H_
