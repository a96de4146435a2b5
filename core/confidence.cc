// core/confidence.cc: see confidence.h.

#include "core/confidence.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <thread>
#include <utility>

#include "core/database.h"

namespace kinematch {
namespace {

// The error when `spread_floor` cannot score (Score): negative or not
// finite (0 is a version-1 calibration's, raw distances). `error` makes it
// from `message`: InvalidArgument for a caller's argument, Corruption for
// a file's field. OK otherwise.
Status CheckSpreadFloor(float spread_floor, Status (*error)(std::string),
                        const char* message) {
  if (spread_floor >= 0 && std::isfinite(spread_floor)) return Status::Ok();
  return error(message);
}

}  // namespace

bool CalibrationOptions::IsValid(std::string* error) const {
  if (samples < 2 || quantiles < 2) {
    *error = "calibration samples and quantiles must be >= 2";
    return false;
  }
  if (!(min_seconds > 0) || !(max_seconds >= min_seconds) ||
      !std::isfinite(max_seconds)) {
    *error = "calibration window lengths must satisfy 0 < min <= max";
    return false;
  }
  if (threads < 1) {
    *error = "calibration threads must be >= 1";
    return false;
  }
  if (!(spread_floor > 0) || !std::isfinite(spread_floor)) {
    *error = "calibration spread floor must be finite and > 0";
    return false;
  }
  return search.IsValid(error);
}

StatusOr<ConfidenceCalibration> ConfidenceCalibration::FromSample(
    std::vector<float> distances, int quantiles, uint64_t seed,
    float spread_floor) {
  if (Status s = CheckSpreadFloor(
          spread_floor, Status::InvalidArgument,
          "a confidence calibration's spread floor must be finite and >= 0");
      !s.ok()) {
    return s;
  }
  distances.erase(std::remove_if(distances.begin(), distances.end(),
                                 [](float d) { return !std::isfinite(d); }),
                  distances.end());
  if (distances.size() < 2 || quantiles < 2) {
    return Status::InvalidArgument(
        "a confidence calibration needs >= 2 null distances and >= 2 "
        "quantiles, got " +
        std::to_string(distances.size()) + " and " + std::to_string(quantiles));
  }
  std::sort(distances.begin(), distances.end());
  const size_t n = distances.size();
  std::vector<float> q(quantiles);
  for (int k = 0; k < quantiles; ++k) {
    // Linear interpolation between order statistics (Hyndman & Fan type 7).
    const double h = static_cast<double>(n - 1) * k / (quantiles - 1);
    const size_t lo = std::min(n - 1, static_cast<size_t>(h));
    const size_t hi = std::min(n - 1, lo + 1);
    const double t = h - static_cast<double>(lo);
    q[k] = static_cast<float>(distances[lo] +
                              t * (static_cast<double>(distances[hi]) -
                                   static_cast<double>(distances[lo])));
  }
  // Rounding may not break the order.
  for (int k = 1; k < quantiles; ++k) q[k] = std::max(q[k], q[k - 1]);
  q[0] = std::max(q[0], 0.0f);
  for (int k = 1; k < quantiles; ++k) q[k] = std::max(q[k], q[k - 1]);
  return FromQuantiles(std::move(q), static_cast<uint32_t>(n), seed,
                       spread_floor);
}

StatusOr<ConfidenceCalibration> ConfidenceCalibration::FromQuantiles(
    std::vector<float> quantiles, uint32_t samples, uint64_t seed,
    float spread_floor) {
  if (Status s = CheckSpreadFloor(
          spread_floor, Status::Corruption,
          "confidence calibration spread floor is negative or not finite");
      !s.ok()) {
    return s;
  }
  if (quantiles.size() < 2) {
    return Status::Corruption("confidence calibration has " +
                              std::to_string(quantiles.size()) +
                              " quantiles (at least 2)");
  }
  for (size_t k = 0; k < quantiles.size(); ++k) {
    const float v = quantiles[k];
    if (!std::isfinite(v) || v < 0 || (k > 0 && v < quantiles[k - 1])) {
      return Status::Corruption(
          "confidence calibration quantile " + std::to_string(k) +
          " is negative, not finite or below the previous one");
    }
  }
  ConfidenceCalibration c;
  c.quantiles_ = std::move(quantiles);
  c.samples_ = samples;
  c.seed_ = seed;
  c.spread_floor_ = spread_floor;
  return c;
}

float QuerySpread(SeqView frames, std::vector<double>* sums) {
  if (frames.length <= 0 || frames.dims <= 0) return 0.0f;
  sums->assign(frames.dims, 0.0);
  double squares = 0;
  for (int f = 0; f < frames.length; ++f) {
    const float* x = frames.frame(f);
    for (int j = 0; j < frames.dims; ++j) {
      (*sums)[j] += x[j];
      squares += static_cast<double>(x[j]) * x[j];
    }
  }
  // mean |x|^2 - |mean x|^2, in double: the mean squared distance to the
  // mean frame.
  double mean_norm = 0;
  for (double v : *sums) mean_norm += (v / frames.length) * (v / frames.length);
  return static_cast<float>(std::max(0.0, squares / frames.length - mean_norm));
}

float ConfidenceCalibration::Confidence(float distance) const {
  if (std::isnan(distance)) return 0.0f;
  const std::vector<float>& q = quantiles_;
  if (q.size() < 2) return kConfidenceUnknown;
  if (distance <= 0) return 1.0f;
  if (distance >= q.back()) return 0.0f;  // none of the null lies above
  if (distance <= q.front()) return 1.0f;
  // q[i - 1] <= distance < q[i], so q[i] > q[i - 1].
  const size_t i = std::upper_bound(q.begin(), q.end(), distance) - q.begin();
  const double t = (static_cast<double>(distance) - q[i - 1]) /
                   (static_cast<double>(q[i]) - q[i - 1]);
  const double below = (static_cast<double>(i - 1) + t) / (q.size() - 1);
  return std::clamp(static_cast<float>(1.0 - below), 0.0f, 1.0f);
}

namespace {

// SplitMix64 (Steele, Lea & Flood): the same stream on every platform, which
// <random>'s distributions do not promise.
uint64_t SplitMix64(uint64_t* state) {
  uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
double Uniform01(uint64_t* state) {  // [0, 1)
  return static_cast<double>(SplitMix64(state) >> 11) * 0x1.0p-53;
}
int UniformInt(uint64_t* state, int n) {  // [0, n)
  return std::min(n - 1, static_cast<int>(Uniform01(state) * n));
}

// One query window cut from a database motion, owning its shifted ranges.
struct Window {
  std::vector<FrameRange> intervals, segments;
  std::vector<float> segment_descriptors;
  MotionView view;
};

// Frames [intervals[i0].start, intervals[i1 - 1].end) of `m`, its intervals
// i0..i1-1 and the segments overlapping them (clipped), local to the window.
void CutWindow(const MotionView& m, int i0, int i1, Window* w) {
  const int a = m.intervals[i0].start, b = m.intervals[i1 - 1].end;
  const size_t d = static_cast<size_t>(m.dims);
  const size_t sf = static_cast<size_t>(m.num_tracks) * kArcSamples * 3;
  w->intervals.clear();
  for (int i = i0; i < i1; ++i) {
    w->intervals.push_back({m.intervals[i].start - a, m.intervals[i].end - a});
  }
  w->segments.clear();
  w->segment_descriptors.clear();
  for (int s = 0; s < m.num_segments(); ++s) {
    const FrameRange r = m.segments[s];
    if (r.end <= a || r.start >= b) continue;
    w->segments.push_back({std::max(r.start, a) - a, std::min(r.end, b) - a});
    const float* desc = m.segment_descriptors.data() + s * d;
    w->segment_descriptors.insert(w->segment_descriptors.end(), desc, desc + d);
  }
  MotionView& v = w->view;
  v = m;
  v.num_frames = b - a;
  v.features = m.features.subspan(a * d, (b - a) * d);
  v.intervals = Span<FrameRange>(w->intervals.data(), w->intervals.size());
  v.interval_means = m.interval_means.subspan(i0 * d, (i1 - i0) * d);
  v.interval_derivs = m.interval_derivs.empty()
                          ? Span<float>()
                          : m.interval_derivs.subspan(i0 * d, (i1 - i0) * d);
  v.interval_samples = m.interval_samples.subspan(i0 * sf, (i1 - i0) * sf);
  v.segments = Span<FrameRange>(w->segments.data(), w->segments.size());
  v.segment_descriptors =
      Span<float>(w->segment_descriptors.data(), w->segment_descriptors.size());
}

}  // namespace

StatusOr<ConfidenceCalibration> CalibrateConfidence(
    const Database& db, const CalibrationOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) return Status::InvalidArgument(error);
  // Motions a window can come from: two or more kinetic intervals (level 1
  // needs several) and a segment (the tree's unit), grouped by label (in
  // first-seen order); a window draws a label, then a motion of it, so that
  // a library's large classes or sources do not make up the whole null.
  std::vector<std::vector<int>> groups;
  {
    std::map<std::string, size_t> group_of;
    for (int id = 0; id < db.num_motions(); ++id) {
      const MotionView m = db.motion(id);
      if (m.num_intervals() < 2 || m.num_segments() < 1) continue;
      auto [it, added] = group_of.emplace(db.info(id).label, groups.size());
      if (added) groups.emplace_back();
      groups[it->second].push_back(id);
    }
  }
  if (groups.empty()) {
    return Status::InvalidArgument(
        "no motion with two kinetic intervals to calibrate confidence on");
  }
  // A window's search skips its own motion and any motion of the same name
  // (none for an empty name), and its label.
  std::map<std::string, std::vector<int>> ids_named;
  for (int id = 0; id < db.num_motions(); ++id) {
    if (!db.info(id).name.empty()) ids_named[db.info(id).name].push_back(id);
  }
  const std::vector<int> no_ids;
  const double fps = db.options().normalize.fps;
  std::vector<float> top(o.samples, std::numeric_limits<float>::quiet_NaN());
  std::atomic<int> next{0};
  auto worker = [&] {
    SearchScratch scratch;
    std::vector<Hit> hits;
    std::vector<double> sums;
    Window w;
    SearchOptions so = o.search;
    so.min_confidence = 0;
    for (int i = next.fetch_add(1); i < o.samples; i = next.fetch_add(1)) {
      // Sample i draws from its own stream: the same windows whatever the
      // number of threads.
      uint64_t state = o.seed ^ (0xd1b54a32d192ed03ull * (i + 1));
      const std::vector<int>& group = groups[UniformInt(&state, groups.size())];
      const int id = group[UniformInt(&state, group.size())];
      const MotionView m = db.motion(id);
      const double seconds =
          o.min_seconds + (o.max_seconds - o.min_seconds) * Uniform01(&state);
      const int frames = std::max(1, static_cast<int>(seconds * fps));
      const int n = m.num_intervals();
      int i0 = 0, i1 = n;
      if (m.num_frames > frames) {
        // A window of about `frames` frames from a uniform start, cut at
        // interval boundaries, at least two intervals.
        const int start = UniformInt(&state, m.num_frames - frames + 1);
        while (i0 < n - 2 && m.intervals[i0].end <= start) ++i0;
        i1 = i0 + 2;
        while (i1 < n &&
               m.intervals[i1].end - m.intervals[i0].start <= frames) {
          ++i1;
        }
      }
      CutWindow(m, i0, i1, &w);
      const auto named = ids_named.find(db.info(id).name);
      so.exclude_motions = named != ids_named.end() ? named->second : no_ids;
      so.exclude_label = db.info(id).label;
      db.Search(w.view, so, &scratch, nullptr, &hits);
      if (hits.empty()) continue;
      // The score a query of this window would be given (see Score()).
      const float spread = QuerySpread(
          SeqView{w.view.features.data(), w.view.num_frames, w.view.dims},
          &sums);
      // Hits rank by score (hub-corrected, SearchOptions::hub_weight; never
      // below half the distance, so >= 0 as stored quantiles must be).
      top[i] = hits[0].score / (spread + o.spread_floor);
    }
  };
  const int threads = std::min(o.threads, o.samples);
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  StatusOr<ConfidenceCalibration> c = ConfidenceCalibration::FromSample(
      std::move(top), o.quantiles, o.seed, o.spread_floor);
  if (!c.ok()) {
    return Status::InvalidArgument(
        "cannot calibrate confidence: too few windows found an unrelated "
        "motion (" +
        c.status().ToString() + ")");
  }
  return c;
}

}  // namespace kinematch
