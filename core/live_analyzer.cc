// core/live_analyzer.cc
#include "core/live_analyzer.h"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace kinematch {

bool LiveAnalyzerOptions::IsValid(std::string* error) const {
  if (!analysis.IsValid(error)) return false;
  if (!std::isfinite(window_seconds) || window_seconds > kMaxWindowSeconds) {
    if (error) *error = "window_seconds must be finite and at most 3600";
    return false;
  }
  if (!std::isfinite(history_seconds) || history_seconds < 0 ||
      history_seconds > kMaxWindowSeconds) {
    if (error) *error = "history_seconds must be in [0, 3600]";
    return false;
  }
  return true;
}

// The segmenters take their options from the same EffectiveKiOptions /
// EffectiveSegmenterOptions as AnalyzeMotion(), so live and batch agree.
LiveAnalyzer::LiveAnalyzer(const LiveAnalyzerOptions& options,
                           double source_fps)
    : options_(options),
      source_fps_(source_fps),
      dims_(options.analysis.normalize.dims()),
      num_tracks_(options.analysis.normalize.num_joints()),
      window_frames_(options.window_seconds > 0
                         ? std::max(1, static_cast<int>(std::lround(
                                           options.window_seconds *
                                           options.analysis.normalize.fps)))
                         : 0),
      history_frames_(
          window_frames_ > 0
              ? std::max(window_frames_, static_cast<int>(std::lround(
                                             options.history_seconds *
                                             options.analysis.normalize.fps)))
              : 0),
      normalizer_(options.analysis.normalize, source_fps),
      ki_(options.analysis.normalize.num_joints(),
          EffectiveKiOptions(options.analysis)),
      gs_(3, EffectiveSegmenterOptions(options.analysis)),
      gs_min_frames_(EffectiveSegmenterOptions(options.analysis).min_frames) {
  if (history_frames_ > 0) {
    // Two histories plus slack: compaction happens at most every history.
    const size_t cap = static_cast<size_t>(2 * history_frames_ + 64);
    features_.reserve(cap * dims_);
    tracks_.reserve(cap * num_tracks_ * 3);
  }
}

const float* LiveAnalyzer::feature(int abs_frame) const {
  return features_.data() + static_cast<size_t>(abs_frame - base_) * dims_;
}

const float* LiveAnalyzer::track(int abs_frame) const {
  return tracks_.data() +
         static_cast<size_t>(abs_frame - base_) * num_tracks_ * 3;
}

int64_t LiveAnalyzer::SourceFrame(int feature_frame) const {
  const double fps = options_.analysis.normalize.fps;
  return static_cast<int64_t>(
      std::floor(feature_frame * source_fps_ / fps + 1e-9));
}

void LiveAnalyzer::Drain() {
  while (ki_.PopInterval(&scratch_interval_)) {
    ki_open_start_ = scratch_interval_.end;
    intervals_.push_back(std::move(scratch_interval_));
    scratch_interval_ = KineticInterval();
    ++intervals_closed_;
  }
  while (gs_.PopSegment(&scratch_segment_)) {
    gs_open_start_ = scratch_segment_.end;
    segments_.push_back(
        FrameRange{scratch_segment_.start, scratch_segment_.end});
    ++segments_closed_;
  }
}

int LiveAnalyzer::AddFrame(const float* body) {
  const int before = intervals_closed_;
  const int first_new = normalizer_.frames_out();
  const int added = normalizer_.Push(body, &features_, &tracks_);
  for (int i = 0; i < added; ++i) {
    const int f = first_new + i;
    ki_.AddFrame(track(f));
    FeatureCentroid(feature(f), num_tracks_, centroid_);
    gs_.AddFrame(centroid_);
    Drain();
  }
  if (history_frames_ > 0 &&
      normalizer_.frames_out() - base_ > 2 * history_frames_ + 32) {
    Compact();
  }
  return intervals_closed_ - before;
}

void LiveAnalyzer::Finish() {
  ki_.Finish();
  gs_.Finish();
  Drain();
}

void LiveAnalyzer::Compact() {
  // Keep the last history (at least a window) plus the open runs (a provisional
  // tail interval or segment may start before the window; BuildWindow clips
  // them to it).
  const int now = normalizer_.frames_out();
  const int keep_from = std::max(base_, now - history_frames_ - 16);
  const int drop = keep_from - base_;
  if (drop <= 0) return;
  features_.erase(features_.begin(),
                  features_.begin() + static_cast<size_t>(drop) * dims_);
  tracks_.erase(tracks_.begin(),
                tracks_.begin() + static_cast<size_t>(drop) * num_tracks_ * 3);
  base_ = keep_from;
  while (!intervals_.empty() && intervals_.front().start < base_) {
    intervals_.pop_front();
  }
  // A vector, not a deque: erasing from the front keeps its capacity, so a
  // segment close never allocates a new block once warm.
  size_t gone = 0;
  while (gone < segments_.size() && segments_[gone].end <= base_) ++gone;
  segments_.erase(segments_.begin(), segments_.begin() + gone);
}

int LiveAnalyzer::FixedWindowTarget() const {
  const int now = normalizer_.frames_out();
  return window_frames_ > 0 ? std::max(base_, now - window_frames_) : base_;
}

bool LiveAnalyzer::BuildWindow(AnalyzedMotion* out, int min_frames) const {
  const int target = FixedWindowTarget();
  // Window start: the first closed interval beginning inside the window.
  size_t first_iv = intervals_.size();
  for (size_t i = 0; i < intervals_.size(); ++i) {
    if (intervals_[i].start >= target) {
      first_iv = i;
      break;
    }
  }
  int w0 = first_iv < intervals_.size() ? intervals_[first_iv].start
                                        : std::max(target, ki_open_start_);
  w0 = std::max(w0, base_);
  return BuildWindowAt(w0, first_iv, /*head_end=*/w0, out, min_frames);
}

int LiveAnalyzer::FixedWindowStart() const {
  const int target = FixedWindowTarget();
  for (const KineticInterval& iv : intervals_) {
    if (iv.start >= target) return std::max(iv.start, base_);
  }
  return std::max(std::max(target, ki_open_start_), base_);
}

void LiveAnalyzer::Boundaries(int lo, int hi, bool kinetic, bool gaussian,
                              std::vector<int>* out) const {
  out->clear();
  lo = std::max(lo, base_);
  auto add = [&](int f) {
    if (f >= lo && f <= hi) out->push_back(f);
  };
  if (kinetic) {
    for (const KineticInterval& iv : intervals_) add(iv.start);
    add(ki_open_start_);
  }
  if (gaussian) {
    for (const FrameRange& r : segments_) add(r.start);
    add(gs_open_start_);
  }
  std::sort(out->begin(), out->end());
  out->erase(std::unique(out->begin(), out->end()), out->end());
}

int LiveAnalyzer::HistoryStart() const {
  const int now = normalizer_.frames_out();
  return history_frames_ > 0 ? std::max(base_, now - history_frames_) : base_;
}

int LiveAnalyzer::SnapStart(int start) const {
  const int now = normalizer_.frames_out();
  int w0 = std::min(std::max(start, HistoryStart()), now);
  const int min_iv = std::max(1, options_.analysis.ki.min_frames);
  for (const KineticInterval& iv : intervals_) {
    if (iv.end <= w0 || iv.start >= w0) continue;
    // w0 cuts this closed interval: keep its part as a head interval when it
    // is long enough to fit, else start at the interval's end.
    if (iv.end - w0 < min_iv) w0 = iv.end;
    break;
  }
  return w0;
}

bool LiveAnalyzer::BuildWindowFrom(int start, AnalyzedMotion* out,
                                   int min_frames) const {
  const int w0 = SnapStart(start);
  size_t first_iv = intervals_.size();
  int head_end = w0;
  for (size_t i = 0; i < intervals_.size(); ++i) {
    if (intervals_[i].start >= w0) {
      first_iv = i;
      break;
    }
    if (intervals_[i].end > w0) head_end = intervals_[i].end;
  }
  return BuildWindowAt(w0, first_iv, head_end, out, min_frames);
}

bool LiveAnalyzer::BuildWindowAt(int w0, size_t first_iv, int head_end,
                                 AnalyzedMotion* out, int min_frames) const {
  const int now = normalizer_.frames_out();
  const int n = now - w0;
  if (n < std::max(1, min_frames)) return false;

  const int tail_start = std::max(ki_open_start_, w0);
  const int tail_len = now - tail_start;
  const bool tail_interval =
      tail_len >= std::max(1, options_.analysis.ki.min_frames);
  const bool head_interval = head_end > w0;
  const size_t closed = intervals_.size() - first_iv;
  if (closed == 0 && !tail_interval && !head_interval) return false;

  // Features and tracks.
  FeatureSequence& s = out->seq;
  s.fps = options_.analysis.normalize.fps;
  s.num_frames = n;
  s.dims = dims_;
  s.num_tracks = num_tracks_;
  s.body_size = normalizer_.body_size();
  s.source_fps = source_fps_;
  s.features.assign(feature(w0), feature(w0) + static_cast<size_t>(n) * dims_);
  s.tracks.assign(track(w0),
                  track(w0) + static_cast<size_t>(n) * num_tracks_ * 3);

  // Intervals: the head (the part of a closed interval the window cuts,
  // BuildWindowFrom only), the whole closed ones, then the provisional tail.
  const size_t h = head_interval ? 1 : 0;
  out->intervals.resize(h + closed + (tail_interval ? 1 : 0));
  if (head_interval) {
    KineticInterval& t = out->intervals.front();
    t.start = 0;
    t.end = head_end - w0;
    FitOpenArcs(w0, head_end - w0, &t);
  }
  for (size_t i = 0; i < closed; ++i) {
    KineticInterval& dst = out->intervals[h + i];
    dst = intervals_[first_iv + i];
    dst.start -= w0;
    dst.end -= w0;
  }
  if (tail_interval) {
    KineticInterval& t = out->intervals.back();
    t.start = tail_start - w0;
    t.end = now - w0;
    FitOpenArcs(tail_start, tail_len, &t);
  }

  // Segments overlapping the window, clipped to its start, plus the open one.
  out->segments.clear();
  for (const FrameRange& r : segments_) {
    if (r.end <= w0) continue;
    out->segments.push_back(FrameRange{std::max(r.start, w0) - w0, r.end - w0});
  }
  const int seg_tail = std::max(gs_open_start_, w0);
  if (now - seg_tail > 0 &&
      (now - seg_tail >= gs_min_frames_ || out->segments.empty())) {
    out->segments.push_back(FrameRange{seg_tail - w0, now - w0});
  }
  ComputeSummaries(out);
  last_window_start_ = w0;
  last_window_end_ = now;
  return true;
}

void LiveAnalyzer::FitOpenArcs(int from, int len, KineticInterval* t) const {
  t->arcs.resize(num_tracks_);
  if (!options_.analysis.ki.fit_arcs) return;
  for (int j = 0; j < num_tracks_; ++j) {
    t->arcs[j] = FitArc(track(from) + 3 * j, len, num_tracks_ * 3,
                        /*refine_with_lm=*/false, nullptr,
                        /*knot_tolerance=*/-1.0);
  }
}

}  // namespace kinematch
