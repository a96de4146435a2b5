// core/search.h: retrieval over a Database (paper §5–6, steps 4–7).
//
// Two-level search (the default): each of the query's units (Gaussian
// segments, or kinetic intervals) descends the index tree to its nearest
// max_leaves leaves; the database units found there vote for their motions
// and name a candidate region of each (widened by the query's length); the
// best-voted max_candidates motions are ranked by two-level matching
// (core/two_level_matcher.h) of the query's kinetic intervals against their
// region's; the best refine_top are re-ranked by the frame corridor of their
// level-1 path. The exhaustive baseline instead runs subsequence DTW over
// every frame of every database motion.
//
// A Hit names a database motion and the matched window in that motion's own
// source frames (the frame numbers of the file as built), end exclusive.
//
// Every hit carries a confidence in [0, 1] from the database's calibration
// (core/confidence.h); SearchOptions::min_confidence drops those below it.
//
// Options: one set of defaults. SearchOptions holds the matcher's
// TwoLevelOptions (`match`), whose defaults are the ones measured best for
// retrieval (docs/design.md); SearchOptions::Live() is the cheaper preset the
// live service uses. The entry point is Database::Search (core/database.h).
//
// Thread safety: SearchOptions and Hit are values; a SearchScratch belongs
// to one thread at a time.

#ifndef KINEMATCH_CORE_SEARCH_H_
#define KINEMATCH_CORE_SEARCH_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/ddtw.h"
#include "core/enum_names.h"
#include "core/kmeans_tree.h"
#include "core/match_lanes.h"
#include "core/two_level_matcher.h"

namespace kinematch {

enum class SearchMethod { kTwoLevel, kExhaustive };
template <>
struct EnumNames<SearchMethod> : EnumNamesBase<SearchMethod> {
  static constexpr const char* kNames[] = {"two-level", "exhaustive"};
  static constexpr SearchMethod kLast = SearchMethod::kExhaustive;
  static constexpr const char* kUnknown = "two-level";  // the default's
};

// How a query is laid against a database motion (docs/design.md, "Clips and
// recordings"):
//   - kWindow: subsequence matching, the query against the best window of
//     the motion (a long recording, or the live stream's window);
//   - kClip: the query against the whole motion, both ends aligned, so a
//     part of a clip that the query does not cover costs its frames (held
//     or skipped steps pay the step penalty and their cells);
//   - kAuto: kClip for a database motion no longer than clip_max_ratio x
//     the query, kWindow for longer ones; decided per motion;
//   - kPrefix: the query against the best prefix of every motion, the
//     starts aligned and the motion's end free (a motion under way, whose
//     start is known, against the start of each whole take; the live
//     anchored window, docs/design.md); only the motion's first
//     clip_max_ratio x the query's frames are read. Two-level only.
enum class MatchMode { kWindow, kClip, kAuto, kPrefix };
template <>
struct EnumNames<MatchMode> : EnumNamesBase<MatchMode> {
  static constexpr const char* kNames[] = {"window", "clip", "auto", "prefix"};
  static constexpr MatchMode kLast = MatchMode::kPrefix;
  static constexpr const char* kUnknown = "auto";  // the default's
};

// The names' old functions, for python/kinematch_module.cc; other code
// calls ParseEnum and EnumName (core/enum_names.h).
inline bool ParseSearchMethod(const std::string& name, SearchMethod* out) {
  return ParseEnum(name, out);
}
inline bool ParseMatchMode(const std::string& name, MatchMode* out) {
  return ParseEnum(name, out);
}

struct SearchOptions {
  SearchMethod method = SearchMethod::kTwoLevel;
  int top_k = 10;
  // Tree leaves visited per query unit (two-level only).
  int max_leaves = 16;
  // Experiments that lost (docs/design.md, "Index"; only `bench
  // build|query|features` has their flags, SearchFlags::
  // RegisterExperiments):
  //   - adaptive leaves: with leaf_ratio > 0, at least min_leaves, then
  //     further leaves while the next branch's centroid is within
  //     leaf_ratio x the first leaf's distance (LeafBudget,
  //     core/kmeans_tree.h), up to max_leaves;
  //   - probe_intervals: also probe the segment tree with each query
  //     kinetic interval's mean (segment index only).
  int min_leaves = 4;
  float leaf_ratio = 0;
  bool probe_intervals = false;
  // Candidate motions matched (two-level only), the best by unit votes; 0 =
  // all that the tree found.
  int max_candidates = 0;
  // Also match the sketch_candidates motions matched as clips (MatchesAsClip)
  // whose clip sketch (core/clip_sketch.h) is closest to the query's (by
  // HubScore with the motion's frame radius when hub_weight > 0), found
  // by the tree or not; 0 = none (and none where the database has no
  // sketches, or every motion is matched as a window).
  int sketch_candidates = 64;
  // ... or, where more, ceil(sketch_share x the clips sketched): a larger
  // library of clips sends proportionally more of its closest by sketch
  // (docs/design.md, "Clip sketches"). 0 = exactly sketch_candidates;
  // sketch_candidates 0 turns the route off whatever the share.
  float sketch_share = 0.05f;
  // ... but never more than sketch_max (0 = no cap): the route's share stops
  // growing with the library past sketch_max / sketch_share clips (8,000 at
  // the defaults: the 1.27 M-frame benchmark library has 8,400 motions), so
  // the clips it sends to matching stay bounded at 10 M frames
  // (docs/design.md, "Scale"). At least sketch_candidates whatever the cap.
  int sketch_max = 400;
  // A read budget for the route's ring scan (IVF's nprobe, by clips rather
  // than cells; docs/design.md "Rings around k-means cells"): 0 (the
  // default) = exact; n > 0 = the scan stops, mid-cell, once n clips of the
  // cells have been read (a clip is read when its projection levels are,
  // ExceedsAt, whether or not it is then scored in full), so the route's
  // keep best are the keep best of the clips read: the nearest cells' rings
  // first, then by their lower bound. It changes the candidates only where
  // more than n clips would be read, so never on a library of at most n
  // clips. The dirty motions (non-finite sketches) are scored in full, not
  // counted; the route's count of clips (ShortClipRatio, the share) is every
  // clip, as without a budget. Only the ring route (no exclusions, no hubs,
  // a finite query) takes it; the other scans stay exact. The live clip
  // search sets it (LiveWindowOptions::clip_sketch_reads).
  int sketch_read_max = 0;
  // How the route ranks clips: false (the default), by the rows laid
  // linearly (SketchDistance); true, by whole-clip DTW over the sketch rows
  // (SketchDtwDistance, core/clip_sketch.h), with the step costs of
  // exhaustive search's clip DTW, so that a clip much shorter or longer
  // than the query is charged as that DTW charges it (its free warping, the
  // |query - clip| held frames, max(query, clip) cells). 8x the route's
  // cells; measured at 10 M frames in docs/results-archive.md ("10 M frames,
  // the sketch DTW"), and why it is not the default in docs/design.md ("Clip
  // sketches").
  bool sketch_dtw = false;
  // Candidate clips of at most short_clip_ratio x the query's feature
  // frames skip level 2 and are scored by exhaustive search's own clip DTW
  // (every frame, both ends aligned), after the re-ranked head and against
  // its top_k-th best score (abandoning as exhaustive search does), and join
  // the head's hits by that score. Level 2 misranks such clips: resampling a
  // few intervals of a clip of 30-70 frames against a query of 400-800
  // ranked exhaustive top hits 300th-3,900th at 10 M frames, while their
  // DTW costs only query x clip cells (docs/design.md, "Short clips"). Only
  // with a re-ranked head (HeadSize > 0 and level 2 not the corridor) and
  // clip matching (never in window or prefix mode: the live preset); 0 =
  // off (SearchOptions::Live(): its clip answer keeps the matching it was
  // timed with). A short clip that scores worse than every re-ranked hit ranks
  // after the rest (whose level-2 scores it does not compare with).
  float short_clip_ratio = 0.1f;
  // ... at most short_clip_max of them (0 = all), those closest by
  // ShortClipEstimate (core/clip_sketch.h; in candidate order where the
  // database has no sketches): a query with nothing close brings hundreds
  // of short clips within a few per cent of each other, whose DTW barely
  // abandons (845 of them, 37 M cells, for an 800-frame dance at 10 M).
  // 40 with short_route_share 0.0125 (round 3, docs/design.md "Short
  // clips"): 10 M ε1 0.905 -> 0.950 once the yaw-rate cap had moved the
  // near-ties; 24 and 0.0075 before.
  int short_clip_max = 40;
  // ... and short_route more short clips join those candidates: the closest
  // by the sketch route's distance past what the route sends to matching
  // (they skip level 2, so each costs only its ShortClipEstimate). 0 = none.
  int short_route = 0;
  // Both grow with the library, as the sketch route's share does, keyed on
  // `clips`, the motions the route sketched for this query (matched as
  // clips; 0 where the route does not run): the route at least
  // ceil(short_route_share x clips) (ShortRoute), and the ratio
  // short_clip_ratio x sqrt(clips / short_scale_clips) where that is more,
  // at most twice short_clip_ratio (ShortClipRatio). At the defaults 1.27 M
  // frames (~8,400 clips) keep ratio 0.1 with a route of ~105, 10 M frames
  // (~68,700 clips) get ratio 0.2 and a route of ~859 (docs/design.md,
  // "Short clips"). short_route_share 0 = exactly short_route;
  // short_scale_clips 0 = exactly short_clip_ratio.
  float short_route_share = 0.0125f;
  int short_scale_clips = 10000;
  // How candidates are matched (two-level) and what a DTW step costs:
  //   - eq. 9: Sim' = w_d * Sim + w_i * sum over matched intervals of
  //     speed_ratio * weighted arc distance, per-track weights omega in
  //     joint_weights (empty: all 1);
  //   - interval_warp_penalty: a non-diagonal level-1 step, in squared
  //     feature units;
  //   - frame_warp_penalty: a non-diagonal frame step, both in the corridor
  //     re-rank and in exhaustive search (subsequence search has no band:
  //     the penalty keeps a query from folding onto a few frames);
  //   - value_weight: the level-1 value term;
  //   - level2: what level 2 refines with (the paper's arcs by default);
  //   - corridor_margin / corridor_intervals: the re-rank's corridor.
  TwoLevelOptions match;
  // The best refine_top candidates of level 2 are re-ranked by the frame
  // corridor (Level2::kCorridor) and stay ahead of the rest; 0 = none.
  int refine_top = 6;
  // The head grows past refine_top with the candidate pool: it re-ranks
  // ceil(refine_share x the candidate motions) hits, at least refine_top
  // and at most refine_max (HeadSize). A large library brings many
  // candidates and, among level 2's best, more near-ties that level 2 ranks
  // wrongly; a small one keeps refine_top (docs/design.md, "The head grows
  // with the candidate pool").
  // The size depends on the candidates alone, not on top_k, so the first
  // hits of a deep search equal those of a shallow one. refine_share 0 (or
  // refine_top 0) fixes the head at refine_top.
  int refine_max = 25;
  float refine_share = 0.05f;
  // Weight of the level-1 score in the re-ranked head's distance (w_d of the
  // head); 0 ranks the head by the corridor DTW alone, which then estimates
  // the exhaustive distance (for recall against exhaustive search). An
  // experiment's knob too (bench only, see above).
  float refine_w_d = 0.0f;
  // false: rank candidates by frame-level subsequence DTW over their
  // regions instead of two-level matching (the paper's M_GS, Gaussian
  // segments only; for the Table 2 comparison).
  bool match_intervals = true;
  // Database motion ids to skip, ascending, no repeats (leave-one-out
  // queries: the query's own file and its variants, which the caller names;
  // MotionsOfFile in core/variants.h finds them by name).
  std::vector<int> exclude_motions;
  // Skip database motions whose label equals this, when not empty (the
  // confidence calibration's unrelated motions; leave-one-class-out).
  std::string exclude_label;
  // Hits whose confidence (Hit::confidence) is below this are dropped, so
  // fewer than top_k, or none, may come back; 0 keeps every hit (also those
  // of an uncalibrated index). In [0, 1]; kDefaultMinConfidence
  // (core/confidence.h) is the "nothing close" threshold.
  float min_confidence = 0;
  // Clip or window matching (both methods), and auto's length threshold.
  MatchMode match_mode = MatchMode::kAuto;
  float clip_max_ratio = 3.0f;
  // Hub correction (core/hubness.h, docs/design.md "Hubs"): a hit ranks by
  // Hit::score = HubScore(distance, hub_weight x the database motion's
  // neighbourhood radius) (Database::frame_radius for frame-level
  // distances, level2_radius for level-2 ones): its distance less the
  // radius, at most half of it, so a motion that lies close to many others
  // (a dense class of near-identical takes, a hub) must come closer to win.
  // Both methods; 0, or a database without radii (an index written before
  // them), ranks by the distance.
  float hub_weight = 1.0f;
  // Threads that match one query's candidates (two-level): the calling
  // thread and up to match_threads - 1 helpers of the scratch's MatchLanes
  // (SearchScratch::match_lanes, started by the first such search unless
  // the caller lent threads before), which every matching stage (the
  // two-level pass, the re-ranked head, the short clips) forks to and joins
  // before it ends. Each takes the next candidate of the stage's order and
  // abandons against the best bound any of them has reached, so the hits
  // are those of one thread (a match abandons only above a bound no lower
  // than the one thread's), and only the cells counted can differ. For a
  // one-shot search on an idle machine (`kinematch query --threads`); 1
  // where searches already run side by side (serve, eval, bench). In
  // [1, 64].
  int match_threads = 1;

  // How many of level 2's best hits the head re-ranks among `candidates`
  // candidate motions (see refine_share).
  int HeadSize(int candidates) const {
    if (refine_top <= 0 || !(refine_share > 0)) return refine_top;
    const double grown =
        std::ceil(static_cast<double>(refine_share) * std::max(0, candidates));
    return static_cast<int>(std::min<double>(
        std::max(refine_top, refine_max), std::max<double>(refine_top, grown)));
  }

  // The short-clip ratio for a query whose sketch route sketched `clips`
  // motions (see short_scale_clips).
  double ShortClipRatio(size_t clips) const {
    const double r = short_clip_ratio;
    if (short_scale_clips <= 0 ||
        clips <= static_cast<size_t>(short_scale_clips))
      return r;
    return r * std::min(2.0, std::sqrt(static_cast<double>(clips) /
                                       short_scale_clips));
  }
  // The short route for a query whose sketch route sketched `clips` motions
  // (see short_route_share).
  size_t ShortRoute(size_t clips) const {
    const size_t fixed = static_cast<size_t>(std::max(0, short_route));
    if (!(short_route_share > 0)) return fixed;
    return std::max(
        fixed, static_cast<size_t>(
                   std::ceil(static_cast<double>(short_route_share) * clips)));
  }

  // True when a database motion of motion_frames is matched as a whole
  // clip against a query of query_frames (feature frames).
  bool MatchesAsClip(int query_frames, int motion_frames) const {
    return match_mode == MatchMode::kClip ||
           (match_mode == MatchMode::kAuto &&
            motion_frames <= clip_max_ratio * query_frames);
  }

  // The live service's preset (`kinematch serve`, `bench stream`): fewer
  // leaves, the best 16 motions by votes, 3 re-ranked, window matching (a
  // live window is cut anywhere in the performance). Measured with
  // `kinematch eval --max-leaves 8 --max-candidates 16 --refine-top 3`: P@1
  // equal to the defaults on both protocols, P@5 0.967 vs 0.979 on
  // hdm05-xsubject, at a fraction of the cells (docs/results.md).
  static SearchOptions Live();

  // Every field: counts >= their minimum, weights and penalties finite and
  // >= 0, enums in range, exclude_motions ascending ids >= 0, and the
  // matcher's own options.
  bool IsValid(std::string* error) const;

  // True when a two-level search under `other` collects the same candidate
  // motions and regions as one under these options for the same query
  // (steps 5-6, the clip sketch route and the short-clip frames): equal
  // method (two-level), leaves, max_candidates, sketch route (and the frame
  // warp penalty where the route is the sketch DTW, which reads it),
  // short-clip ratio and route, exclusions, match mode, clip_max_ratio and
  // hub_weight. The rest (top_k, the matcher's options, the head,
  // min_confidence) only decide how the candidates are matched
  // (SearchCandidates).
  bool SameCandidates(const SearchOptions& other) const;
};

// Hit::confidence of an index without a confidence calibration.
constexpr float kConfidenceUnknown = -1.0f;

struct Hit {
  int motion = -1;
  int start_frame = 0;  // source frames of the database motion
  int end_frame = 0;    // exclusive
  // The match's cost per query frame: 0 for a motion against itself, never
  // < 0 (under MatchMode::kAuto a window of a long recording includes the
  // charge for its uncovered part).
  float distance = 0;
  // In [0, 1], higher = closer: the share of the index's null distribution
  // (top-hit scores of unrelated motions) lying above `score`
  // (core/confidence.h); kConfidenceUnknown when the index has none.
  float confidence = kConfidenceUnknown;
  // What hits rank by: the distance less the hub correction
  // (SearchOptions::hub_weight, HubScore in core/hubness.h), in [distance /
  // 2, distance]; equal to distance without the correction.
  float score = 0;
};

// Orders hits by score, then motion id (so equal scores rank alike
// everywhere).
inline bool HitBefore(const Hit& a, const Hit& b) {
  return a.score != b.score ? a.score < b.score : a.motion < b.motion;
}

struct SearchStats {
  int64_t cells = 0;      // distance cells (one per pair compared)
  int64_t cell_dims = 0;  // cells x floats compared in each
  int candidate_segments = 0;
  int candidate_motions = 0;
  int refined = 0;  // hits the head re-ranked by the frame corridor
  int short_clips =
      0;  // candidates scored by clip DTW (short_clip_ratio, _max)
};

// The k smallest values offered so far, and the k-th of them as the bound a
// match may abandon against (+inf until k were offered). A max-heap of k
// floats; Reset() keeps its storage.
class BoundedTopK {
 public:
  void Reset(int k) {
    k_ = k;
    heap_.clear();
    if (static_cast<int>(heap_.capacity()) < k) heap_.reserve(k);
  }
  // Keeps `value` if it is among the k smallest so far.
  void Offer(float value) {
    if (static_cast<int>(heap_.size()) < k_) {
      heap_.push_back(value);
      std::push_heap(heap_.begin(), heap_.end());
    } else if (k_ > 0 && value < heap_.front()) {
      std::pop_heap(heap_.begin(), heap_.end());
      heap_.back() = value;
      std::push_heap(heap_.begin(), heap_.end());
    }
  }
  bool full() const { return static_cast<int>(heap_.size()) >= k_; }
  // The k-th smallest offered value: nothing larger can enter.
  float Bound() const;

 private:
  int k_ = 0;
  std::vector<float> heap_;
};

// The candidate motions of one two-level search (steps 5-6 and the clip
// sketch route: which motions, in matching order, and the region of each),
// with what they were collected from, so that a second search of the same
// query that differs only in how candidates are matched (top_k, the frame
// warp penalty, the head: SearchOptions::SameCandidates) matches them
// without collecting them again (Database::Search with candidates; the live
// clip answer's rescore, docs/design.md "The 10 M live tail"). Filled and
// read only by Database::Search; Clear() empties it (keeps its storage).
// The database is recognised by its address and size: a caller that keeps
// one across a database's destruction clears it first.
//
// Thread safety: a value; one thread at a time, as a SearchScratch.
class SearchCandidates {
 public:
  bool valid() const { return valid_; }
  void Clear() { valid_ = false; }
  // The candidates, (-votes, motion) in matching order (sketch-route clips
  // at 0), and each one's region (feature frames, end exclusive).
  const std::vector<std::pair<float, int>>& order() const { return order_; }
  const std::vector<std::pair<int, int>>& regions() const { return regions_; }

 private:
  friend struct SearchCandidatesAccess;  // core/search.cc
  bool valid_ = false;
  const void* db_ = nullptr;
  int db_motions_ = 0;
  SearchOptions options_;
  // The query: its frames, intervals, segments and descriptors, compared
  // exactly (the candidates depend on nothing else of it).
  int num_frames_ = 0, dims_ = 0;
  std::vector<float> features_, interval_means_, segment_descriptors_;
  std::vector<FrameRange> intervals_, segments_;
  std::vector<std::pair<float, int>> order_;
  std::vector<std::pair<int, int>> regions_;
  double short_frames_ = 0;
  int candidate_segments_ = 0;
};

// Everything a search allocates, kept between searches of one thread. The
// per-motion arrays are indexed by motion id and reset through `touched`, so
// a search costs the motions it reaches, not the database's size.
struct SearchScratch {
  // Two-level: per database motion, the candidate region (feature frames)
  // and the vote; `unit_best` the best descriptor distance of the current
  // query unit, with `unit_stamp` telling whether it is set for this unit.
  std::vector<int> region_first, region_last;
  std::vector<float> gain, unit_best;
  std::vector<int> unit_stamp;
  std::vector<int> touched;       // motions with a region, in first-found order
  std::vector<int> unit_touched;  // motions found by the current query unit
  std::vector<int> found;         // tree units of one query unit
  std::vector<int> found_rows;    // their rows in the tree's points
  TreeSearchScratch tree;
  std::vector<std::pair<float, int>> order;  // candidates by vote
  std::vector<float> query_derivs;           // Level1Rows' scratch
  std::vector<float> query_level1;           // Level1Rows of the query
  std::vector<float> query_sketch;
  std::vector<double> spread_sums;  // QuerySpread's (core/confidence.h)
  std::vector<std::pair<float, int>> sketched;  // (sketch distance, motion)
  // The pruned linear route's (core/sketch_bound.h): the query's projected
  // sketch and (box distance, block) of the blocks, nearest first.
  std::vector<float> query_projected;
  std::vector<std::pair<float, int>> sketch_lower;
  std::vector<double> cell_distance;  // the query's to each cell's centre
  std::vector<Hit> hits;
  std::vector<int> short_clips;  // candidates for ScoreShortClips
  // Candidate clips of at most this many feature frames are short for this
  // query: SearchOptions::ShortClipRatio of its sketch route x its span.
  double short_frames = 0;
  std::vector<std::pair<float, int>> short_order;  // (estimate, motion)
  std::vector<float> query_means;  // the query's rows for the estimate
  ClipQueryBoxes query_boxes;      // the query's, for ClipDtwDistance
  // Level-1 paths of the finished two-level matches, for the re-ranked
  // head: paths[0, num_paths) (slots reused between searches), path_of[motion]
  // its slot or -1.
  std::vector<Level1Path> paths;
  std::vector<int> path_of;
  int num_paths = 0;
  BoundedTopK kept;
  TwoLevelScratch two_level;
  // The options of the match in progress: `match` with the candidate's
  // open ends, or the re-ranked head's corridor (copied, storage reused).
  TwoLevelOptions match_options;
  DtwScratch dtw;
  int stamp = 0;
  // SearchOptions::match_threads > 1: the helper threads (started by the
  // first such search, or lent to it before: `kinematch query` lends its
  // index loader), and the lanes past the calling thread's, each with its
  // own scratch (only paths, kept, hits, two_level, match_options, dtw,
  // clip_kept, clip_hits and the lane cells are used).
  std::vector<std::unique_ptr<SearchScratch>> lanes;
  std::unique_ptr<MatchLanes> match_lanes;  // stopped first when destroyed
  // The candidates RankByTwoLevel matches (not set aside as short clips),
  // in order.
  std::vector<int> to_match;
  // ScoreShortClips' lane: the head's top_k and its own clips', its hits.
  BoundedTopK clip_kept;
  std::vector<Hit> clip_hits;
  // The cells a lane counted in the stage that ran last.
  int64_t lane_cells = 0, lane_cell_dims = 0;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_SEARCH_H_
