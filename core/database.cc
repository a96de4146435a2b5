#include "core/database.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <utility>

#include "core/ddtw.h"
#include "core/gaussian_segmenter.h"
#include "core/kmeans_tree.h"
#include "core/two_level_matcher.h"

namespace kinematch {

bool DatabaseOptions::IsValid(std::string* error) const {
  if (!normalize.IsValid(error)) return false;
  if (!ki.IsValid(error)) return false;
  if (!(segment_range > 0) || !std::isfinite(segment_range)) {
    *error = "segment range must be > 0";
    return false;
  }
  if (!(interval_max_seconds >= 0) || !std::isfinite(interval_max_seconds)) {
    *error = "interval maximum length must be >= 0 seconds";
    return false;
  }
  if (!(segment_min_seconds >= 0) || !std::isfinite(segment_min_seconds)) {
    *error = "segment minimum length must be >= 0 seconds";
    return false;
  }
  if (!(segment_sigma_floor > 0)) {
    *error = "segment sigma floor must be > 0";
    return false;
  }
  if (tree_branching < 2 || tree_leaf_size < 1) {
    *error = "tree branching must be >= 2 and leaf size >= 1";
    return false;
  }
  return true;
}

bool ParseSearchMethod(const std::string& name, SearchMethod* out) {
  if (name == "two-level") {
    *out = SearchMethod::kTwoLevel;
  } else if (name == "exhaustive") {
    *out = SearchMethod::kExhaustive;
  } else {
    return false;
  }
  return true;
}

bool SearchOptions::IsValid(std::string* error) const {
  if (top_k < 1) {
    *error = "top must be >= 1";
    return false;
  }
  if (max_leaves < 1) {
    *error = "max leaves must be >= 1";
    return false;
  }
  if (!(warp_penalty >= 0 && interval_warp_penalty >= 0) ||
      !std::isfinite(warp_penalty) || !std::isfinite(interval_warp_penalty)) {
    *error = "step penalties must be finite and >= 0";
    return false;
  }
  if (refine_top < 0 || max_candidates < 0 || corridor_margin < 0 ||
      corridor_intervals < 0 || level2 < 0 || level2 > 2) {
    *error = "refine_top, max_candidates, corridor sizes must be >= 0, level2 0-2";
    return false;
  }
  TwoLevelOptions t;
  t.w_d = w_d;
  t.w_i = w_i;
  t.joint_weights = joint_weights;
  return t.IsValid(error);
}

namespace {

// Mean of frames [start, end) of a frames x dims sequence into out[0..dims).
void MeanOfRange(const float* data, int dims, int start, int end, float* out) {
  std::fill(out, out + dims, 0.0f);
  for (int f = start; f < end; ++f) {
    const float* x = data + static_cast<size_t>(f) * dims;
    for (int k = 0; k < dims; ++k) out[k] += x[k];
  }
  const float inv = end > start ? 1.0f / (end - start) : 0.0f;
  for (int k = 0; k < dims; ++k) out[k] *= inv;
}


}  // namespace

GaussianSegmenterOptions EffectiveSegmenterOptions(const DatabaseOptions& o) {
  GaussianSegmenterOptions g;
  g.range = o.segment_range;
  g.min_frames = std::max(
      1, static_cast<int>(std::lround(o.segment_min_seconds * o.normalize.fps)));
  g.sigma_floor = o.segment_sigma_floor;
  return g;
}

void FeatureCentroid(const float* x, int num_joints, float* out) {
  // Float sums in joint order, then one divide: the live path must repeat
  // exactly this arithmetic.
  out[0] = out[1] = out[2] = 0.0f;
  for (int j = 0; j < num_joints; ++j) {
    for (int k = 0; k < 3; ++k) out[k] += x[3 * j + k];
  }
  for (int k = 0; k < 3; ++k) out[k] /= num_joints;
}

void ComputeSummaries(AnalyzedMotion* m) {
  const int d = m->seq.dims;
  m->interval_means.assign(m->intervals.size() * d, 0.0f);
  for (size_t i = 0; i < m->intervals.size(); ++i) {
    MeanOfRange(m->seq.features.data(), d, m->intervals[i].start,
                m->intervals[i].end, m->interval_means.data() + i * d);
  }
  SampleArcs(m->intervals.data(), m->num_intervals(), &m->interval_samples);
  m->segment_descriptors.assign(m->segments.size() * d, 0.0f);
  for (size_t s = 0; s < m->segments.size(); ++s) {
    MeanOfRange(m->seq.features.data(), d, m->segments[s].start,
                m->segments[s].end, m->segment_descriptors.data() + s * d);
  }
}

KineticIntervalOptions EffectiveKiOptions(const DatabaseOptions& options) {
  KineticIntervalOptions ki = options.ki;
  if (options.interval_max_seconds > 0) {
    ki.max_frames = std::max(
        ki.min_frames, static_cast<int>(std::lround(options.interval_max_seconds *
                                                    options.normalize.fps)));
  }
  return ki;
}

AnalyzedMotion AnalyzeMotion(const BodyMotion& motion,
                             const DatabaseOptions& options) {
  AnalyzedMotion out;
  out.seq = NormalizeMotion(motion, options.normalize);
  const int n = out.seq.num_frames;
  if (n == 0) return out;
  out.intervals = SegmentKineticIntervals(out.seq.tracks.data(), n,
                                          out.seq.num_tracks,
                                          EffectiveKiOptions(options), nullptr);
  // Gaussian segmentation of the normalised centroid of the feature joints.
  std::vector<float> centroid(static_cast<size_t>(n) * 3);
  for (int f = 0; f < n; ++f) {
    FeatureCentroid(out.seq.feature(f), out.seq.num_tracks, &centroid[3 * f]);
  }
  for (const GaussianSegment& g :
       SegmentGaussian(centroid.data(), n, 3, EffectiveSegmenterOptions(options),
                       nullptr)) {
    out.segments.push_back(SegmentRange{g.start, g.end});
  }
  ComputeSummaries(&out);
  return out;
}

Database::Database(const DatabaseOptions& options) : options_(options) {}
Database::~Database() = default;
Database::Database(Database&&) noexcept = default;
Database& Database::operator=(Database&&) noexcept = default;

int Database::Add(MotionInfo info, AnalyzedMotion motion) {
  infos_.push_back(std::move(info));
  motions_.push_back(std::move(motion));
  tree_.reset();
  const int id = static_cast<int>(motions_.size()) - 1;
  const int units = options_.index_unit == DatabaseOptions::IndexUnit::kSegments
                        ? static_cast<int>(motions_[id].segments.size())
                        : motions_[id].num_intervals();
  for (int u = 0; u < units; ++u) {
    unit_owner_.push_back(id);
    unit_local_.push_back(u);
  }
  return id;
}

int Database::total_segments() const {
  int n = 0;
  for (const AnalyzedMotion& m : motions_) n += static_cast<int>(m.segments.size());
  return n;
}

namespace {
bool BySegments(const DatabaseOptions& o) {
  return o.index_unit == DatabaseOptions::IndexUnit::kSegments;
}
// Descriptor of unit u of a motion, and its frame range.
const float* UnitDescriptor(const AnalyzedMotion& m, bool segments, int u) {
  const size_t d = m.seq.dims;
  return segments ? m.segment_descriptors.data() + u * d
                  : m.interval_means.data() + u * d;
}
SegmentRange UnitRange(const AnalyzedMotion& m, bool segments, int u) {
  if (segments) return m.segments[u];
  return SegmentRange{m.intervals[u].start, m.intervals[u].end};
}
}  // namespace

int64_t Database::total_frames() const {
  int64_t n = 0;
  for (const AnalyzedMotion& m : motions_) n += m.seq.num_frames;
  return n;
}

Status Database::BuildIndex() {
  const int d = options_.normalize.dims();
  const int n = total_units();
  if (n == 0) return Status::InvalidArgument("nothing to index (no segments)");
  const bool segments = BySegments(options_);
  std::vector<float> points(static_cast<size_t>(n) * d);
  for (int g = 0; g < n; ++g) {
    std::copy_n(UnitDescriptor(motions_[unit_owner_[g]], segments, unit_local_[g]),
                d, points.data() + static_cast<size_t>(g) * d);
  }
  KMeansTreeOptions to;
  to.branching = options_.tree_branching;
  to.leaf_size = options_.tree_leaf_size;
  auto tree = std::make_unique<KMeansTree>();
  Status s = tree->Build(points.data(), n, d, to, nullptr);
  if (!s.ok()) return s;
  tree_ = std::move(tree);
  return Status::Ok();
}

void Database::SetTree(std::unique_ptr<KMeansTree> tree) {
  tree_ = std::move(tree);
}

int Database::ToSourceFrame(int motion, double feature_frame) const {
  const AnalyzedMotion& m = motions_[motion];
  const MotionInfo& info = infos_[motion];
  const double src = feature_frame * info.source_fps / m.seq.fps;
  int f = static_cast<int>(std::lround(src));
  return std::clamp(f, 0, std::max(0, info.source_frames));
}

std::vector<Hit> Database::Search(const AnalyzedMotion& query,
                                  const SearchOptions& options,
                                  SearchStats* stats) const {
  SearchStats local;
  if (stats == nullptr) stats = &local;
  if (query.seq.num_frames == 0) return {};
  if (options.method == SearchMethod::kExhaustive) {
    return SearchExhaustive(query, options, stats);
  }
  return SearchTwoLevel(query, options, stats);
}

namespace {
void KeepTop(std::vector<Hit>* hits, int k) {
  std::sort(hits->begin(), hits->end(), [](const Hit& a, const Hit& b) {
    if (a.distance != b.distance) return a.distance < b.distance;
    return a.motion < b.motion;
  });
  if (static_cast<int>(hits->size()) > k) hits->resize(k);
}
}  // namespace

std::vector<Hit> Database::SearchExhaustive(const AnalyzedMotion& query,
                                            const SearchOptions& options,
                                            SearchStats* stats) const {
  // Subsequence DTW of the query's frames over every frame of every motion,
  // normalised by the query length. The best window of each motion ranks it.
  DtwOptions dtw;
  dtw.warp_penalty = options.warp_penalty;
  DtwScratch scratch;
  DtwStats dstats;
  const SeqView q{query.seq.features.data(), query.seq.num_frames,
                  query.seq.dims};
  std::vector<Hit> hits;
  float kth = std::numeric_limits<float>::infinity();
  std::vector<float> best;
  for (int id = 0; id < num_motions(); ++id) {
    if (!options.exclude_name.empty() && infos_[id].name == options.exclude_name)
      continue;
    const AnalyzedMotion& m = motions_[id];
    if (m.seq.num_frames == 0) continue;
    const SeqView s{m.seq.features.data(), m.seq.num_frames, m.seq.dims};
    const SubsequenceMatch match =
        BestSubsequence(q, s, dtw, &scratch, kth * q.length, &dstats);
    if (!std::isfinite(match.distance)) continue;
    Hit h;
    h.motion = id;
    h.start_frame = ToSourceFrame(id, match.start);
    h.end_frame = ToSourceFrame(id, match.end);
    h.distance = match.distance / q.length;
    hits.push_back(h);
    ++stats->candidate_motions;
    // Keep the k-th best distance as the abandoning threshold.
    best.push_back(h.distance);
    if (static_cast<int>(best.size()) >= options.top_k) {
      std::nth_element(best.begin(), best.begin() + (options.top_k - 1),
                       best.end());
      kth = best[options.top_k - 1];
    }
  }
  stats->cells += dstats.cells;
  stats->cell_dims += dstats.cells * q.dims;
  KeepTop(&hits, options.top_k);
  return hits;
}

std::vector<Hit> Database::SearchTwoLevel(const AnalyzedMotion& query,
                                          const SearchOptions& options,
                                          SearchStats* stats) const {
  if (tree_ == nullptr || query.intervals.empty()) return {};
  const int d = query.seq.dims;
  // Steps 5–6: candidate segments from the tree, grouped per motion as
  // regions widened by the query's length on both sides.
  struct Region {
    int first_frame, last_frame;
  };
  std::unordered_map<int, Region> regions;
  std::vector<int> found;
  const int qlen = query.seq.num_frames;
  const bool segments = BySegments(options_);
  const int qunits = segments ? static_cast<int>(query.segments.size())
                              : query.num_intervals();
  // Votes: a motion gains (worst - its best) descriptor distance for every
  // query unit that found one of its units, so motions that resemble more
  // of the query, more closely, rank first; the best max_candidates are
  // matched.
  std::unordered_map<int, float> gain;
  std::unordered_map<int, float> best_of_unit;
  for (int s = 0; s < qunits; ++s) {
    found.clear();
    const float* qd = UnitDescriptor(query, segments, s);
    tree_->Search(qd, options.max_leaves, &found, nullptr);
    stats->candidate_segments += static_cast<int>(found.size());
    const SegmentRange qr = UnitRange(query, segments, s);
    best_of_unit.clear();
    float worst = 0;
    for (int g : found) {
      const int id = unit_owner_[g];
      if (!options.exclude_name.empty() &&
          infos_[id].name == options.exclude_name)
        continue;
      const float* gd = UnitDescriptor(motions_[id], segments, unit_local_[g]);
      float dist = 0;
      for (int k = 0; k < d; ++k) dist += (qd[k] - gd[k]) * (qd[k] - gd[k]);
      worst = std::max(worst, dist);
      auto b = best_of_unit.find(id);
      if (b == best_of_unit.end()) {
        best_of_unit.emplace(id, dist);
      } else {
        b->second = std::min(b->second, dist);
      }
      const SegmentRange r = UnitRange(motions_[id], segments, unit_local_[g]);
      // The query unit sits somewhere in the query: the window can begin
      // up to its offset before the database unit and end after it.
      const int lo = r.start - qr.end;
      const int hi = r.end + (qlen - qr.start);
      auto it = regions.find(id);
      if (it == regions.end()) {
        regions.emplace(id, Region{lo, hi});
      } else {
        it->second.first_frame = std::min(it->second.first_frame, lo);
        it->second.last_frame = std::max(it->second.last_frame, hi);
      }
    }
    for (const auto& [id, dist] : best_of_unit) gain[id] += worst - dist;
  }
  if (options.max_candidates > 0 &&
      static_cast<int>(regions.size()) > options.max_candidates) {
    std::vector<std::pair<float, int>> order;
    order.reserve(gain.size());
    for (const auto& [id, g] : gain) order.emplace_back(-g, id);
    std::nth_element(order.begin(), order.begin() + options.max_candidates,
                     order.end());
    for (size_t k = options.max_candidates; k < order.size(); ++k) {
      regions.erase(order[k].second);
    }
  }
  stats->candidate_motions = static_cast<int>(regions.size());

  if (!options.match_intervals) {
    // M_GS: frame-level subsequence DTW over each candidate region.
    DtwOptions dtw;
    dtw.warp_penalty = options.warp_penalty;
    DtwScratch dscratch;
    DtwStats dstats;
    const SeqView qv{query.seq.features.data(), qlen, d};
    std::vector<Hit> hits;
    for (const auto& [id, region] : regions) {
      const AnalyzedMotion& m = motions_[id];
      const int a = std::max(0, region.first_frame);
      const int b = std::min(m.seq.num_frames, region.last_frame);
      if (a >= b) continue;
      const SubsequenceMatch r = BestSubsequence(
          qv, SeqView{m.seq.feature(a), b - a, d}, dtw, &dscratch,
          std::numeric_limits<float>::infinity(), &dstats);
      if (!std::isfinite(r.distance)) continue;
      hits.push_back(Hit{id, ToSourceFrame(id, a + r.start),
                         ToSourceFrame(id, a + r.end), r.distance / qlen});
    }
    stats->cells += dstats.cells;
    stats->cell_dims += dstats.cells * d;
    KeepTop(&hits, options.top_k);
    return hits;
  }

  // Step 7: two-level matching of each candidate region.
  TwoLevelOptions tl;
  tl.w_d = options.w_d;
  tl.w_i = options.w_i;
  tl.joint_weights = options.joint_weights;
  tl.warp_penalty = options.interval_warp_penalty;
  tl.value_weight = options.value_weight;
  tl.level2 = options.level2 == 0   ? Level2::kArcs
              : options.level2 == 1 ? Level2::kFrames
                                    : Level2::kCorridor;
  tl.frame_warp_penalty = options.warp_penalty;
  TwoLevelScratch scratch;
  std::vector<float> query_derivs;
  DerivativeTransform(SeqView{query.interval_means.data(), query.num_intervals(), d},
                      &query_derivs);
  const IntervalView q{query.interval_means.data(), query.intervals.data(),
                       query.num_intervals(), d, query.seq.features.data(),
                       query.interval_samples.empty()
                           ? nullptr
                           : query.interval_samples.data(),
                       query_derivs.data()};
  // Samples of intervals [a, ...) of a motion, or nullptr.
  auto samples_of = [](const AnalyzedMotion& m, int a) -> const float* {
    if (m.interval_samples.empty() || m.intervals.empty()) return nullptr;
    const size_t stride = m.interval_samples.size() / m.intervals.size();
    return m.interval_samples.data() + a * stride;
  };
  // The candidate's intervals overlapping its region.
  auto candidate_view = [&](int id, const Region& region, int* first) {
    const AnalyzedMotion& m = motions_[id];
    int a = 0, b = m.num_intervals();
    while (a < b && m.intervals[a].end <= region.first_frame) ++a;
    while (b > a && m.intervals[b - 1].start >= region.last_frame) --b;
    *first = a;
    return IntervalView{m.interval_means.data() + static_cast<size_t>(a) * d,
                        m.intervals.data() + a, b - a, d,
                        m.seq.features.data(), samples_of(m, a)};
  };
  // Only the best `keep` distances matter below (the re-ranked head and the
  // returned hits), so each match may abandon against the keep-th best so
  // far: the kept hits are exactly those of matching every candidate to the
  // end. Matching the best-voted first makes that bound tight early.
  std::vector<std::pair<float, int>> order;
  order.reserve(regions.size());
  for (const auto& [id, region] : regions) order.emplace_back(-gain[id], id);
  std::sort(order.begin(), order.end());
  const int keep = std::max(options.top_k, options.refine_top);
  std::vector<float> kept;  // max-heap of the best `keep` distances
  std::vector<Hit> hits;
  for (const auto& [negative_gain, id] : order) {
    const Region& region = regions.at(id);
    int a = 0;
    const IntervalView c = candidate_view(id, region, &a);
    if (c.count <= 0) continue;
    tl.abandon_above = static_cast<int>(kept.size()) == keep
                           ? kept.front()
                           : std::numeric_limits<float>::infinity();
    const TwoLevelResult r = MatchTwoLevel(q, c, tl, &scratch);
    stats->cells += r.cells;
    stats->cell_dims += r.cell_dims;
    if (!std::isfinite(r.distance)) continue;  // abandoned: not among the kept
    if (static_cast<int>(kept.size()) < keep) {
      kept.push_back(r.distance);
      std::push_heap(kept.begin(), kept.end());
    } else if (r.distance < kept.front()) {
      std::pop_heap(kept.begin(), kept.end());
      kept.back() = r.distance;
      std::push_heap(kept.begin(), kept.end());
    }
    Hit h;
    h.motion = id;
    h.start_frame = motions_[id].intervals[a + r.first].start;  // feature frames
    h.end_frame = motions_[id].intervals[a + r.last - 1].end;   // until the end
    h.distance = r.distance;
    hits.push_back(h);
  }
  KeepTop(&hits, keep);
  // Re-rank the head by the frame corridor of its level-1 path, in level-2
  // order, each abandoning against the top_k-th best corridor distance so
  // far: an abandoned hit is worse than top_k re-ranked ones, so it is never
  // returned (it sorts last with distance +inf and is cut below).
  if (options.refine_top > 0 && tl.level2 != Level2::kCorridor) {
    TwoLevelOptions fine = tl;
    fine.level2 = Level2::kCorridor;
    fine.corridor_margin = options.corridor_margin;
    fine.corridor_intervals = options.corridor_intervals;
    fine.w_d = options.refine_w_d;
    const int r = std::min<int>(options.refine_top, hits.size());
    kept.clear();
    for (int k = 0; k < r; ++k) {
      Hit& h = hits[k];
      int a = 0;
      const IntervalView c = candidate_view(h.motion, regions.at(h.motion), &a);
      fine.abandon_above = static_cast<int>(kept.size()) == options.top_k
                               ? kept.front()
                               : std::numeric_limits<float>::infinity();
      const TwoLevelResult rr = MatchTwoLevel(q, c, fine, &scratch);
      stats->cells += rr.cells;
      stats->cell_dims += rr.cell_dims;
      h.distance = rr.distance;
      if (!std::isfinite(rr.distance)) continue;
      h.start_frame = rr.first_frame;  // the frame-precise window
      h.end_frame = rr.last_frame;
      if (static_cast<int>(kept.size()) < options.top_k) {
        kept.push_back(rr.distance);
        std::push_heap(kept.begin(), kept.end());
      } else if (rr.distance < kept.front()) {
        std::pop_heap(kept.begin(), kept.end());
        kept.back() = rr.distance;
        std::push_heap(kept.begin(), kept.end());
      }
    }
    std::sort(hits.begin(), hits.begin() + r, [](const Hit& x, const Hit& y) {
      return x.distance != y.distance ? x.distance < y.distance
                                      : x.motion < y.motion;
    });
  }
  if (static_cast<int>(hits.size()) > options.top_k) hits.resize(options.top_k);
  for (Hit& h : hits) {
    h.start_frame = ToSourceFrame(h.motion, h.start_frame);
    h.end_frame = ToSourceFrame(h.motion, h.end_frame);
  }
  return hits;
}

}  // namespace kinematch
