// core/analysis.cc: see analysis.h.

#include "core/analysis.h"

#include <time.h>

#include <algorithm>
#include <cassert>
#include <cmath>

namespace kinematch {

bool DatabaseOptions::IsValid(std::string* error) const {
  if (!normalize.IsValid(error)) return false;
  if (!ki.IsValid(error)) return false;
  if (!(interval_max_seconds >= 0) || !std::isfinite(interval_max_seconds)) {
    *error = "interval maximum length must be >= 0 seconds";
    return false;
  }
  if (!(segment_min_seconds >= 0) || !std::isfinite(segment_min_seconds)) {
    *error = "segment minimum length must be >= 0 seconds";
    return false;
  }
  if (!EffectiveSegmenterOptions(*this).IsValid(error)) {
    *error = "segmenter: " + *error;
    return false;
  }
  if (!tree.IsValid(error)) {
    *error = "tree: " + *error;
    return false;
  }
  return true;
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

// This thread's CPU time in seconds (steps of a parallel build add up).
double ThreadSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

}  // namespace

GaussianSegmenterOptions EffectiveSegmenterOptions(const DatabaseOptions& o) {
  GaussianSegmenterOptions g = o.segmenter;
  g.min_frames = std::max(
      1,
      static_cast<int>(std::lround(o.segment_min_seconds * o.normalize.fps)));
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
                             const DatabaseOptions& options,
                             AnalysisTimes* times, const ShareFn& share) {
  AnalysisTimes local;
  if (times == nullptr) times = &local;
  AnalyzedMotion out;
  double t0 = ThreadSeconds();
  out.seq = NormalizeMotion(motion, options.normalize);
  double t1 = ThreadSeconds();
  times->normalize += t1 - t0;
  const int n = out.seq.num_frames;
  if (n == 0) return out;
  out.intervals =
      SegmentKineticIntervals(out.seq.tracks.data(), n, out.seq.num_tracks,
                              EffectiveKiOptions(options), nullptr, share);
  t0 = ThreadSeconds();
  times->ki += t0 - t1;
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
  t1 = ThreadSeconds();
  times->gaussian += t1 - t0;
  ComputeSummaries(&out);
  times->summaries += ThreadSeconds() - t1;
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
  v.derivs = m.interval_derivs.empty()
                 ? nullptr
                 : m.interval_derivs.data() + static_cast<size_t>(a) * m.dims;
  return v;
}

IntervalView AllIntervalsOf(const AnalyzedMotion& m) {
  return IntervalsOf(ViewOf(m), 0, m.num_intervals());
}

}  // namespace kinematch
