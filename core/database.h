// core/database.h: the motion database, its index, and retrieval (paper §5–6).
//
// Offline (steps 1–3): each motion is normalised (core/features.h), cut into
// kinetic intervals (core/kinetic_interval.h) and Gaussian segments
// (core/gaussian_segmenter.h); the segments' descriptors (their mean feature
// vector) are clustered into a multilayer k-means tree (core/kmeans_tree.h).
//
// Query (steps 4–7): the query is analysed the same way; each of its segments
// descends the tree to its nearest leaves; the database segments found there
// name candidate regions of candidate motions; each candidate region is
// ranked by two-level matching (core/two_level_matcher.h) of the query's
// kinetic intervals against the region's. The exhaustive baseline instead
// runs subsequence DTW over every frame of every database motion.
//
// A Hit names a database motion and the matched window in that motion's own
// source frames (the frame numbers of the file as built).
//
// Storage: every motion's arrays live in columns (all feature frames of all
// motions in one array, then interval ranges, means, sampled arcs, segments,
// descriptors), owned when built in memory or borrowed from a mapped index
// file (FromColumns); motion(id) is a MotionView into them, and search reads
// only views (docs/design.md, "Storage and the index file").
//
// Thread safety: a built Database is immutable; Search() is const and may be
// called from many threads at once. Add()/BuildIndex() need exclusive access.

#ifndef KINEMATCH_CORE_DATABASE_H_
#define KINEMATCH_CORE_DATABASE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/features.h"
#include "core/gaussian_segmenter.h"
#include "core/kinetic_interval.h"
#include "core/motion.h"
#include "core/span.h"
#include "core/status.h"
#include "core/two_level_matcher.h"

namespace kinematch {

class KMeansTree;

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
  // Gaussian segmentation of the normalised body centroid.
  double segment_range = 2.0;
  double segment_min_seconds = 0.25;
  double segment_sigma_floor = 0.005;  // body sizes
  // What the k-means tree indexes: Gaussian segments (the paper's M_KI +
  // M_GS, default) or kinetic intervals (M_KI alone: many more, shorter
  // units; for the Table 2 comparison).
  enum class IndexUnit { kSegments = 0, kIntervals = 1 };
  IndexUnit index_unit = IndexUnit::kSegments;
  // Multilayer k-means tree over the units' descriptors (mean features).
  int tree_branching = 8;
  int tree_leaf_size = 16;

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
  Span<FrameRange> intervals;       // kinetic intervals, in frame order
  Span<float> interval_means;       // intervals x dims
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

// The kinetic-interval options in force: ki with max_frames set from
// interval_max_seconds at the feature rate.
KineticIntervalOptions EffectiveKiOptions(const DatabaseOptions& options);

// The Gaussian segmenter options in force (minimum length converted from
// seconds at the feature rate).
GaussianSegmenterOptions EffectiveSegmenterOptions(
    const DatabaseOptions& options);

// The segmented signal: the centroid of a feature frame's joints (the first
// 3 * num_joints floats). AnalyzeMotion and the live analyser share it, so
// batch and incremental segments agree bit for bit.
void FeatureCentroid(const float* feature, int num_joints, float* out);

// Analyses a whole body motion (steps 1–2, or 4 for a query).
AnalyzedMotion AnalyzeMotion(const BodyMotion& motion,
                             const DatabaseOptions& options);
// Fills interval_ranges, interval_means, interval_samples and
// segment_descriptors from seq, intervals and segments.
void ComputeSummaries(AnalyzedMotion* motion);

struct MotionInfo {
  std::string name;   // path as given to build
  std::string label;  // optional class label
  double source_fps = 0;
  int source_frames = 0;
};

enum class SearchMethod { kTwoLevel, kExhaustive };
bool ParseSearchMethod(const std::string& name, SearchMethod* out);

struct SearchOptions {
  SearchMethod method = SearchMethod::kTwoLevel;
  int top_k = 10;
  // Tree leaves visited per query segment (two-level only).
  int max_leaves = 16;
  // Candidate motions matched (two-level only), the best by segment votes;
  // 0 = all that the tree found.
  int max_candidates = 0;
  // Eq. 9: Sim' = w_d * Sim + w_i * sum over matched intervals of
  // speed_ratio * weighted arc distance.
  float w_d = 1.0f;
  float w_i = 1.0f;
  // Per feature joint weights omega (empty: all 1).
  std::vector<float> joint_weights;
  // Cost of a non-diagonal DTW step (frames for exhaustive search and the
  // corridor re-rank, intervals for level 1), in squared feature units; see
  // DtwOptions. Subsequence search has no band: the penalty is what keeps a
  // query from folding onto a few frames.
  float warp_penalty = 0.2f;
  float interval_warp_penalty = 1.0f;
  // Level-1 value term weight (see TwoLevelOptions).
  float value_weight = 8.0f;
  // What level 2 refines with (see Level2 in two_level_matcher.h): 0 arcs
  // (the paper), 1 resampled frames, 2 the frame corridor.
  int level2 = 0;
  // The best refine_top candidates of level 2 are re-ranked by the frame
  // corridor (Level2::kCorridor) and stay ahead of the rest; 0 = none.
  int refine_top = 6;
  int corridor_margin = 1;     // frames added around the matched intervals
  int corridor_intervals = 1;  // neighbouring intervals added, each side
  // Weight of the level-1 score in the re-ranked head's distance (w_d of the
  // head); 0 ranks the head by the corridor DTW alone, which then estimates
  // the exhaustive distance (for recall against exhaustive search).
  float refine_w_d = 0.0f;
  // false: rank candidates by frame-level subsequence DTW over their
  // regions instead of two-level matching (the paper's M_GS, Gaussian
  // segments only; for the Table 2 comparison).
  bool match_intervals = true;
  // Skip database motions whose name equals this (leave-one-out queries).
  std::string exclude_name;

  bool IsValid(std::string* error) const;
};

struct Hit {
  int motion = -1;
  int start_frame = 0;  // source frames of the database motion
  int end_frame = 0;    // exclusive
  float distance = 0;
};

struct SearchStats {
  int64_t cells = 0;      // distance cells (one per pair compared)
  int64_t cell_dims = 0;  // cells x floats compared in each
  int candidate_segments = 0;
  int candidate_motions = 0;
};

// Where one motion's rows lie in the database's columns (see
// Database::Columns): frames [frame_begin, frame_begin + num_frames) and so
// on. Motions are stored in id order, each one's rows right after the
// previous one's.
struct MotionExtent {
  int64_t frame_begin = 0;
  int32_t num_frames = 0;
  int32_t interval_begin = 0;
  int32_t num_intervals = 0;
  int32_t segment_begin = 0;
  int32_t num_segments = 0;
  float body_size = 0;
};

class Database {
 public:
  // Every motion's arrays, concatenated in motion order (columnar storage).
  // Interval and segment frame numbers are local to their motion.
  struct Columns {
    Span<float> features;          // total frames x dims
    Span<FrameRange> intervals;    // total intervals
    Span<float> interval_means;    // total intervals x dims
    Span<float> interval_samples;  // total intervals x tracks x kArcSamples x 3
    Span<FrameRange> segments;     // total segments
    Span<float> segment_descriptors;  // total segments x dims
  };

  // Columns held in vectors (a database built in memory).
  struct OwnedColumns;

  explicit Database(const DatabaseOptions& options);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;
  Database(Database&&) noexcept;
  Database& operator=(Database&&) noexcept;

  // A database over columns that live elsewhere (an index file mapped into
  // memory): nothing is copied; `owner` keeps the storage alive as long as
  // the database (and anything moved out of it) lives. Checks what search
  // relies on: one info per extent, extents that tile the columns in order,
  // column sizes that match the options' dims and tracks, intervals in frame
  // order inside their motion, segments inside their motion. Corruption
  // (naming the motion) otherwise. Floats are not inspected.
  static StatusOr<std::unique_ptr<Database>> FromColumns(
      const DatabaseOptions& options, std::vector<MotionInfo> infos,
      std::vector<MotionExtent> extents, const Columns& columns,
      std::shared_ptr<const void> owner);

  const DatabaseOptions& options() const { return options_; }

  // Copies an analysed motion into the database; returns its id.
  // Invalidates the index. A database over borrowed columns first copies
  // them into storage of its own.
  int Add(MotionInfo info, const MotionView& motion);
  int Add(MotionInfo info, const AnalyzedMotion& motion) {
    return Add(std::move(info), ViewOf(motion));
  }
  // Clusters every segment descriptor into the k-means tree (step 3).
  Status BuildIndex();
  bool has_index() const { return tree_ != nullptr; }

  int num_motions() const { return static_cast<int>(infos_.size()); }
  const MotionInfo& info(int id) const { return infos_[id]; }
  // A view of motion id, valid while the database lives and is not changed.
  MotionView motion(int id) const;
  const MotionExtent& extent(int id) const { return extents_[id]; }
  const Columns& columns() const { return columns_; }
  int64_t total_frames() const;  // feature frames
  int total_segments() const {
    return static_cast<int>(columns_.segments.size());
  }
  int total_intervals() const {
    return static_cast<int>(columns_.intervals.size());
  }
  // Units the tree indexes (segments or intervals, see IndexUnit). Unit ids
  // are global segment (or interval) rows of the columns.
  int total_units() const { return static_cast<int>(unit_owner_.size()); }

  // Ranked hits, best first, at most top_k, one per database motion.
  // REQUIRES: has_index() for kTwoLevel.
  std::vector<Hit> Search(const MotionView& query, const SearchOptions& options,
                          SearchStats* stats) const;
  std::vector<Hit> Search(const AnalyzedMotion& query,
                          const SearchOptions& options,
                          SearchStats* stats) const {
    return Search(ViewOf(query), options, stats);
  }

  // The tree, for the index file. nullptr before BuildIndex().
  const KMeansTree* tree() const { return tree_.get(); }
  // Installs a tree read back from an index file (validated by the caller
  // against total_units()).
  void SetTree(std::unique_ptr<KMeansTree> tree);

  // Feature frame of a motion -> source frame of its file.
  int ToSourceFrame(int motion, double feature_frame) const;

 private:
  std::vector<Hit> SearchExhaustive(const MotionView& query,
                                    const SearchOptions& options,
                                    SearchStats* stats) const;
  std::vector<Hit> SearchTwoLevel(const MotionView& query,
                                  const SearchOptions& options,
                                  SearchStats* stats) const;
  // Copies borrowed columns into owned_ (before the first Add on them).
  void OwnColumns();
  // Points columns_ at owned_.
  void BindOwnedColumns();
  void AddUnits(int id);

  DatabaseOptions options_;
  std::vector<MotionInfo> infos_;
  std::vector<MotionExtent> extents_;
  Columns columns_;
  std::unique_ptr<OwnedColumns> owned_;         // built in memory, or null
  std::shared_ptr<const void> borrowed_owner_;  // mapped storage, or null
  // Global unit id (segment or interval row) -> motion.
  std::vector<int> unit_owner_;
  std::unique_ptr<KMeansTree> tree_;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_DATABASE_H_
