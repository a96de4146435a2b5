// core/live_analyzer.h: the per-session incremental analysis of the live
// service (paper steps 1-2 and 4, one frame at a time).
//
// Body frames arrive one by one (kBodyJointCount x 3 floats, global metres,
// Y up, at source_fps). Each goes through the same stages AnalyzeMotion()
// runs over a whole motion, in the same order and with the same options:
//   FrameNormalizer -> normalised feature + track frames (resampled)
//   KineticIntervalSegmenter on the tracks  -> closed kinetic intervals
//   GaussianSegmenter on the feature-joint centroid -> closed segments
// so on the same frames, with Finish(), the incremental result equals
// AnalyzeMotion() bit for bit (tests/core/live_analyzer_test.cc checks it).
//
// The sliding window: BuildWindow() writes the last `window_seconds` as an
// AnalyzedMotion ready for Database::Search():
//   - the window starts at the first closed kinetic interval that begins
//     inside the last window_seconds (so every interval in it is whole);
//     before any interval has closed there, at the open run's start (clipped
//     to the window);
//   - intervals: the closed intervals from there on, plus the open tail
//     (frames since the last closed interval) as a provisional interval when
//     it has at least ki.min_frames frames: its arcs are fitted in closed
//     form (FitArc without LM refinement or knots), bounded work;
//   - segments: closed Gaussian segments overlapping the window (clipped to
//     its start), plus the open segment when it has at least the segment
//     minimum length (or when there is no other segment);
//   - summaries via ComputeSummaries().
// Frame numbers in the window start at 0; window_start() gives the absolute
// feature frame of that 0, and SourceFrame() maps to the session's source
// frames.
//
// Shorter windows (docs/design.md "Live windows that start where the motion
// starts"): BuildWindowFrom(start) builds the window [start, now) instead,
// start clamped into the sliding window. Where start cuts a closed interval,
// the cut part is a head interval fitted in closed form like the tail (or,
// when shorter than ki.min_frames, the window starts at that interval's
// end instead; SnapStart() says where). Boundaries() lists the candidate
// starts: where the held kinetic intervals and Gaussian segments begin,
// closed and open ones. history_seconds lets such a window reach further
// back than the sliding window.
//
// Memory: with window_seconds > 0 the analyser keeps about two windows of
// feature frames and compacts in place, so a long session runs in bounded
// memory and, once warm, a frame allocates nothing (interval closes allocate
// their arcs). window_seconds <= 0 keeps everything (tests, batch checks).
//
// Thread safety: not thread-safe; one LiveAnalyzer per session. BuildWindow
// is const and writes only into *out.

#ifndef KINEMATCH_CORE_LIVE_ANALYZER_H_
#define KINEMATCH_CORE_LIVE_ANALYZER_H_

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "core/analysis.h"
#include "core/features.h"
#include "core/gaussian_segmenter.h"
#include "core/kinetic_interval.h"

namespace kinematch {

// Longest sliding window, seconds (it sizes the frames an analyser holds).
inline constexpr double kMaxWindowSeconds = 3600;

struct LiveAnalyzerOptions {
  // Must be the options the index was built with (Database::options()), so
  // live queries are analysed exactly as the database motions were.
  DatabaseOptions analysis;
  // Length of the sliding window, seconds; <= 0 keeps the whole stream.
  double window_seconds = 4.0;
  // Frames held for BuildWindowFrom, seconds: a window may start up to
  // max(window_seconds, history_seconds) back (the live anchored window of
  // a long motion, stream/live_matcher.h). BuildWindow is unchanged.
  double history_seconds = 0;

  bool IsValid(std::string* error) const;
};

class LiveAnalyzer {
 public:
  // REQUIRES: options.IsValid(), source_fps in [kMinSourceFps,
  // kMaxSourceFps] (core/motion.h; the session manager drops other rates).
  // Within those bounds one AddFrame() normalises at most 1000 feature
  // frames, and memory is about two windows (see above).
  LiveAnalyzer(const LiveAnalyzerOptions& options, double source_fps);
  LiveAnalyzer(const LiveAnalyzer&) = delete;
  LiveAnalyzer& operator=(const LiveAnalyzer&) = delete;

  // One body frame (kBodyJointCount x 3 finite floats). Returns the number of
  // kinetic intervals that closed on this frame (usually 0 or 1).
  int AddFrame(const float* body);
  // End of stream: closes the open interval and segment.
  void Finish();

  // The sliding window as a query. Returns false (and leaves *out alone)
  // while the window has fewer than `min_frames` feature frames or no
  // interval at all. *out's storage is reused between calls.
  bool BuildWindow(AnalyzedMotion* out, int min_frames = 1) const;

  // The window [SnapStart(start), now) as a query (see above); false, *out
  // alone, as BuildWindow. window_start() then gives SnapStart(start).
  bool BuildWindowFrom(int start, AnalyzedMotion* out,
                       int min_frames = 1) const;
  // Where BuildWindowFrom(start) starts: start clamped to the held history
  // (HistoryStart()) and to now, moved to the end of a closed interval it
  // would cut too short.
  int SnapStart(int start) const;
  // The earliest start BuildWindowFrom takes: now - max(window_seconds,
  // history_seconds), at least the first held frame.
  int HistoryStart() const;
  // Where BuildWindow() starts now (absolute feature frame).
  int FixedWindowStart() const;
  // Starts of kinetic intervals (kinetic) and Gaussian segments (gaussian),
  // closed and open, within [lo, hi] and the held frames: absolute feature
  // frames, ascending, distinct. *out is cleared first.
  void Boundaries(int lo, int hi, bool kinetic, bool gaussian,
                  std::vector<int>* out) const;

  // Absolute feature frame of the last BuildWindow()'s frame 0, and its end.
  int window_start() const { return last_window_start_; }
  int window_end() const { return last_window_end_; }
  // Feature frame (absolute) -> source frame index since the analyser began.
  int64_t SourceFrame(int feature_frame) const;

  int source_frames() const { return normalizer_.frames_in(); }
  int feature_frames() const { return normalizer_.frames_out(); }
  int intervals_closed() const { return intervals_closed_; }
  int segments_closed() const { return segments_closed_; }
  double source_fps() const { return source_fps_; }
  const LiveAnalyzerOptions& options() const { return options_; }

  // Every closed interval / segment still held (absolute frame numbers);
  // with window_seconds <= 0, all of them (used by the batch checks).
  const std::deque<KineticInterval>& intervals() const { return intervals_; }
  const std::vector<FrameRange>& segments() const { return segments_; }
  // Feature frames held: [held_start(), feature_frames()).
  int held_start() const { return base_; }
  const float* feature(int abs_frame) const;
  const float* track(int abs_frame) const;

 private:
  void Drain();
  void Compact();
  // now - window (at least the first held frame): the sliding window's start
  // before it is moved to an interval boundary.
  int FixedWindowTarget() const;
  // The window [w0, now): closed intervals from first_iv on, a head interval
  // [w0, head_end) when head_end > w0, the provisional tail.
  bool BuildWindowAt(int w0, size_t first_iv, int head_end, AnalyzedMotion* out,
                     int min_frames) const;
  // Closed-form arcs (no LM, no knots) of frames [from, from + len).
  void FitOpenArcs(int from, int len, KineticInterval* t) const;

  const LiveAnalyzerOptions options_;
  const double source_fps_;
  const int dims_;
  const int num_tracks_;
  const int window_frames_;   // 0 = unbounded
  const int history_frames_;  // >= window_frames_; 0 = unbounded
  FrameNormalizer normalizer_;
  KineticIntervalSegmenter ki_;
  GaussianSegmenter gs_;
  int gs_min_frames_;

  int base_ = 0;                 // absolute index of features_[0]
  std::vector<float> features_;  // held frames x dims
  std::vector<float> tracks_;    // held frames x num_tracks x 3
  float centroid_[3] = {0, 0, 0};
  std::deque<KineticInterval> intervals_;
  std::vector<FrameRange> segments_;
  int ki_open_start_ = 0;  // end of the last closed interval
  int gs_open_start_ = 0;  // end of the last closed segment
  int intervals_closed_ = 0;
  int segments_closed_ = 0;
  KineticInterval scratch_interval_;
  GaussianSegment scratch_segment_;
  mutable int last_window_start_ = 0;
  mutable int last_window_end_ = 0;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_LIVE_ANALYZER_H_
