// core/search.cc: see search.h. Database::Search is defined here.

#include "core/search.h"

#include <algorithm>
#include <atomic>
#include <climits>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <utility>

#include "core/clip_sketch.h"
#include "core/confidence.h"
#include "core/database.h"
#include "core/distance.h"
#include "core/hubness.h"
#include "core/kmeans_tree.h"
#include "core/sketch_bound.h"

namespace kinematch {

SearchOptions SearchOptions::Live() {
  SearchOptions o;
  o.match_mode = MatchMode::kWindow;
  o.top_k = 5;
  o.max_leaves = 8;
  o.max_candidates = 16;
  o.refine_top = 3;
  // A fixed head: each live search costs what it was timed at, whatever the
  // library's size.
  o.refine_share = 0.0f;
  // The live corridor keeps the step cost it was tuned and timed with (the
  // offline 0.1 is for clips performed at other tempi, docs/design.md).
  o.match.frame_warp_penalty = 0.2f;
  // A live window is cut anywhere, not like the whole motions the radii
  // were measured with, and the live path was tuned and timed without the
  // correction: off.
  o.hub_weight = 0.0f;
  // The live clip answer (stream/live_matcher.h) matches clips in kAuto
  // mode with this preset; it keeps the matching it was tuned and timed
  // with: no short-clip stage.
  o.short_clip_ratio = 0.0f;
  return o;
}

bool SearchOptions::IsValid(std::string* error) const {
  if (method != SearchMethod::kTwoLevel &&
      method != SearchMethod::kExhaustive) {
    *error = "method must be two-level or exhaustive";
    return false;
  }
  if (top_k < 1) {
    *error = "top must be >= 1";
    return false;
  }
  if (max_leaves < 1) {
    *error = "max leaves must be >= 1";
    return false;
  }
  if (match_threads < 1 || match_threads > 64) {
    *error = "match threads must be in [1, 64]";
    return false;
  }
  if (!std::isfinite(leaf_ratio) || leaf_ratio < 0) {
    *error = "leaf ratio must be finite and >= 0";
    return false;
  }
  if (leaf_ratio > 0 && (min_leaves < 1 || min_leaves > max_leaves)) {
    *error = "min leaves must be in [1, max leaves]";
    return false;
  }
  if (refine_top < 0 || refine_max < 0 || max_candidates < 0 ||
      sketch_candidates < 0 || sketch_max < 0 || sketch_read_max < 0 ||
      short_clip_max < 0 || short_route < 0 || short_scale_clips < 0) {
    *error =
        "refine_top, refine_max, max_candidates, sketch_candidates, "
        "sketch_max, sketch_read_max, short_clip_max, short_route and "
        "short_scale_clips must be >= 0";
    return false;
  }
  if (!std::isfinite(refine_share) || refine_share < 0) {
    *error = "refine_share must be finite and >= 0";
    return false;
  }
  if (!std::isfinite(sketch_share) || sketch_share < 0) {
    *error = "sketch_share must be finite and >= 0";
    return false;
  }
  if (!std::isfinite(short_clip_ratio) || short_clip_ratio < 0) {
    *error = "short_clip_ratio must be finite and >= 0";
    return false;
  }
  if (!std::isfinite(short_route_share) || short_route_share < 0) {
    *error = "short_route_share must be finite and >= 0";
    return false;
  }
  if (!std::isfinite(refine_w_d) || refine_w_d < 0) {
    *error = "refine_w_d must be finite and >= 0";
    return false;
  }
  if (match_mode != MatchMode::kWindow && match_mode != MatchMode::kClip &&
      match_mode != MatchMode::kAuto && match_mode != MatchMode::kPrefix) {
    *error = "match mode must be window, clip, auto or prefix";
    return false;
  }
  if (match_mode == MatchMode::kPrefix &&
      (method != SearchMethod::kTwoLevel || !match_intervals)) {
    *error = "match mode prefix needs two-level matching of intervals";
    return false;
  }
  if (!std::isfinite(clip_max_ratio) || clip_max_ratio < 0) {
    *error = "clip_max_ratio must be finite and >= 0";
    return false;
  }
  if (!std::isfinite(hub_weight) || hub_weight < 0) {
    *error = "hub weight must be finite and >= 0";
    return false;
  }
  if (!(min_confidence >= 0 && min_confidence <= 1)) {
    *error = "min confidence must be in [0, 1]";
    return false;
  }
  for (size_t i = 0; i < exclude_motions.size(); ++i) {
    if (exclude_motions[i] < 0 ||
        (i > 0 && exclude_motions[i] <= exclude_motions[i - 1])) {
      *error = "excluded motion ids must be >= 0 and ascending";
      return false;
    }
  }
  return match.IsValid(error);
}

bool SearchOptions::SameCandidates(const SearchOptions& b) const {
  const SearchOptions& a = *this;
  return a.method == SearchMethod::kTwoLevel &&
         b.method == SearchMethod::kTwoLevel && a.max_leaves == b.max_leaves &&
         a.min_leaves == b.min_leaves && a.leaf_ratio == b.leaf_ratio &&
         a.probe_intervals == b.probe_intervals &&
         a.max_candidates == b.max_candidates &&
         a.sketch_candidates == b.sketch_candidates &&
         a.sketch_share == b.sketch_share && a.sketch_max == b.sketch_max &&
         a.sketch_read_max == b.sketch_read_max &&
         a.sketch_dtw == b.sketch_dtw &&
         (!a.sketch_dtw ||
          a.match.frame_warp_penalty == b.match.frame_warp_penalty) &&
         a.short_clip_ratio == b.short_clip_ratio &&
         a.short_route == b.short_route &&
         a.short_route_share == b.short_route_share &&
         a.short_scale_clips == b.short_scale_clips &&
         a.exclude_motions == b.exclude_motions &&
         a.exclude_label == b.exclude_label && a.match_mode == b.match_mode &&
         a.clip_max_ratio == b.clip_max_ratio && a.hub_weight == b.hub_weight;
}

float BoundedTopK::Bound() const {
  return full() && k_ > 0 ? heap_.front()
                          : std::numeric_limits<float>::infinity();
}

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

bool Excluded(const Database& db, const SearchOptions& o, int id) {
  if (!o.exclude_label.empty() && db.info(id).label == o.exclude_label) {
    return true;
  }
  return !o.exclude_motions.empty() &&
         std::binary_search(o.exclude_motions.begin(), o.exclude_motions.end(),
                            id);
}

bool BySegments(const Database& db) {
  return db.options().index_unit == DatabaseOptions::IndexUnit::kSegments;
}

// A hit and its score (core/hubness.h).
Hit Scored(int id, int start, int end, float distance, float hub) {
  Hit h{id, start, end, distance};
  h.score = HubScore(distance, hub);
  return h;
}

// hub_weight x motion id's radius in frame-DTW units (or level-2 units), 0
// without the correction.
float FrameHub(const Database& db, const SearchOptions& o, int id) {
  return o.hub_weight > 0 && db.has_neighbour_radii()
             ? o.hub_weight * db.frame_radius(id)
             : 0.0f;
}
float Level2Hub(const Database& db, const SearchOptions& o, int id) {
  return o.hub_weight > 0 && db.has_neighbour_radii()
             ? o.hub_weight * db.level2_radius(id)
             : 0.0f;
}

// Sorts by HitBefore and keeps the first k.
void KeepTop(std::vector<Hit>* hits, int k) {
  std::sort(hits->begin(), hits->end(), HitBefore);
  if (static_cast<int>(hits->size()) > k) hits->resize(k);
}

// Sizes the per-motion arrays for this database (once per database size).
void Prepare(const Database& db, SearchScratch* s) {
  const size_t n = db.num_motions();
  if (s->region_first.size() != n) {
    s->region_first.assign(n, INT_MAX);
    s->region_last.assign(n, INT_MIN);
    s->gain.assign(n, 0.0f);
    s->unit_best.assign(n, 0.0f);
    s->unit_stamp.assign(n, 0);
    s->path_of.assign(n, -1);
    s->touched.clear();
    s->stamp = 0;
  }
}

// Clears what the last search left in the per-motion arrays.
void Release(SearchScratch* s) {
  for (int id : s->touched) {
    s->region_first[id] = INT_MAX;
    s->region_last[id] = INT_MIN;
    s->gain[id] = 0.0f;
    s->path_of[id] = -1;
  }
  s->touched.clear();
  s->num_paths = 0;
}

// Steps 5–6: every query unit descends the tree to max_leaves leaves; each
// database unit found there widens its motion's candidate region (by the
// query's length on both sides: the query unit sits somewhere in the query)
// and votes. A motion gains (worst - its best) descriptor distance for every
// query unit that found one of its units, so motions that resemble more of
// the query, more closely, rank first. Leaves s->touched = the candidates.
void CollectCandidates(const Database& db, const MotionView& query,
                       const SearchOptions& o, SearchScratch* s,
                       SearchStats* stats) {
  const bool segments = BySegments(db);
  const int d = query.dims;
  const int qlen = query.num_frames;
  const int qunits = segments ? query.num_segments() : query.num_intervals();
  // Probes: the query's own units, then (probe_intervals, segment index)
  // its kinetic intervals' means in the same descriptor space.
  const int probes =
      qunits + (segments && o.probe_intervals ? query.num_intervals() : 0);
  // Each found unit's motion and frame range, by tree row: the copies in
  // the leaves' order (Database::tree_row_owners, tree_row_ranges), read in
  // runs as the descriptors below are.
  const int* row_owner = db.tree_row_owners().data();
  const FrameRange* row_range = db.tree_row_ranges().data();
  // A found unit's descriptor is read from the tree's own copy (its points,
  // permuted so that each leaf's are one run, the order Search returns them
  // in): the same floats as the unit's row of the descriptor column, read
  // in runs instead of one scattered row per unit, and checked finite when
  // the tree is loaded (KMeansTree::FromArrays), so a one-shot query does
  // not touch the column at all (docs/design.md, Start fast).
  const KMeansTree& tree = *db.tree();
  const Span<KMeansTreeNode> nodes = tree.nodes();
  const float* tree_points = tree.points().data();
  LeafBudget budget;
  budget.max_leaves = o.max_leaves;
  budget.min_leaves = o.leaf_ratio > 0 ? o.min_leaves : o.max_leaves;
  budget.ratio = o.leaf_ratio;
  for (int p = 0; p < probes; ++p) {
    s->found.clear();
    const bool own = p < qunits;
    const int u = own ? p : p - qunits;
    const float* qd = segments && own ? query.segment_descriptors.data() + u * d
                                      : query.interval_means.data() + u * d;
    const FrameRange qr =
        segments && own ? query.segments[u] : query.intervals[u];
    tree.Search(qd, budget, &s->found, nullptr, &s->tree);
    stats->candidate_segments += static_cast<int>(s->found.size());
    // s->found[k]'s tree row: the leaves' runs, in order.
    s->found_rows.clear();
    for (int leaf : s->tree.leaves) {
      for (int r = nodes[leaf].point_begin; r < nodes[leaf].point_end; ++r) {
        s->found_rows.push_back(r);
      }
    }
    if (++s->stamp == INT_MAX) {  // wrapped: no stale stamp may match
      std::fill(s->unit_stamp.begin(), s->unit_stamp.end(), 0);
      s->stamp = 1;
    }
    s->unit_touched.clear();
    float worst = 0;
    for (size_t k = 0; k < s->found.size(); ++k) {
      const int row = s->found_rows[k];
      const int id = row_owner[row];
      if (Excluded(db, o, id)) continue;
      const float dist =
          SquaredL2(qd, tree_points + static_cast<size_t>(row) * d, d);
      worst = std::max(worst, dist);
      if (s->unit_stamp[id] != s->stamp) {
        s->unit_stamp[id] = s->stamp;
        s->unit_best[id] = dist;
        s->unit_touched.push_back(id);
      } else {
        s->unit_best[id] = std::min(s->unit_best[id], dist);
      }
      const FrameRange r = row_range[row];
      if (s->region_first[id] == INT_MAX) s->touched.push_back(id);
      s->region_first[id] = std::min(s->region_first[id], r.start - qr.end);
      s->region_last[id] =
          std::max(s->region_last[id], r.end + (qlen - qr.start));
    }
    for (int id : s->unit_touched) s->gain[id] += worst - s->unit_best[id];
  }
}

// s->order = the candidates, best-voted first, at most max_candidates.
void OrderByVotes(const SearchOptions& o, SearchScratch* s) {
  s->order.clear();
  for (int id : s->touched) s->order.emplace_back(-s->gain[id], id);
  if (o.max_candidates > 0 &&
      static_cast<int>(s->order.size()) > o.max_candidates) {
    std::nth_element(s->order.begin(), s->order.begin() + o.max_candidates,
                     s->order.end());
    s->order.resize(o.max_candidates);
  }
  std::sort(s->order.begin(), s->order.end());
}

// Whether AddSketchCandidates's short route may read the route's scores past
// the keep best (SearchOptions::ShortRoute, ShortClipRatio): then every
// clip's score is needed, not only the keep best.
bool ShortRouteReadsPastKeep(const SearchOptions& o) {
  return o.short_clip_ratio > 0 &&
         (o.short_route > 0 || o.short_route_share > 0);
}

// ScoreSketches's linear route with the sketches' lower bound: the same keep
// best clips (and the same count of clips), with only those whose bound can
// still beat the keep-th best score so far fully scored (docs/design.md,
// "The 10 M live tail"). Without exclusions and hubs (the live preset)
// the clips are read by cell, each cell only in the query's ring around
// its centre (docs/design.md, "Rings around k-means cells"; below).
// Otherwise they are visited in two passes: every
// kSketchStride-th (ids 0, S, 2S, ...), whose keep best, spread over the
// whole library, bring the keep-th best down before most bounds are read,
// then the others block by block (SketchBound's blocks of 32 positions in
// cell order), nearest box first (the (box distance, block) pairs in
// s->sketch_lower). A clip is skipped where its projected distance passes
// SketchBound::RawThreshold of HubDistanceBound(the keep-th best score so
// far, its hub): its score is above that keep-th best, which only falls, so
// it is none of the keep best by (score, motion); without exclusions and
// hubs, the rest of the blocks are skipped at the first whose box passes it.
// A skipped clip has finite projections, so finite sketches and a score
// that is not NaN: it counts in *clips as the full scan counts it. *out
// holds the scored clips, in visiting order; *cells counts their
// kSketchFrames each (the bounds, kSketchFrames x rank floats each, are not
// counted).
constexpr int kSketchStride = 64;

// ScoreSketchesPruned without exclusions and hubs, for a finite query
// (query_max, s->query_projected and s->kept set up): the ring route
// (SketchBound's cells). Every clean clip that matches as a clip is
// counted up front (a finite sketch against a finite query scores >= 0,
// as the full scan counts it); the dirty ones are scored in full. Then
// the cells, the 4 nearest centres first, then by the lower bound of
// their motions' distance (centre distance less radius), each read only
// in its ring: the positions whose centre distance is within the keep-th
// best's NormRadius of the query's (RingBand). A cell whose every motion
// RingSkips, or a clip outside the band, is provably farther than the
// keep-th best so far, which only falls. With a read budget
// (sketch_read_max > 0) the cells' scan stops, mid-cell, before the
// clip past it: a clip is read once it reaches ExceedsAt, so the keep
// best are those of the clips read (the dirty ones always scored).
void ScoreSketchesInRings(const Database& db, const MotionView& query,
                          const SearchOptions& o, const SketchBound& bound,
                          const float* query_sketch, float query_max,
                          SearchScratch* s,
                          std::vector<std::pair<float, int>>* out,
                          int64_t* cells, size_t* clips) {
  const int d = query.dims;
  const int n = db.num_motions();
  const float* qp = s->query_projected.data();
  const double kNone = std::numeric_limits<double>::infinity();
  auto threshold_for = [&] {
    return s->kept.full()
               ? bound.RawThreshold(HubDistanceBound(s->kept.Bound(), 0.0f),
                                    query_max)
               : kNone;
  };
  double threshold = kNone;
  const int qf = query.num_frames;
  *clips += bound.CountCleanFrames(
      [&](int frames) { return o.MatchesAsClip(qf, frames); });
  for (int pos = bound.clean_end(); pos < n; ++pos) {
    const int id = bound.motion_at(pos);
    const int frames = bound.frames_at(pos);
    if (frames == 0 || !o.MatchesAsClip(qf, frames)) continue;
    const float dist = SketchDistance(query_sketch, db.sketch(id), d);
    *cells += kSketchFrames;
    if (!(dist >= 0)) continue;
    ++*clips;
    s->kept.Offer(dist);
    out->emplace_back(dist, id);
  }
  threshold = threshold_for();
  const int num_cells = bound.num_cells();
  std::vector<double>& centre = s->cell_distance;
  centre.resize(num_cells);
  std::vector<std::pair<float, int>>& order = s->sketch_lower;
  order.clear();
  for (int c = 0; c < num_cells; ++c) {
    centre[c] = bound.CentreDistance(query_sketch, c);
    order.emplace_back(static_cast<float>(centre[c]), c);
  }
  constexpr int kSeedCells = 4;
  const int seeds = std::min(kSeedCells, num_cells);
  std::partial_sort(order.begin(), order.begin() + seeds, order.end());
  for (int k = seeds; k < num_cells; ++k) {
    const int c = order[k].second;
    order[k].first = static_cast<float>(centre[c] - bound.cell_radius(c));
  }
  std::sort(order.begin() + seeds, order.end());
  // The read budget (sketch_read_max): clips of the cells read so far.
  const int64_t budget = o.sketch_read_max > 0
                             ? o.sketch_read_max
                             : std::numeric_limits<int64_t>::max();
  int64_t read = 0;
  for (const auto& [key, c] : order) {
    if (read >= budget) break;
    double radius = s->kept.full() ? bound.NormRadius(s->kept.Bound())
                                   : std::numeric_limits<double>::infinity();
    const double q = centre[c];
    if (bound.CellSkips(c, q, radius)) continue;
    auto [first, last] = bound.RingBand(c, q, radius);
    for (int pos = first; pos < last; ++pos) {
      const double x = bound.centre_distance_at(pos);
      if (SketchBound::RingSkips(q, x, radius)) {
        if (x > q) break;  // ascending: so are the rest of the band
        continue;
      }
      const int frames = bound.frames_at(pos);
      if (frames == 0 || !o.MatchesAsClip(qf, frames)) continue;
      if (read >= budget) break;
      ++read;
      if (threshold < kNone && bound.ExceedsAt(qp, pos, threshold)) continue;
      const int id = bound.motion_at(pos);
      // The same floats as db.sketch(id), stored by position (sketch_at).
      const float dist = SketchDistance(query_sketch, bound.sketch_at(pos), d);
      *cells += kSketchFrames;
      s->kept.Offer(dist);
      out->emplace_back(dist, id);
      threshold = threshold_for();
      if (s->kept.full()) radius = bound.NormRadius(s->kept.Bound());
    }
  }
}

void ScoreSketchesPruned(const Database& db, const MotionView& query,
                         const SearchOptions& o, size_t keep,
                         const SketchBound& bound, const float* query_sketch,
                         SearchScratch* s,
                         std::vector<std::pair<float, int>>* out,
                         int64_t* cells, size_t* clips) {
  const int d = query.dims;
  s->kept.Reset(static_cast<int>(keep));
  s->query_projected.resize(bound.projected_floats());
  const float* qp = s->query_projected.data();
  const float query_max =
      bound.Project(query_sketch, s->query_projected.data());
  // Per clip only what varies: without exclusions and hubs (the live
  // preset), the threshold is the keep-th best's, renewed after each offer.
  const bool excluding = !o.exclude_label.empty() || !o.exclude_motions.empty();
  const bool hubs = o.hub_weight > 0 && db.has_neighbour_radii();
  if (!excluding && !hubs && bound.num_cells() > 0 &&
      std::isfinite(query_max)) {
    ScoreSketchesInRings(db, query, o, bound, query_sketch, query_max, s, out,
                         cells, clips);
    return;
  }
  const double kNone = std::numeric_limits<double>::infinity();
  auto threshold_for = [&](float hub) {
    return s->kept.full()
               ? bound.RawThreshold(HubDistanceBound(s->kept.Bound(), hub),
                                    query_max)
               : kNone;
  };
  double threshold = kNone;  // for hub 0
  const int n = db.num_motions();
  auto visit = [&](int id, int pos) {
    const int frames = bound.frames_at(pos);
    if (frames == 0 || !o.MatchesAsClip(query.num_frames, frames)) return;
    if (excluding && Excluded(db, o, id)) return;
    const float hub = hubs ? FrameHub(db, o, id) : 0.0f;
    const double t = hubs ? threshold_for(hub) : threshold;
    if (t < kNone && bound.ExceedsAt(qp, pos, t)) {
      ++*clips;
      return;
    }
    const float dist =
        HubScore(SketchDistance(query_sketch, db.sketch(id), d), hub);
    *cells += kSketchFrames;
    if (!(dist >= 0)) return;
    ++*clips;
    s->kept.Offer(dist);
    if (!hubs) threshold = threshold_for(0.0f);
    out->emplace_back(dist, id);
  };
  for (int id = 0; id < n; id += kSketchStride) {
    visit(id, bound.position(id));
  }
  // The others, block by block (SketchBound::block_begin), nearest box
  // first. Without exclusions and hubs, once a block's box exceeds the
  // threshold (BlockExceeds: Exceeds holds for each of its motions), so do
  // the boxes after it (their distances are no smaller, the threshold only
  // falls): their clips are counted, not read.
  std::vector<std::pair<float, int>>& blocks = s->sketch_lower;
  blocks.clear();
  for (int b = 0; b < bound.num_blocks(); ++b) {
    blocks.emplace_back(bound.BoxDistance(qp, query_max, b), b);
  }
  std::sort(blocks.begin(), blocks.end());
  const bool skipping = !excluding && !hubs;
  for (size_t k = 0; k < blocks.size(); ++k) {
    if (skipping && threshold < kNone &&
        blocks[k].first > bound.BoxThreshold(threshold)) {
      for (; k < blocks.size(); ++k) {
        const int b = blocks[k].second;
        for (int pos = bound.block_first(b); pos < bound.block_last(b); ++pos) {
          const int frames = bound.frames_at(pos);
          if (bound.motion_at(pos) % kSketchStride != 0 && frames != 0 &&
              o.MatchesAsClip(query.num_frames, frames)) {
            ++*clips;
          }
        }
      }
      break;
    }
    const int b = blocks[k].second;
    for (int pos = bound.block_first(b); pos < bound.block_last(b); ++pos) {
      bound.PrefetchAt(pos + 8);
      const int id = bound.motion_at(pos);
      if (id % kSketchStride != 0) visit(id, pos);
    }
  }
}

// The route's score of each motion matched as a clip and not excluded, in
// motion order (with the linear route, keep > 0, a scratch, a sketch bound
// and no short route reading past the keep: only the clips
// ScoreSketchesPruned scored, in its order), into *out
// (Database::SketchScores), and the distance cells computed into *cells, the
// clips scored (those left out included) into *clips. With keep > 0 and the
// sketch DTW, a clip whose score cannot be among the keep best so far is
// abandoned and left out: the keep best are those of scoring every clip.
// `scratch` may be null (no abandoning then).
void ScoreSketches(const Database& db, const MotionView& query,
                   const SearchOptions& o, size_t keep, SearchScratch* scratch,
                   std::vector<float>* query_sketch,
                   std::vector<std::pair<float, int>>* out, int64_t* cells,
                   size_t* clips) {
  out->clear();
  *cells = 0;
  *clips = 0;
  if (db.sketches().empty() || o.match_mode == MatchMode::kWindow ||
      o.match_mode == MatchMode::kPrefix) {
    return;
  }
  const int d = query.dims;
  query_sketch->resize(static_cast<size_t>(kSketchFrames) * d);
  ClipSketch(SeqView{query.features.data(), query.num_frames, d},
             query_sketch->data());
  const bool abandon = o.sketch_dtw && keep > 0 && scratch != nullptr;
  if (abandon) scratch->kept.Reset(static_cast<int>(keep));
  if (!o.sketch_dtw && keep > 0 && scratch != nullptr &&
      db.sketch_bound() != nullptr && db.sketch_bound()->dims() == d &&
      db.sketch_bound()->num() == db.num_motions() &&
      !ShortRouteReadsPastKeep(o)) {
    ScoreSketchesPruned(db, query, o, keep, *db.sketch_bound(),
                        query_sketch->data(), scratch, out, cells, clips);
    return;
  }
  for (int id = 0; id < db.num_motions(); ++id) {
    const int frames = db.extent(id).num_frames;
    if (frames == 0 || !o.MatchesAsClip(query.num_frames, frames)) {
      continue;
    }
    if (Excluded(db, o, id)) continue;
    // Ranked as the search ranks hits: by the score (the hub correction of
    // the motion's frame radius on the sketch's per-frame distance). A
    // non-finite feature (a NaN score) is never a candidate nor counted.
    const float hub = FrameHub(db, o, id);
    float dist;
    if (o.sketch_dtw) {
      const float bound =
          abandon ? HubDistanceBound(scratch->kept.Bound(), hub) : kInf;
      int rows = 0;
      const float raw = SketchDtwDistance(
          query_sketch->data(), query.num_frames, db.sketch(id), frames, d,
          o.match.frame_warp_penalty, bound, &rows);
      *cells += static_cast<int64_t>(rows) * kSketchFrames;
      if (std::isnan(raw)) continue;
      ++*clips;
      if (!std::isfinite(raw)) continue;  // abandoned
      dist = HubScore(raw, hub);
    } else {
      dist =
          HubScore(SketchDistance(query_sketch->data(), db.sketch(id), d), hub);
      if (!(dist >= 0)) continue;
      ++*clips;
      *cells += kSketchFrames;
    }
    if (abandon) scratch->kept.Offer(dist);
    out->emplace_back(dist, id);
  }
}

// The sketch_candidates clips whose sketch is closest to the query's join
// s->order (after the voted ones, those not already there): a clip of the
// query's kind that the votes missed is still matched. "Closest" by the
// hub-corrected sketch distance, as hits are ranked (core/hubness.h). One
// cell per sketch frame of every motion matched as a clip.
void AddSketchCandidates(const Database& db, const MotionView& query,
                         const SearchOptions& o, SearchScratch* s,
                         SearchStats* stats) {
  // The query's span in feature frames, which the short-clip ratio scales.
  const double span =
      query.intervals[query.num_intervals() - 1].end - query.intervals[0].start;
  s->short_frames = o.short_clip_ratio * span;
  if (o.sketch_candidates <= 0) return;
  // At least as many as the route keeps (the share of every motion, not
  // only of the clips): the sketch DTW may abandon past the keep_bound-th
  // best score so far without changing the route's choice.
  size_t keep_bound = static_cast<size_t>(
      std::ceil(static_cast<double>(o.sketch_share) * db.num_motions()));
  if (o.sketch_max > 0) {
    keep_bound = std::min(keep_bound, static_cast<size_t>(o.sketch_max));
  }
  keep_bound = std::max(keep_bound, static_cast<size_t>(o.sketch_candidates));
  int64_t cells = 0;
  size_t clips = 0;
  ScoreSketches(db, query, o, keep_bound, s, &s->query_sketch, &s->sketched,
                &cells, &clips);
  const int d = query.dims;
  stats->cells += cells;
  stats->cell_dims += cells * d;
  if (s->sketched.empty()) return;
  s->short_frames = o.ShortClipRatio(clips) * span;
  // A share of the clips sketched, abandoned ones included.
  size_t share = static_cast<size_t>(
      std::ceil(static_cast<double>(o.sketch_share) * clips));
  if (o.sketch_max > 0)
    share = std::min(share, static_cast<size_t>(o.sketch_max));
  const size_t keep =
      std::min(s->sketched.size(),
               std::max(static_cast<size_t>(o.sketch_candidates), share));
  // The keep closest, sorted: selection then a sort of those alone (linear
  // in the clips, where a partial sort's heap is n log keep; the same pairs
  // in the same order, (distance, id) being a total order).
  if (keep < s->sketched.size()) {
    std::nth_element(s->sketched.begin(), s->sketched.begin() + keep,
                     s->sketched.end());
  }
  std::sort(s->sketched.begin(), s->sketched.begin() + keep);
  // Motions already in order carry this stamp.
  if (++s->stamp == INT_MAX) {
    std::fill(s->unit_stamp.begin(), s->unit_stamp.end(), 0);
    s->stamp = 1;
  }
  for (const auto& [negative_gain, id] : s->order) s->unit_stamp[id] = s->stamp;
  auto add = [&](int id) {
    if (s->unit_stamp[id] == s->stamp) return;
    if (s->region_first[id] == INT_MAX) s->touched.push_back(id);
    s->region_first[id] = 0;  // matched as a clip: the whole motion
    s->region_last[id] = db.extent(id).num_frames;
    s->order.emplace_back(0.0f, id);
  };
  for (size_t k = 0; k < keep; ++k) add(s->sketched[k].second);
  const size_t route = o.ShortRoute(clips);
  if (route == 0 || !(s->short_frames > 0) || keep >= s->sketched.size()) {
    return;
  }
  // SearchOptions::short_route: the closest short clips past the keep.
  const double short_frames = s->short_frames;
  const auto rest =
      std::partition(s->sketched.begin() + keep, s->sketched.end(),
                     [&](const std::pair<float, int>& e) {
                       return db.extent(e.second).num_frames <= short_frames;
                     });
  const size_t shorts = rest - (s->sketched.begin() + keep);
  const size_t take = std::min(shorts, route);
  if (take < shorts) {
    std::nth_element(s->sketched.begin() + keep,
                     s->sketched.begin() + keep + take, rest);
  }
  for (size_t k = keep; k < keep + take; ++k) add(s->sketched[k].second);
}

// M_GS: frame-level subsequence DTW over each candidate region.
void RankRegionsByFrames(const Database& db, const MotionView& query,
                         const SearchOptions& o, SearchScratch* s,
                         SearchStats* stats) {
  DtwOptions dtw;
  dtw.warp_penalty = o.match.frame_warp_penalty;
  DtwStats dstats;
  const int d = query.dims, qlen = query.num_frames;
  const SeqView qv{query.features.data(), qlen, d};
  for (const auto& [negative_gain, id] : s->order) {
    const MotionView m = db.motion(id);
    const int a = std::max(0, s->region_first[id]);
    const int b = std::min(m.num_frames, s->region_last[id]);
    if (a >= b) continue;
    const SubsequenceMatch r = BestSubsequence(
        qv, SeqView{m.feature(a), b - a, d}, dtw, &s->dtw, kInf, &dstats);
    if (!std::isfinite(r.distance)) continue;
    s->hits.push_back(Scored(id, a + r.start, a + r.end, r.distance / qlen,
                             FrameHub(db, o, id)));
  }
  stats->cells += dstats.cells;
  stats->cell_dims += dstats.cells * d;
  KeepTop(&s->hits, o.top_k);
}

// What a window match of a recording adds under MatchMode::kAuto, so that
// its distance compares with clip matches: the least a clip of
// clip_max_ratio x the query pays for the part the query does not cover,
// (ratio - 1) step penalties per query frame (or interval). 0 otherwise.
float WindowCharge(const SearchOptions& o, bool clip, float step_penalty) {
  if (clip || o.match_mode != MatchMode::kAuto) return 0.0f;
  return std::max(0.0f, o.clip_max_ratio - 1.0f) * step_penalty;
}

// The candidate's intervals a match reads: all of them for a clip match,
// else those overlapping its region. *clip: whether it is matched as a clip.
IntervalView CandidateIntervals(const Database& db, const SearchScratch& s,
                                const SearchOptions& o, int query_frames,
                                int id, bool* clip) {
  const MotionView m = db.motion(id);
  int a = 0, b = m.num_intervals();
  *clip = o.MatchesAsClip(query_frames, m.num_frames);
  if (o.match_mode == MatchMode::kPrefix) {
    // From the motion's start, as far as the query could stretch.
    const double reach = std::max(1.0f, o.clip_max_ratio) * query_frames;
    while (b > 1 && m.intervals[b - 1].start - m.intervals[0].start >= reach) {
      --b;
    }
  } else if (!*clip) {
    while (a < b && m.intervals[a].end <= s.region_first[id]) ++a;
    while (b > a && m.intervals[b - 1].start >= s.region_last[id]) --b;
  }
  return IntervalsOf(m, a, b);
}

// The least bound any matching lane has reached (SearchOptions::
// match_threads): a lane abandons against the lesser of its own kept bound
// and this, which is never below the bound of one thread matching them
// all (each lane's k-th best is at least the k-th best of every hit).
class SharedBound {
 public:
  explicit SharedBound(float bound) : bound_(bound) {}
  float Get() const { return bound_.load(std::memory_order_relaxed); }
  void Lower(float bound) {
    float now = bound_.load(std::memory_order_relaxed);
    while (bound < now && !bound_.compare_exchange_weak(
                              now, bound, std::memory_order_relaxed)) {
    }
  }

 private:
  std::atomic<float> bound_;
};

// Runs body(lane, &next) on up to o.match_threads lanes, at most `count`:
// lane 0 is s itself on the calling thread, lane l > 0 s->lanes[l - 1] on a
// helper of s->match_lanes (started here if there are none yet; a search
// uses the helpers serving when it starts). Each lane takes index next++
// until it reaches count. Returns the lanes used.
template <class Body>
int RunLanes(const SearchOptions& o, int count, SearchScratch* s,
             const Body& body) {
  int lanes = std::max(1, std::min(o.match_threads, count));
  if (lanes > 1) {
    if (s->match_lanes == nullptr)
      s->match_lanes = std::make_unique<MatchLanes>();
    s->match_lanes->Start(o.match_threads - 1);
    lanes = std::min(lanes, 1 + s->match_lanes->helpers());
  }
  std::atomic<int> next{0};
  if (lanes == 1) {
    body(s, &next);
    return 1;
  }
  while (static_cast<int>(s->lanes.size()) < lanes - 1) {
    s->lanes.push_back(std::make_unique<SearchScratch>());
  }
  s->match_lanes->Run(
      lanes, [&](int l) { body(l == 0 ? s : s->lanes[l - 1].get(), &next); });
  return lanes;
}

// RankByTwoLevel's matching on one lane: candidates s.to_match[next++],
// each abandoning against the lesser of the keep-th best this lane has kept
// and the shared bound. Its hits, level-1 paths (in its own slots; the slot
// into (*path_of)[motion], which only the lane that matched the motion
// writes) and cells go into the lane.
void MatchCandidates(const Database& db, const IntervalView& q,
                     const SearchOptions& o, int keep, bool keep_paths,
                     const SearchScratch& s, std::vector<int>* path_of,
                     SharedBound* bound, std::atomic<int>* next,
                     SearchScratch* lane) {
  lane->kept.Reset(keep);
  lane->hits.clear();
  lane->num_paths = 0;
  lane->lane_cells = lane->lane_cell_dims = 0;
  TwoLevelOptions& tl = lane->match_options;
  tl = o.match;
  const int qframes = q.intervals[q.count - 1].end - q.intervals[0].start;
  const bool prefix = o.match_mode == MatchMode::kPrefix;
  const int count = static_cast<int>(s.to_match.size());
  for (int k; (k = next->fetch_add(1, std::memory_order_relaxed)) < count;) {
    const int id = s.to_match[k];
    bool clip;
    const IntervalView c = CandidateIntervals(db, s, o, qframes, id, &clip);
    tl.open_begin_end = o.match.open_begin_end && !clip && !prefix;
    tl.open_end = prefix;
    const float charge = WindowCharge(o, clip, o.match.interval_warp_penalty);
    const float hub = Level2Hub(db, o, id);
    // Ranked by HubScore(r.distance + charge, hub): past the bound, it is
    // not kept.
    const float abandon_above =
        HubDistanceBound(std::min(lane->kept.Bound(), bound->Get()), hub) -
        charge;
    if (keep_paths && lane->num_paths == static_cast<int>(lane->paths.size())) {
      lane->paths.emplace_back();
    }
    const TwoLevelResult r =
        MatchTwoLevel(q, c, tl, abandon_above, &lane->two_level,
                      keep_paths ? &lane->paths[lane->num_paths] : nullptr);
    lane->lane_cells += r.cells;
    lane->lane_cell_dims += r.cell_dims;
    if (!std::isfinite(r.distance)) continue;  // abandoned: not among the kept
    if (keep_paths) (*path_of)[id] = lane->num_paths++;
    const Hit h = Scored(id, c.intervals[r.first].start,
                         c.intervals[r.last - 1].end, r.distance + charge, hub);
    lane->kept.Offer(h.score);
    bound->Lower(lane->kept.Bound());
    lane->hits.push_back(h);
  }
}

// Step 7: two-level matching of each candidate region, best-voted first.
// Only the best `keep` distances matter (the re-ranked head and the returned
// hits), so each match may abandon against the keep-th best so far: the
// kept hits are exactly those of matching every candidate to the end, and
// matching the best-voted first makes that bound tight early. Clips of at
// most s->short_frames feature frames are set aside for ScoreShortClips
// first (with a head). The matching runs on SearchOptions::match_threads
// lanes (MatchCandidates); their hits and level-1 paths are gathered into
// s. Leaves the best `keep` hits in s->hits, in feature frames.
void RankByTwoLevel(const Database& db, const IntervalView& q,
                    const SearchOptions& o, int keep, int head,
                    SearchScratch* s, SearchStats* stats) {
  s->short_clips.clear();
  s->to_match.clear();
  // Clips of at most this many feature frames go to ScoreShortClips.
  const double short_frames = head > 0 ? s->short_frames : -1.0;
  const int qframes = q.intervals[q.count - 1].end - q.intervals[0].start;
  for (const auto& [negative_gain, id] : s->order) {
    bool clip;
    const IntervalView c = CandidateIntervals(db, *s, o, qframes, id, &clip);
    if (c.count <= 0) continue;
    if (clip && o.match_mode != MatchMode::kPrefix &&
        db.extent(id).num_frames <= short_frames) {
      s->short_clips.push_back(id);
    } else {
      s->to_match.push_back(id);
    }
  }
  // Each finished match's level-1 path, for RerankHead to reuse (head is 0
  // where level 2 is the corridor already).
  const bool keep_paths = head > 0;
  SharedBound bound(kInf);
  const int lanes = RunLanes(o, static_cast<int>(s->to_match.size()), s,
                             [&](SearchScratch* lane, std::atomic<int>* next) {
                               MatchCandidates(db, q, o, keep, keep_paths, *s,
                                               &s->path_of, &bound, next, lane);
                             });
  // Lane 0 matched into s itself; each other lane's paths move into s's
  // slots after those already there (its motions' path_of shifted by as
  // many), and its hits join s's.
  stats->cells += s->lane_cells;
  stats->cell_dims += s->lane_cell_dims;
  for (int l = 1; l < lanes; ++l) {
    SearchScratch* lane = s->lanes[l - 1].get();
    if (keep_paths) {
      for (const Hit& h : lane->hits) s->path_of[h.motion] += s->num_paths;
      for (int p = 0; p < lane->num_paths; ++p) {
        if (s->num_paths == static_cast<int>(s->paths.size())) {
          s->paths.emplace_back();
        }
        std::swap(s->paths[s->num_paths++], lane->paths[p]);
      }
    }
    s->hits.insert(s->hits.end(), lane->hits.begin(), lane->hits.end());
    stats->cells += lane->lane_cells;
    stats->cell_dims += lane->lane_cell_dims;
  }
  KeepTop(&s->hits, keep);
}

// Re-ranks the first `head` hits (SearchOptions::HeadSize) by the frame
// corridor of their level-1 path, in level-2 order, each abandoning against
// the top_k-th best corridor distance so far (of its lane, or shared,
// whichever is less; RunLanes): an abandoned hit is worse than top_k
// re-ranked ones, so it is never returned (it sorts last with distance +inf
// and is cut). Leaves s->kept holding the re-ranked scores' top_k.
void RerankHead(const Database& db, const IntervalView& q,
                const SearchOptions& o, int head, SearchScratch* s,
                SearchStats* stats) {
  const int r = std::min<int>(head, s->hits.size());
  const int qframes = q.intervals[q.count - 1].end - q.intervals[0].start;
  const bool prefix = o.match_mode == MatchMode::kPrefix;
  SharedBound bound(kInf);
  auto rerank = [&](SearchScratch* lane, std::atomic<int>* next) {
    TwoLevelOptions& fine = lane->match_options;
    fine = o.match;
    fine.level2 = Level2::kCorridor;
    fine.w_d = o.refine_w_d;
    lane->kept.Reset(o.top_k);
    lane->lane_cells = lane->lane_cell_dims = 0;
    for (int k; (k = next->fetch_add(1, std::memory_order_relaxed)) < r;) {
      Hit& h = s->hits[k];  // this lane's alone
      bool clip;
      const IntervalView c =
          CandidateIntervals(db, *s, o, qframes, h.motion, &clip);
      fine.open_begin_end = o.match.open_begin_end && !clip && !prefix;
      fine.open_end = prefix;
      const float charge = WindowCharge(o, clip, o.match.frame_warp_penalty);
      const float hub = FrameHub(db, o, h.motion);
      const float abandon_above =
          HubDistanceBound(std::min(lane->kept.Bound(), bound.Get()), hub) -
          charge;
      // The level-1 path RankByTwoLevel found (same level-1 options), so
      // only the corridor is computed (and counted) here.
      const int p = s->path_of[h.motion];
      const TwoLevelResult rr =
          p >= 0 ? MatchCorridorOnPath(q, c, fine, s->paths[p], abandon_above,
                                       &lane->two_level)
                 : MatchTwoLevel(q, c, fine, abandon_above, &lane->two_level);
      lane->lane_cells += rr.cells;
      lane->lane_cell_dims += rr.cell_dims;
      h.distance = rr.distance + charge;
      h.score = HubScore(h.distance, hub);
      if (!std::isfinite(rr.distance)) continue;
      h.start_frame = rr.first_frame;  // the frame-precise window
      h.end_frame = rr.last_frame;
      lane->kept.Offer(h.score);
      bound.Lower(lane->kept.Bound());
    }
  };
  const int lanes = RunLanes(o, r, s, rerank);
  for (int l = 0; l < lanes; ++l) {
    const SearchScratch* lane = l == 0 ? s : s->lanes[l - 1].get();
    stats->cells += lane->lane_cells;
    stats->cell_dims += lane->lane_cell_dims;
  }
  // The top_k of every lane's re-ranked scores, for ScoreShortClips.
  s->kept.Reset(o.top_k);
  for (int k = 0; k < r; ++k) {
    if (std::isfinite(s->hits[k].score)) s->kept.Offer(s->hits[k].score);
  }
  stats->refined = r;
  std::sort(s->hits.begin(), s->hits.begin() + r, HitBefore);
}

// The query's rows for ShortClipEstimate: 25 frames each for an 800-frame
// query.
constexpr int kShortClipQueryRows = 32;

// The short clips ScoreShortClips scores, into s->short_order: all of
// s->short_clips up to short_clip_max, or, where there are more and the
// index has sketches, the short_clip_max closest by ShortClipEstimate, by
// estimate. Returns the estimate's cells.
int64_t OrderShortClips(const Database& db, const MotionView& query,
                        const SearchOptions& o, SearchScratch* s) {
  const SeqView qv{query.features.data(), query.num_frames, query.dims};
  const int d = query.dims;
  int64_t cells = 0;
  const size_t cap = o.short_clip_max > 0
                         ? static_cast<size_t>(o.short_clip_max)
                         : s->short_clips.size();
  s->short_order.clear();
  if (s->short_clips.size() > cap && !db.sketches().empty()) {
    // The cap's share, closest by ShortClipEstimate first.
    const int rows = std::min(kShortClipQueryRows, query.num_frames);
    s->query_means.resize(static_cast<size_t>(rows) * d);
    PiecewiseMeans(qv, rows, s->query_means.data());
    // One estimate an item, on the matching lanes (RunLanes), each into its
    // own slot: the same values as one thread's, in the clips' order.
    const int count = static_cast<int>(s->short_clips.size());
    s->short_order.resize(count);
    RunLanes(o, count, s, [&](SearchScratch*, std::atomic<int>* next) {
      for (int k;
           (k = next->fetch_add(1, std::memory_order_relaxed)) < count;) {
        const int id = s->short_clips[k];
        s->short_order[k] = {
            ShortClipEstimate(s->query_means.data(), rows, query.num_frames,
                              db.sketch(id), db.extent(id).num_frames, d,
                              o.match.frame_warp_penalty),
            id};
      }
    });
    cells += static_cast<int64_t>(rows) * kSketchFrames *
             static_cast<int64_t>(s->short_clips.size());
    std::nth_element(s->short_order.begin(), s->short_order.begin() + cap,
                     s->short_order.end());
    s->short_order.resize(cap);
    std::sort(s->short_order.begin(), s->short_order.end());
  } else {
    for (size_t k = 0; k < std::min(cap, s->short_clips.size()); ++k) {
      s->short_order.emplace_back(0.0f, s->short_clips[k]);
    }
  }
  return cells;
}

// The short clips RankByTwoLevel set aside (SearchOptions::short_clip_ratio),
// each scored as exhaustive search scores a clip (ExhaustiveMotionHit's
// whole-clip DTW over every frame, here ClipDtwDistance) against the top_k-th
// best of the re-ranked head and the short clips so far (s->kept, as RerankHead
// left it), and merged into the head's first `head` hits by score; the rest of
// s->hits keep level 2's order after them. An abandoned clip is worse than
// top_k hits already there, so it is never returned.
void ScoreShortClips(const Database& db, const MotionView& query,
                     const SearchOptions& o, int head, SearchScratch* s,
                     SearchStats* stats) {
  if (s->short_clips.empty()) return;
  const SeqView qv{query.features.data(), query.num_frames, query.dims};
  int64_t cells = 0;
  const int r = std::min<int>(head, s->hits.size());
  const size_t before = s->hits.size();
  cells += OrderShortClips(db, query, o, s);
  // The query's blocks' boxes, which bound each clip's rows
  // (ClipDtwDistance): built once, read by every lane.
  if (!s->short_order.empty()) BuildClipQueryBoxes(qv, &s->query_boxes);
  // Each lane keeps the head's top_k (s->kept as RerankHead left it, read
  // by every lane, written by none) and its own clips' in clip_kept, its
  // hits in clip_hits; they go after s->hits's, lane by lane.
  SharedBound bound(s->kept.Bound());
  auto score = [&](SearchScratch* lane, std::atomic<int>* next) {
    lane->clip_kept = s->kept;
    lane->clip_hits.clear();
    lane->lane_cells = 0;
    const int count = static_cast<int>(s->short_order.size());
    for (int k; (k = next->fetch_add(1, std::memory_order_relaxed)) < count;) {
      const int id = s->short_order[k].second;
      const MotionView m = db.motion(id);
      const float hub = FrameHub(db, o, id);
      const float raw = ClipDtwDistance(
          qv, SeqView{m.features.data(), m.num_frames, m.dims},
          o.match.frame_warp_penalty,
          HubDistanceBound(std::min(lane->clip_kept.Bound(), bound.Get()),
                           hub) *
              qv.length,
          &lane->dtw, &lane->lane_cells, &s->query_boxes);
      if (!std::isfinite(raw)) continue;
      const Hit h = Scored(id, 0, m.num_frames, raw / qv.length, hub);
      lane->clip_kept.Offer(h.score);
      bound.Lower(lane->clip_kept.Bound());
      lane->clip_hits.push_back(h);
    }
  };
  const int lanes =
      RunLanes(o, static_cast<int>(s->short_order.size()), s, score);
  for (int l = 0; l < lanes; ++l) {
    const SearchScratch* lane = l == 0 ? s : s->lanes[l - 1].get();
    s->hits.insert(s->hits.end(), lane->clip_hits.begin(),
                   lane->clip_hits.end());
    cells += lane->lane_cells;
  }
  stats->short_clips = static_cast<int>(s->short_order.size());
  stats->cells += cells;
  stats->cell_dims += cells * query.dims;
  // hits = head, rest, short -> head and the short clips that score within
  // the head's worst re-ranked score, by score; the rest in level 2's order;
  // then the other short clips by score. A short clip's frame DTW is not
  // comparable with the level-2 scores of the rest, so it ranks above them
  // only where it beats a re-ranked hit (a deep search, eval's top 50, keeps
  // its order below the head as before).
  float head_worst = r > 0 ? -kInf : kInf;
  for (int k = 0; k < r; ++k) {
    if (std::isfinite(s->hits[k].score)) {
      head_worst = std::max(head_worst, s->hits[k].score);
    }
  }
  const auto late = std::stable_partition(
      s->hits.begin() + before, s->hits.end(),
      [head_worst](const Hit& h) { return h.score <= head_worst; });
  std::sort(late, s->hits.end(), HitBefore);
  const size_t early = late - (s->hits.begin() + before);
  std::rotate(s->hits.begin() + r, s->hits.begin() + before, late);
  std::sort(s->hits.begin(), s->hits.begin() + r + early, HitBefore);
}

}  // namespace

// SearchCandidates' fields, for SearchTwoLevel.
struct SearchCandidatesAccess {
  // Bit for bit (FrameRange is two int32_t, no padding).
  template <typename T>
  static bool Equal(const std::vector<T>& v, Span<T> w) {
    return v.size() == w.size() &&
           (v.empty() ||
            std::memcmp(v.data(), w.begin(), v.size() * sizeof(T)) == 0);
  }
  // Whether c holds the candidates of `query` under `o` on db.
  static bool Fits(const SearchCandidates& c, const Database& db,
                   const MotionView& query, const SearchOptions& o) {
    return c.valid_ && c.db_ == &db && c.db_motions_ == db.num_motions() &&
           c.options_.SameCandidates(o) && c.num_frames_ == query.num_frames &&
           c.dims_ == query.dims && Equal(c.features_, query.features) &&
           Equal(c.intervals_, query.intervals) &&
           Equal(c.interval_means_, query.interval_means) &&
           Equal(c.segments_, query.segments) &&
           Equal(c.segment_descriptors_, query.segment_descriptors);
  }
  // c = the candidates in s (after AddSketchCandidates).
  // segments_found: the candidate segments this search's collection added
  // to its stats (SearchStats accumulate over a caller's searches).
  static void Save(const Database& db, const MotionView& query,
                   const SearchOptions& o, const SearchScratch& s,
                   int segments_found, SearchCandidates* c) {
    c->valid_ = true;
    c->db_ = &db;
    c->db_motions_ = db.num_motions();
    c->options_ = o;
    c->num_frames_ = query.num_frames;
    c->dims_ = query.dims;
    c->features_.assign(query.features.begin(), query.features.end());
    c->intervals_.assign(query.intervals.begin(), query.intervals.end());
    c->interval_means_.assign(query.interval_means.begin(),
                              query.interval_means.end());
    c->segments_.assign(query.segments.begin(), query.segments.end());
    c->segment_descriptors_.assign(query.segment_descriptors.begin(),
                                   query.segment_descriptors.end());
    c->order_ = s.order;
    c->regions_.clear();
    for (const auto& [negative_gain, id] : s.order) {
      c->regions_.emplace_back(s.region_first[id], s.region_last[id]);
    }
    c->short_frames_ = s.short_frames;
    c->candidate_segments_ = segments_found;
  }
  // s = c's candidates, as AddSketchCandidates left them for matching.
  static void Restore(const SearchCandidates& c, SearchScratch* s,
                      SearchStats* stats) {
    s->order = c.order_;
    for (size_t k = 0; k < c.order_.size(); ++k) {
      const int id = c.order_[k].second;
      s->touched.push_back(id);
      s->region_first[id] = c.regions_[k].first;
      s->region_last[id] = c.regions_[k].second;
    }
    s->short_frames = c.short_frames_;
    stats->candidate_segments += c.candidate_segments_;
  }
};

namespace {

void SearchTwoLevel(const Database& db, const MotionView& query,
                    const SearchOptions& o, SearchScratch* s,
                    SearchStats* stats, SearchCandidates* candidates) {
  if (db.tree() == nullptr || query.intervals.empty()) {
    if (candidates != nullptr) candidates->Clear();
    return;
  }
  Prepare(db, s);
  if (candidates != nullptr &&
      SearchCandidatesAccess::Fits(*candidates, db, query, o)) {
    SearchCandidatesAccess::Restore(*candidates, s, stats);
  } else {
    const int segments_before = stats->candidate_segments;
    CollectCandidates(db, query, o, s, stats);
    OrderByVotes(o, s);
    AddSketchCandidates(db, query, o, s, stats);
    if (candidates != nullptr) {
      SearchCandidatesAccess::Save(db, query, o, *s,
                                   stats->candidate_segments - segments_before,
                                   candidates);
    }
  }
  stats->candidate_motions = static_cast<int>(s->order.size());
  if (!o.match_intervals) {
    RankRegionsByFrames(db, query, o, s, stats);
  } else {
    // The query's level-1 rows (its interval derivatives among them), once
    // for every candidate.
    IntervalView q = IntervalsOf(query, 0, query.num_intervals());
    Level1Rows(q, o.match.value_weight, &s->query_level1, &s->query_derivs);
    q.level1_rows = s->query_level1.data();
    q.level1_value_weight = o.match.value_weight;
    const int head = o.match.level2 != Level2::kCorridor
                         ? o.HeadSize(static_cast<int>(s->order.size()))
                         : 0;
    RankByTwoLevel(db, q, o, std::max(o.top_k, head), head, s, stats);
    if (head > 0) {
      RerankHead(db, q, o, head, s, stats);
      ScoreShortClips(db, query, o, head, s, stats);
    }
    if (static_cast<int>(s->hits.size()) > o.top_k) s->hits.resize(o.top_k);
  }
  Release(s);
}

// Exhaustive search's hit on motion id (in feature frames): subsequence DTW
// of the query over every frame of the motion, or whole-motion DTW (both
// ends aligned) when it is matched as a clip, normalised by the query
// length; distance +inf when the DP abandons, that is when the hit's score
// would exceed `bound`.
Hit ExhaustiveMotionHit(const Database& db, SeqView q, const SearchOptions& o,
                        int id, float bound, DtwScratch* scratch,
                        DtwStats* dstats) {
  DtwOptions dtw;
  dtw.warp_penalty = o.match.frame_warp_penalty;
  const MotionView m = db.motion(id);
  const SeqView c{m.features.data(), m.num_frames, m.dims};
  SubsequenceMatch match;
  const bool clip = o.MatchesAsClip(q.length, m.num_frames);
  const float charge = WindowCharge(o, clip, dtw.warp_penalty);
  const float hub = FrameHub(db, o, id);
  const float raw_bound = (HubDistanceBound(bound, hub) - charge) * q.length;
  if (clip) {
    match.distance = DtwDistance(q, c, dtw, scratch, raw_bound, dstats);
    match.start = 0;
    match.end = m.num_frames;
  } else {
    match = BestSubsequence(q, c, dtw, scratch, raw_bound, dstats);
  }
  return Scored(id, match.start, match.end, match.distance / q.length + charge,
                hub);
}

// Every motion's ExhaustiveMotionHit; the best window of each motion ranks
// it; each motion's DP abandons against the top_k-th best score so far.
void SearchExhaustive(const Database& db, const MotionView& query,
                      const SearchOptions& o, SearchScratch* s,
                      SearchStats* stats) {
  DtwStats dstats;
  const SeqView q{query.features.data(), query.num_frames, query.dims};
  s->kept.Reset(o.top_k);
  for (int id = 0; id < db.num_motions(); ++id) {
    if (Excluded(db, o, id)) continue;
    if (db.motion(id).num_frames == 0) continue;
    const Hit h =
        ExhaustiveMotionHit(db, q, o, id, s->kept.Bound(), &s->dtw, &dstats);
    if (!std::isfinite(h.distance)) continue;
    s->hits.push_back(h);
    ++stats->candidate_motions;
    s->kept.Offer(h.score);
  }
  stats->cells += dstats.cells;
  stats->cell_dims += dstats.cells * q.dims;
  KeepTop(&s->hits, o.top_k);
}

}  // namespace

void Database::Search(const MotionView& query, const SearchOptions& options,
                      SearchScratch* scratch, SearchStats* stats,
                      std::vector<Hit>* hits) const {
  Search(query, options, scratch, stats, hits, nullptr);
}

void Database::Search(const MotionView& query, const SearchOptions& options,
                      SearchScratch* scratch, SearchStats* stats,
                      std::vector<Hit>* hits,
                      SearchCandidates* candidates) const {
  hits->clear();
  SearchScratch local_scratch;
  if (scratch == nullptr) scratch = &local_scratch;
  SearchStats local_stats;
  if (stats == nullptr) stats = &local_stats;
  if (query.num_frames == 0) {
    if (candidates != nullptr) candidates->Clear();
    return;
  }
  scratch->hits.clear();
  if (options.method == SearchMethod::kExhaustive) {
    if (candidates != nullptr) candidates->Clear();
    SearchExhaustive(*this, query, options, scratch, stats);
  } else {
    SearchTwoLevel(*this, query, options, scratch, stats, candidates);
  }
  // Hits are final here: source frames, a confidence, the threshold.
  const float spread =
      calibration_ != nullptr && calibration_->spread_floor() > 0
          ? QuerySpread(
                SeqView{query.features.data(), query.num_frames, query.dims},
                &scratch->spread_sums)
          : 0.0f;
  for (const Hit& h : scratch->hits) {
    Hit out{h.motion, ToSourceFrame(h.motion, h.start_frame),
            ToSourceFrame(h.motion, h.end_frame), h.distance};
    out.score = h.score;
    out.confidence = calibration_ != nullptr
                         ? calibration_->Confidence(h.score, spread)
                         : kConfidenceUnknown;
    if (options.min_confidence > 0 &&
        !(out.confidence >= options.min_confidence)) {
      continue;
    }
    hits->push_back(out);
  }
}

void Database::SketchScores(const MotionView& query,
                            const SearchOptions& options,
                            std::vector<float>* query_sketch,
                            std::vector<std::pair<float, int>>* out) const {
  int64_t cells = 0;
  size_t clips = 0;
  ScoreSketches(*this, query, options, 0, nullptr, query_sketch, out, &cells,
                &clips);
}

Hit Database::ExhaustiveHit(const MotionView& query, int motion,
                            const SearchOptions& options) const {
  DtwScratch scratch;
  const Hit h = ExhaustiveMotionHit(
      *this, SeqView{query.features.data(), query.num_frames, query.dims},
      options, motion, kInf, &scratch, nullptr);
  Hit out{h.motion, ToSourceFrame(motion, h.start_frame),
          ToSourceFrame(motion, h.end_frame), h.distance};
  out.score = h.score;
  return out;
}

void Database::PrepareScratch(SearchScratch* scratch) const {
  Prepare(*this, scratch);
}

std::vector<Hit> Database::Search(const MotionView& query,
                                  const SearchOptions& options,
                                  SearchScratch* scratch,
                                  SearchStats* stats) const {
  std::vector<Hit> hits;
  Search(query, options, scratch, stats, &hits);
  return hits;
}

}  // namespace kinematch
