// core/database.cc: see database.h. Retrieval is in core/search.cc.

#include "core/database.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <functional>
#include <string>
#include <utility>

#include "core/clip_sketch.h"
#include "core/ddtw.h"
#include "core/kmeans_tree.h"
#include "core/sketch_bound.h"

namespace kinematch {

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

void Database::AddDerivs(int id) {
  const MotionExtent& e = extents_[id];
  const int d = options_.normalize.dims();
  if (interval_derivs_.size() != static_cast<size_t>(e.interval_begin) * d) {
    return;  // not kept for the motions before (ComputeIntervalDerivatives)
  }
  std::vector<float> rows;
  DerivativeTransform(SeqView{columns_.interval_means.data() +
                                  static_cast<size_t>(e.interval_begin) * d,
                              e.num_intervals, d},
                      &rows);
  interval_derivs_.insert(interval_derivs_.end(), rows.begin(), rows.end());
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
  SetTreeRows();
  calibration_.reset();
  neighbour_radii_.clear();
  sketches_ = Span<float>();
  owned_sketches_.clear();
  sketch_owner_.reset();
  sketch_bound_.reset();
  AddUnits(num_motions() - 1);
  AddDerivs(num_motions() - 1);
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

void Database::ComputeIntervalDerivatives() {
  if (has_interval_derivs()) return;
  interval_derivs_.clear();
  interval_derivs_.reserve(columns_.interval_means.size());
  for (int id = 0; id < num_motions(); ++id) AddDerivs(id);
}

bool Database::has_interval_derivs() const {
  return interval_derivs_.size() == columns_.interval_means.size();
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
  if (has_interval_derivs()) {
    v.interval_derivs =
        Span<float>(interval_derivs_.data(), interval_derivs_.size())
            .subspan(e.interval_begin * d, e.num_intervals * d);
  }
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
  auto tree = std::make_unique<KMeansTree>();
  Status s = tree->Build(points.data(), n, d, options_.tree, nullptr);
  if (!s.ok()) return s;
  tree_ = std::move(tree);
  SetTreeRows();
  ComputeSketches();
  return Status::Ok();
}

void Database::SetTreeRows() {
  tree_row_owners_.clear();
  tree_row_ranges_.clear();
  if (tree_ == nullptr) return;
  const Span<FrameRange> units =
      BySegments(options_) ? columns_.segments : columns_.intervals;
  const Span<int> permutation = tree_->permutation();
  tree_row_owners_.reserve(permutation.size());
  tree_row_ranges_.reserve(permutation.size());
  for (const int g : permutation) {
    tree_row_owners_.push_back(unit_owner_[g]);
    tree_row_ranges_.push_back(units[g]);
  }
}

int Database::sketch_floats() const {
  return kSketchFrames * options_.normalize.dims();
}

void Database::ComputeSketches() {
  const int d = options_.normalize.dims();
  owned_sketches_.assign(static_cast<size_t>(num_motions()) * sketch_floats(),
                         0.0f);
  for (int id = 0; id < num_motions(); ++id) {
    const MotionView m = motion(id);
    if (m.num_frames == 0) continue;
    ClipSketch(
        SeqView{m.features.data(), m.num_frames, d},
        owned_sketches_.data() + static_cast<size_t>(id) * sketch_floats());
  }
  sketches_ = Span<float>(owned_sketches_.data(), owned_sketches_.size());
  sketch_owner_.reset();
  BuildSketchBound();
}

void Database::BuildSketchBound() {
  std::vector<int> frames(num_motions());
  for (int id = 0; id < num_motions(); ++id) {
    frames[id] = extents_[id].num_frames;
  }
  sketch_bound_ = SketchBound::Build(sketches_.data(), num_motions(),
                                     options_.normalize.dims(),
                                     SketchBound::kDefaultRank, frames.data());
}

Status Database::SetSketches(Span<float> sketches,
                             std::shared_ptr<const void> owner,
                             bool build_bound) {
  const size_t want = static_cast<size_t>(num_motions()) * sketch_floats();
  if (sketches.size() != want) {
    return Status::Corruption(
        "clip sketches hold " + std::to_string(sketches.size()) +
        " floats, the motions need " + std::to_string(want));
  }
  owned_sketches_.clear();
  sketches_ = sketches;
  sketch_owner_ = std::move(owner);
  if (build_bound) {
    BuildSketchBound();
  } else {
    sketch_bound_.reset();
  }
  return Status::Ok();
}

Status Database::SetNeighbourRadii(std::vector<float> radii) {
  if (radii.empty()) {
    neighbour_radii_.clear();
    return Status::Ok();
  }
  const size_t want = static_cast<size_t>(num_motions()) * 2;
  if (radii.size() != want) {
    return Status::InvalidArgument(
        "neighbour radii hold " + std::to_string(radii.size()) +
        " floats, the motions need " + std::to_string(want));
  }
  for (size_t i = 0; i < radii.size(); ++i) {
    if (!std::isfinite(radii[i]) || radii[i] < 0) {
      return Status::InvalidArgument("neighbour radius of motion " +
                                     std::to_string(i / 2) +
                                     " is not a finite value >= 0");
    }
  }
  neighbour_radii_ = std::move(radii);
  return Status::Ok();
}

Status Database::SetTree(std::unique_ptr<KMeansTree> tree) {
  if (tree == nullptr || tree->empty()) {
    return Status::Corruption("no index tree");
  }
  if (tree->num_points() != total_units()) {
    return Status::Corruption(
        "tree holds " + std::to_string(tree->num_points()) +
        " units, the motions " + std::to_string(total_units()));
  }
  if (tree->dim() != options_.normalize.dims()) {
    return Status::Corruption("tree points have " +
                              std::to_string(tree->dim()) +
                              " floats, the descriptors " +
                              std::to_string(options_.normalize.dims()));
  }
  tree_ = std::move(tree);
  SetTreeRows();
  return Status::Ok();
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

}  // namespace kinematch
