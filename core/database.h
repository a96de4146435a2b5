// core/database.h: the motion database: every analysed motion's arrays in
// columns, and the index tree over their units (paper §5–6, steps 1–3).
//
// Offline, each motion is analysed (core/analysis.h) and added; BuildIndex()
// clusters the units' descriptors (Gaussian segments' mean feature vectors,
// or kinetic intervals') into a multilayer k-means tree (core/kmeans_tree.h).
// Search() ranks the database against a query (steps 4–7): the retrieval
// itself, its options and its scratch live in core/search.h.
//
// Storage: every motion's arrays live in columns (all feature frames of all
// motions in one array, then interval ranges, means, sampled arcs, segments,
// descriptors), owned when built in memory or borrowed from a mapped index
// file (FromColumns); motion(id) is a MotionView into them, and search reads
// only views (docs/design.md, "Storage and the index file").
//
// Thread safety: a built Database is immutable; Search() is const and may be
// called from many threads at once, each with its own SearchScratch.
// Add()/BuildIndex()/SetTree() need exclusive access.

#ifndef KINEMATCH_CORE_DATABASE_H_
#define KINEMATCH_CORE_DATABASE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/analysis.h"
#include "core/search.h"
#include "core/span.h"
#include "core/status.h"

namespace kinematch {

class ConfidenceCalibration;
class KMeansTree;
class SketchBound;

struct MotionInfo {
  std::string name;   // path as given to build
  std::string label;  // optional class label
  double source_fps = 0;
  int source_frames = 0;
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

  // Level 1 reads each candidate region's interval derivatives from the
  // database when it keeps them (MotionView::interval_derivs), instead of
  // transforming the region per match. A database built by Add keeps them
  // from the start; one over borrowed columns (an index file) computes them
  // here, once, for every motion (4 bytes x dims per interval, not stored in
  // the file), and Add then keeps them up. Worth it for a database that
  // answers many queries (a server); a one-shot query transforms fewer
  // intervals in its matches than an index holds. Not thread-safe: call
  // before searching from several threads.
  void ComputeIntervalDerivatives();
  bool has_interval_derivs() const;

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

  // Ranked hits, best first, at most top_k, one per database motion
  // (core/search.h says how). REQUIRES: options.IsValid(); has_index() for
  // kTwoLevel (without it, two-level search finds nothing). `scratch` may be
  // null; reusing one across searches of one thread saves their allocations.
  // `stats` may be null.
  std::vector<Hit> Search(const MotionView& query, const SearchOptions& options,
                          SearchScratch* scratch, SearchStats* stats) const;
  // The same into *hits (cleared first); with a warmed scratch and a *hits
  // of capacity top_k, allocates nothing.
  void Search(const MotionView& query, const SearchOptions& options,
              SearchScratch* scratch, SearchStats* stats,
              std::vector<Hit>* hits) const;
  // The same, keeping or reusing the candidates (SearchCandidates,
  // core/search.h) in *candidates: where it holds those of a two-level
  // search on this database of a bit-identical query (features, intervals,
  // segments, descriptors) under options that collect the same candidates
  // (SearchOptions::SameCandidates), the search matches them without
  // collecting them again (no tree descent, no sketch route); otherwise it
  // collects them as Search does and leaves them in *candidates (an
  // exhaustive search, or one without an index, clears it). The hits are
  // Search's either way. `stats` counts the work done: a reused collection
  // adds no cells (its candidate_segments and candidate_motions are the
  // candidates'). `candidates` may be null (Search).
  void Search(const MotionView& query, const SearchOptions& options,
              SearchScratch* scratch, SearchStats* stats,
              std::vector<Hit>* hits, SearchCandidates* candidates) const;
  // Sizes `scratch`'s per-motion arrays for this database, as the first
  // two-level search with it would: that search then writes no fresh pages
  // (on the 10 M index the first search of a scratch spent ~4.5 ms here in
  // first-touch page faults, docs/design.md "The 10 M live tail"). Changes
  // no search's hits.
  void PrepareScratch(SearchScratch* scratch) const;
  std::vector<Hit> Search(const MotionView& query, const SearchOptions& options,
                          SearchStats* stats) const {
    return Search(query, options, nullptr, stats);
  }
  std::vector<Hit> Search(const AnalyzedMotion& query,
                          const SearchOptions& options,
                          SearchStats* stats) const {
    return Search(ViewOf(query), options, nullptr, stats);
  }

  // The hit exhaustive search (SearchMethod::kExhaustive) gives motion
  // `motion` for `query` under `options` (its distance, score and window;
  // no confidence), whether or not it would be among the top_k: the ground
  // truth against which an approximate hit's score is judged (epsilon-
  // recall, core/recall.h). REQUIRES: options.IsValid(), a motion of at
  // least one frame.
  Hit ExhaustiveHit(const MotionView& query, int motion,
                    const SearchOptions& options) const;

  // What the clip sketch route of Search ranks for `query` under `options`
  // (SearchOptions::sketch_candidates, core/clip_sketch.h): every motion
  // matched as a clip and not excluded, with its sketch distance
  // hub-corrected as hits are (HubScore with the frame radius), in motion
  // order; *query_sketch holds the query's sketch. Empty where the route
  // never runs (no sketches, window matching). Skips motions whose distance
  // is not finite.
  void SketchScores(const MotionView& query, const SearchOptions& options,
                    std::vector<float>* query_sketch,
                    std::vector<std::pair<float, int>>* out) const;

  // The tree, for the index file. nullptr before BuildIndex().
  const KMeansTree* tree() const { return tree_.get(); }
  // Installs a tree read back from an index file. Corruption (and the
  // database keeps its tree) unless the tree indexes exactly total_units()
  // points of the descriptors' dims (FromArrays checked its structure).
  Status SetTree(std::unique_ptr<KMeansTree> tree);
  // Unit g (a row of the segment or interval columns) -> its motion.
  int unit_owner(int g) const { return unit_owner_[g]; }
  // The same by tree row (r of the tree's points(): unit permutation()[r]):
  // its motion and its frame range (the segment's or interval's), copied in
  // the tree's leaf order when the tree is set, so that the units a search
  // finds in a leaf are read as one run rather than scattered by unit id
  // (docs/design.md, "The cold 10 M search"). Empty without a tree.
  Span<int> tree_row_owners() const { return tree_row_owners_; }
  Span<FrameRange> tree_row_ranges() const { return tree_row_ranges_; }

  // The confidence calibration hits are scored with (core/confidence.h), or
  // null: then every hit's confidence is kConfidenceUnknown. Add() drops it
  // (the null distribution changed); build it with CalibrateConfidence().
  const ConfidenceCalibration* calibration() const {
    return calibration_.get();
  }
  void SetCalibration(std::shared_ptr<const ConfidenceCalibration> c) {
    calibration_ = std::move(c);
  }

  // Hub correction (core/hubness.h): per motion, how far its own nearest
  // database neighbours lie, in the two units a search ranks by. A search
  // with SearchOptions::hub_weight > 0 ranks a hit by its distance minus
  // hub_weight x the motion's radius (Hit::score). Empty (no correction)
  // until set; Add() drops them (the neighbourhoods changed).
  bool has_neighbour_radii() const { return !neighbour_radii_.empty(); }
  // Motion id's radius in frame-DTW units (exhaustive search, the re-ranked
  // head) and in level-2 units (two-level matching). REQUIRES:
  // has_neighbour_radii().
  float frame_radius(int id) const { return neighbour_radii_[2 * id]; }
  float level2_radius(int id) const { return neighbour_radii_[2 * id + 1]; }
  // Both, motion by motion: num_motions() x 2 floats (frame, level 2).
  const std::vector<float>& neighbour_radii() const { return neighbour_radii_; }
  // Installs radii (ComputeNeighbourRadii, an index file): num_motions() x 2
  // finite floats >= 0, or an empty vector (no correction); else
  // InvalidArgument and the database keeps what it had.
  Status SetNeighbourRadii(std::vector<float> radii);

  // Feature frame of a motion -> source frame of its file.
  int ToSourceFrame(int motion, double feature_frame) const;

  // Motion id's clip sketch (core/clip_sketch.h: kSketchFrames x dims
  // floats), or null when the database has none (an index written before
  // sketches). BuildIndex() computes them; an index file stores them.
  const float* sketch(int id) const {
    return sketches_.empty()
               ? nullptr
               : sketches_.data() + static_cast<size_t>(id) * sketch_floats();
  }
  int sketch_floats() const;  // per motion
  // Every motion's sketch, in motion order (empty: none).
  Span<float> sketches() const { return sketches_; }
  // Every motion's sketch from its features (BuildIndex calls it).
  void ComputeSketches();
  // Installs sketches that live elsewhere (an index file mapped into
  // memory; `owner` keeps them alive): num_motions() x sketch_floats()
  // floats, else Corruption and the database keeps none. build_bound: also
  // build their SketchBound (below); false leaves none.
  Status SetSketches(Span<float> sketches, std::shared_ptr<const void> owner,
                     bool build_bound = true);
  // The sketches' lower bound (core/sketch_bound.h), built with them by
  // ComputeSketches and SetSketches; null when there are none (or
  // SetSketches was told not to build it). The sketch route's scan computes
  // full distances only past it; without it every clip's sketch is scored,
  // which sends the same candidates when the search sets no read budget
  // (SearchOptions::sketch_read_max 0: the budget binds only in the bound's
  // ring scan).
  const SketchBound* sketch_bound() const { return sketch_bound_.get(); }

 private:
  // Copies borrowed columns into owned_ (before the first Add on them).
  void OwnColumns();
  // Points columns_ at owned_.
  void BindOwnedColumns();
  void AddUnits(int id);
  // sketch_bound_ from sketches_ (ComputeSketches, SetSketches).
  void BuildSketchBound();
  // Appends motion id's interval_derivs_ rows (DerivativeTransform of its
  // interval means) when they are kept for every motion before it.
  void AddDerivs(int id);

  DatabaseOptions options_;
  std::vector<MotionInfo> infos_;
  std::vector<MotionExtent> extents_;
  Columns columns_;
  std::unique_ptr<OwnedColumns> owned_;         // built in memory, or null
  std::shared_ptr<const void> borrowed_owner_;  // mapped storage, or null
  // Global unit id (segment or interval row) -> motion.
  std::vector<int> unit_owner_;
  std::unique_ptr<KMeansTree> tree_;
  // tree_row_owners() and tree_row_ranges(), set with tree_ (SetTreeRows).
  std::vector<int> tree_row_owners_;
  std::vector<FrameRange> tree_row_ranges_;
  void SetTreeRows();
  std::shared_ptr<const ConfidenceCalibration> calibration_;
  // num_motions x 2 (frame, level-2 radius), or empty.
  std::vector<float> neighbour_radii_;
  // num_motions x sketch_floats(), or empty: owned_sketches_ or borrowed.
  Span<float> sketches_;
  std::vector<float> owned_sketches_;
  std::shared_ptr<const void> sketch_owner_;
  std::shared_ptr<const SketchBound> sketch_bound_;  // or null
  // Total intervals x dims when kept (has_interval_derivs()): each motion's
  // DerivativeTransform of its interval means.
  std::vector<float> interval_derivs_;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_DATABASE_H_
