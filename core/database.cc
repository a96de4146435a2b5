#include "core/database.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <functional>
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
    *error =
        "refine_top, max_candidates, corridor sizes must be >= 0, level2 0-2";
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
      1,
      static_cast<int>(std::lround(o.segment_min_seconds * o.normalize.fps)));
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
  m->interval_ranges.resize(m->intervals.size());
  for (size_t i = 0; i < m->intervals.size(); ++i) {
    m->interval_ranges[i] =
        FrameRange{m->intervals[i].start, m->intervals[i].end};
  }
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
    ki.max_frames =
        std::max(ki.min_frames,
                 static_cast<int>(std::lround(options.interval_max_seconds *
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
  out.intervals =
      SegmentKineticIntervals(out.seq.tracks.data(), n, out.seq.num_tracks,
                              EffectiveKiOptions(options), nullptr);
  // Gaussian segmentation of the normalised centroid of the feature joints.
  std::vector<float> centroid(static_cast<size_t>(n) * 3);
  for (int f = 0; f < n; ++f) {
    FeatureCentroid(out.seq.feature(f), out.seq.num_tracks, &centroid[3 * f]);
  }
  for (const GaussianSegment& g :
       SegmentGaussian(centroid.data(), n, 3,
                       EffectiveSegmenterOptions(options), nullptr)) {
    out.segments.push_back(FrameRange{g.start, g.end});
  }
  ComputeSummaries(&out);
  return out;
}

MotionView ViewOf(const AnalyzedMotion& m) {
  MotionView v;
  v.num_frames = m.seq.num_frames;
  v.dims = m.seq.dims;
  v.num_tracks = m.seq.num_tracks;
  v.fps = m.seq.fps;
  v.body_size = m.seq.body_size;
  v.features = Span<float>(m.seq.features.data(),
                           static_cast<size_t>(m.seq.num_frames) * m.seq.dims);
  assert(m.interval_ranges.size() == m.intervals.size());
  v.intervals = m.interval_ranges;
  v.interval_means = m.interval_means;
  v.interval_samples = m.interval_samples;
  v.segments = m.segments;
  v.segment_descriptors = m.segment_descriptors;
  return v;
}

struct Database::OwnedColumns {
  Columns View() const;
  std::vector<float> features;
  std::vector<FrameRange> intervals;
  std::vector<float> interval_means;
  std::vector<float> interval_samples;
  std::vector<FrameRange> segments;
  std::vector<float> segment_descriptors;
};

Database::Database(const DatabaseOptions& options)
    : options_(options), owned_(std::make_unique<OwnedColumns>()) {}
Database::~Database() = default;
Database::Database(Database&&) noexcept = default;
Database& Database::operator=(Database&&) noexcept = default;

namespace {
template <typename T>
void Append(std::vector<T>* to, Span<T> from) {
  to->insert(to->end(), from.begin(), from.end());
}
Database::Columns ColumnsOf(const MotionView& v) {
  return {v.features,         v.intervals, v.interval_means,
          v.interval_samples, v.segments,  v.segment_descriptors};
}
// Appends every column of `from` to `to`.
void AppendColumns(Database::OwnedColumns* to, const Database::Columns& from) {
  Append(&to->features, from.features);
  Append(&to->intervals, from.intervals);
  Append(&to->interval_means, from.interval_means);
  Append(&to->interval_samples, from.interval_samples);
  Append(&to->segments, from.segments);
  Append(&to->segment_descriptors, from.segment_descriptors);
}
}  // namespace

Database::Columns Database::OwnedColumns::View() const {
  return {features,         intervals, interval_means,
          interval_samples, segments,  segment_descriptors};
}

void Database::BindOwnedColumns() { columns_ = owned_->View(); }

void Database::OwnColumns() {
  if (owned_ != nullptr) return;
  owned_ = std::make_unique<OwnedColumns>();
  AppendColumns(owned_.get(), columns_);
  BindOwnedColumns();
  borrowed_owner_.reset();
}

void Database::AddUnits(int id) {
  const MotionExtent& e = extents_[id];
  const int units = options_.index_unit == DatabaseOptions::IndexUnit::kSegments
                        ? e.num_segments
                        : e.num_intervals;
  unit_owner_.insert(unit_owner_.end(), units, id);
}

int Database::Add(MotionInfo info, const MotionView& view) {
  // A view of one of this database's own motions (re-adding it) points into
  // columns that are about to be copied or to grow (std::vector::insert from
  // its own storage is undefined): copy its rows out first, keeping borrowed
  // storage alive until then. Any other view is appended from where it lies.
  const std::shared_ptr<const void> keep = borrowed_owner_;
  const std::less<const float*> before;
  const float* f = view.features.data();
  const bool own_rows = !view.features.empty() && !columns_.features.empty() &&
                        !before(f, columns_.features.begin()) &&
                        before(f, columns_.features.end());
  OwnedColumns rows;
  if (own_rows) AppendColumns(&rows, ColumnsOf(view));
  OwnColumns();
  assert(view.dims == options_.normalize.dims() &&
         view.num_tracks == options_.normalize.num_joints());
  MotionExtent e;
  e.frame_begin = total_frames();
  e.num_frames = view.num_frames;
  e.interval_begin = static_cast<int32_t>(owned_->intervals.size());
  e.num_intervals = view.num_intervals();
  e.segment_begin = static_cast<int32_t>(owned_->segments.size());
  e.num_segments = view.num_segments();
  e.body_size = view.body_size;
  AppendColumns(owned_.get(), own_rows ? rows.View() : ColumnsOf(view));
  BindOwnedColumns();
  infos_.push_back(std::move(info));
  extents_.push_back(e);
  tree_.reset();
  AddUnits(num_motions() - 1);
  return num_motions() - 1;
}

StatusOr<std::unique_ptr<Database>> Database::FromColumns(
    const DatabaseOptions& options, std::vector<MotionInfo> infos,
    std::vector<MotionExtent> extents, const Columns& c,
    std::shared_ptr<const void> owner) {
  std::string error;
  if (!options.IsValid(&error)) return Status::Corruption("options: " + error);
  if (infos.size() != extents.size()) {
    return Status::Corruption(std::to_string(infos.size()) +
                              " motion names for " +
                              std::to_string(extents.size()) + " motions");
  }
  const size_t d = options.normalize.dims();
  const size_t sample_floats =
      static_cast<size_t>(options.normalize.num_joints()) * kArcSamples * 3;
  int64_t frames = 0, intervals = 0, segments = 0;
  for (size_t id = 0; id < extents.size(); ++id) {
    const MotionExtent& e = extents[id];
    auto bad = [&](const std::string& what) {
      return Status::Corruption("motion " + std::to_string(id) + " ('" +
                                infos[id].name + "'): " + what);
    };
    if (e.frame_begin != frames || e.interval_begin != intervals ||
        e.segment_begin != segments) {
      return bad("rows do not follow the previous motion's");
    }
    if (e.num_frames < 0 || e.num_intervals < 0 || e.num_segments < 0) {
      return bad("negative count");
    }
    if (!(infos[id].source_fps > 0) || infos[id].source_frames < 0) {
      return bad("bad source frame count or rate");
    }
    frames += e.num_frames;
    intervals += e.num_intervals;
    segments += e.num_segments;
    if (static_cast<uint64_t>(frames) * d > c.features.size() ||
        static_cast<uint64_t>(intervals) > c.intervals.size() ||
        static_cast<uint64_t>(segments) > c.segments.size()) {
      return bad("rows past the end of the stored columns");
    }
    int last_end = 0;
    for (int i = 0; i < e.num_intervals; ++i) {
      const FrameRange& r = c.intervals[e.interval_begin + i];
      if (!(last_end <= r.start && r.start < r.end && r.end <= e.num_frames)) {
        return bad("interval " + std::to_string(i) + " [" +
                   std::to_string(r.start) + ", " + std::to_string(r.end) +
                   ") is outside its frames or out of order");
      }
      last_end = r.end;
    }
    for (int s = 0; s < e.num_segments; ++s) {
      const FrameRange& r = c.segments[e.segment_begin + s];
      if (!(0 <= r.start && r.start < r.end && r.end <= e.num_frames)) {
        return bad("segment " + std::to_string(s) + " is outside its frames");
      }
    }
  }
  auto size_is = [](const char* what, size_t got, uint64_t want) -> Status {
    if (got == want) return Status::Ok();
    return Status::Corruption(
        std::string(what) + " column holds " + std::to_string(got) +
        " values, the motions need " + std::to_string(want));
  };
  for (const Status& s :
       {size_is("feature", c.features.size(),
                static_cast<uint64_t>(frames) * d),
        size_is("interval", c.intervals.size(), intervals),
        size_is("interval mean", c.interval_means.size(),
                static_cast<uint64_t>(intervals) * d),
        size_is("interval sample", c.interval_samples.size(),
                static_cast<uint64_t>(intervals) * sample_floats),
        size_is("segment", c.segments.size(), segments),
        size_is("segment descriptor", c.segment_descriptors.size(),
                static_cast<uint64_t>(segments) * d)}) {
    if (!s.ok()) return s;
  }
  auto db = std::make_unique<Database>(options);
  db->owned_.reset();
  db->borrowed_owner_ = std::move(owner);
  db->columns_ = c;
  db->infos_ = std::move(infos);
  db->extents_ = std::move(extents);
  for (int id = 0; id < db->num_motions(); ++id) db->AddUnits(id);
  return db;
}

MotionView Database::motion(int id) const {
  const MotionExtent& e = extents_[id];
  const size_t d = options_.normalize.dims();
  MotionView v;
  v.num_frames = e.num_frames;
  v.dims = static_cast<int>(d);
  v.num_tracks = options_.normalize.num_joints();
  v.fps = options_.normalize.fps;
  v.body_size = e.body_size;
  v.features = columns_.features.subspan(e.frame_begin * d, e.num_frames * d);
  v.intervals = columns_.intervals.subspan(e.interval_begin, e.num_intervals);
  v.interval_means = columns_.interval_means.subspan(e.interval_begin * d,
                                                     e.num_intervals * d);
  const size_t sf = static_cast<size_t>(v.num_tracks) * kArcSamples * 3;
  v.interval_samples = columns_.interval_samples.subspan(e.interval_begin * sf,
                                                         e.num_intervals * sf);
  v.segments = columns_.segments.subspan(e.segment_begin, e.num_segments);
  v.segment_descriptors = columns_.segment_descriptors.subspan(
      e.segment_begin * d, e.num_segments * d);
  return v;
}

namespace {
bool BySegments(const DatabaseOptions& o) {
  return o.index_unit == DatabaseOptions::IndexUnit::kSegments;
}
// Descriptor of unit u of a motion, and its frame range.
const float* UnitDescriptor(const MotionView& m, bool segments, int u) {
  const size_t d = m.dims;
  return segments ? m.segment_descriptors.data() + u * d
                  : m.interval_means.data() + u * d;
}
FrameRange UnitRange(const MotionView& m, bool segments, int u) {
  return segments ? m.segments[u] : m.intervals[u];
}
}  // namespace

int64_t Database::total_frames() const {
  return static_cast<int64_t>(columns_.features.size()) /
         std::max(1, options_.normalize.dims());
}

Status Database::BuildIndex() {
  const int d = options_.normalize.dims();
  const int n = total_units();
  if (n == 0) return Status::InvalidArgument("nothing to index (no segments)");
  // Unit g is row g of the segment (or interval) columns.
  const Span<float> points = BySegments(options_) ? columns_.segment_descriptors
                                                  : columns_.interval_means;
  assert(points.size() == static_cast<size_t>(n) * d);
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
  const MotionInfo& info = infos_[motion];
  // An exclusive end at the motion's last feature frame is the file's end:
  // when the rates do not divide (30.0003 Hz into 30 Hz, 455 frames into
  // 454 feature frames) the source frames after the last sample belong to it.
  if (feature_frame >= extents_[motion].num_frames) return info.source_frames;
  const double src = feature_frame * info.source_fps / options_.normalize.fps;
  int f = static_cast<int>(std::lround(src));
  return std::clamp(f, 0, std::max(0, info.source_frames));
}

std::vector<Hit> Database::Search(const MotionView& query,
                                  const SearchOptions& options,
                                  SearchStats* stats) const {
  SearchStats local;
  if (stats == nullptr) stats = &local;
  if (query.num_frames == 0) return {};
  if (options.method == SearchMethod::kExhaustive) {
    return SearchExhaustive(query, options, stats);
  }
  return SearchTwoLevel(query, options, stats);
}

IntervalView IntervalsOf(const MotionView& m, int a, int b) {
  const size_t stride = static_cast<size_t>(m.num_tracks) * kArcSamples * 3;
  IntervalView v;
  v.means = m.interval_means.data() + static_cast<size_t>(a) * m.dims;
  v.intervals = m.intervals.data() + a;
  v.count = b - a;
  v.dims = m.dims;
  v.tracks = m.num_tracks;
  v.frames = m.features.data();
  v.samples = m.interval_samples.empty()
                  ? nullptr
                  : m.interval_samples.data() + static_cast<size_t>(a) * stride;
  return v;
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

std::vector<Hit> Database::SearchExhaustive(const MotionView& query,
                                            const SearchOptions& options,
                                            SearchStats* stats) const {
  // Subsequence DTW of the query's frames over every frame of every motion,
  // normalised by the query length. The best window of each motion ranks it.
  DtwOptions dtw;
  dtw.warp_penalty = options.warp_penalty;
  DtwScratch scratch;
  DtwStats dstats;
  const SeqView q{query.features.data(), query.num_frames, query.dims};
  std::vector<Hit> hits;
  float kth = std::numeric_limits<float>::infinity();
  std::vector<float> best;
  for (int id = 0; id < num_motions(); ++id) {
    if (!options.exclude_name.empty() &&
        infos_[id].name == options.exclude_name)
      continue;
    const MotionView m = motion(id);
    if (m.num_frames == 0) continue;
    const SeqView s{m.features.data(), m.num_frames, m.dims};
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

std::vector<Hit> Database::SearchTwoLevel(const MotionView& query,
                                          const SearchOptions& options,
                                          SearchStats* stats) const {
  if (tree_ == nullptr || query.intervals.empty()) return {};
  const int d = query.dims;
  // Steps 5–6: candidate segments from the tree, grouped per motion as
  // regions widened by the query's length on both sides.
  struct Region {
    int first_frame, last_frame;
  };
  std::unordered_map<int, Region> regions;
  std::vector<int> found;
  const int qlen = query.num_frames;
  const bool segments = BySegments(options_);
  const int qunits = segments ? static_cast<int>(query.segments.size())
                              : query.num_intervals();
  // Votes: a motion gains (worst - its best) descriptor distance for every
  // query unit that found one of its units, so motions that resemble more
  // of the query, more closely, rank first; the best max_candidates are
  // matched.
  std::unordered_map<int, float> gain;
  std::unordered_map<int, float> best_of_unit;
  // Unit g is row g of these columns.
  const float* unit_descriptors = segments ? columns_.segment_descriptors.data()
                                           : columns_.interval_means.data();
  const FrameRange* unit_ranges =
      segments ? columns_.segments.data() : columns_.intervals.data();
  for (int s = 0; s < qunits; ++s) {
    found.clear();
    const float* qd = UnitDescriptor(query, segments, s);
    tree_->Search(qd, options.max_leaves, &found, nullptr);
    stats->candidate_segments += static_cast<int>(found.size());
    const FrameRange qr = UnitRange(query, segments, s);
    best_of_unit.clear();
    float worst = 0;
    for (int g : found) {
      const int id = unit_owner_[g];
      if (!options.exclude_name.empty() &&
          infos_[id].name == options.exclude_name)
        continue;
      const float* gd = unit_descriptors + static_cast<size_t>(g) * d;
      float dist = 0;
      for (int k = 0; k < d; ++k) dist += (qd[k] - gd[k]) * (qd[k] - gd[k]);
      worst = std::max(worst, dist);
      auto b = best_of_unit.find(id);
      if (b == best_of_unit.end()) {
        best_of_unit.emplace(id, dist);
      } else {
        b->second = std::min(b->second, dist);
      }
      const FrameRange r = unit_ranges[g];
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
    const SeqView qv{query.features.data(), qlen, d};
    std::vector<Hit> hits;
    for (const auto& [id, region] : regions) {
      const MotionView m = motion(id);
      const int a = std::max(0, region.first_frame);
      const int b = std::min(m.num_frames, region.last_frame);
      if (a >= b) continue;
      const SubsequenceMatch r =
          BestSubsequence(qv, SeqView{m.feature(a), b - a, d}, dtw, &dscratch,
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
  DerivativeTransform(
      SeqView{query.interval_means.data(), query.num_intervals(), d},
      &query_derivs);
  IntervalView q = IntervalsOf(query, 0, query.num_intervals());
  q.derivs = query_derivs.data();
  // The candidate's intervals overlapping its region.
  auto candidate_view = [&](int id, const Region& region, int* first) {
    const MotionView m = motion(id);
    int a = 0, b = m.num_intervals();
    while (a < b && m.intervals[a].end <= region.first_frame) ++a;
    while (b > a && m.intervals[b - 1].start >= region.last_frame) --b;
    *first = a;
    return IntervalsOf(m, a, b);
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
    h.start_frame = c.intervals[r.first].start;  // feature frames until
    h.end_frame = c.intervals[r.last - 1].end;   // the end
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
