// core/reconstruction.cc: see reconstruction.h.

#include "core/reconstruction.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace kinematch {

namespace {

constexpr float kZeroBone = 1e-6f;  // metres: below this a bone is zero-length

// Douglas-Peucker on a time series of `dims` floats per frame (frame i at
// x + i * stride): knots such that linear interpolation in time stays within
// eps (Euclidean, same time) of every frame. First 0, last n - 1.
void TimeSeriesKnots(const float* x, int n, int stride, int dims, double eps,
                     std::vector<int>* knots) {
  knots->clear();
  if (n <= 0) return;
  knots->push_back(0);
  if (n == 1) return;
  std::vector<std::pair<int, int>> stack = {{0, n - 1}};
  const double eps2 = eps * eps;
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    double worst = -1;
    int worst_i = -1;
    const float* xa = x + static_cast<size_t>(a) * stride;
    const float* xb = x + static_cast<size_t>(b) * stride;
    for (int i = a + 1; i < b; ++i) {
      const double w = static_cast<double>(i - a) / (b - a);
      const float* xi = x + static_cast<size_t>(i) * stride;
      double e2 = 0;
      for (int d = 0; d < dims; ++d) {
        const double e = xi[d] - (xa[d] + w * (xb[d] - xa[d]));
        e2 += e * e;
      }
      if (e2 > worst) {
        worst = e2;
        worst_i = i;
      }
    }
    if (worst_i >= 0 && worst > eps2) {
      stack.emplace_back(worst_i, b);
      stack.emplace_back(a, worst_i);
    } else {
      knots->push_back(b);
    }
  }
}

// Makes every field the decoder derives a function of the stored ones: the
// normal from its two angles (float), u and v from the normal (ArcBasis),
// the centre from the offset, R from r and the offset; the angles are
// rotated by the change of basis (zero unless the basis rule flipped).
void CanonicaliseArc(ArcFeature* arc) {
  if (!(arc->sphere_radius >= kZeroBone)) {
    *arc = ArcFeature();
    arc->sphere_radius = 0;
    arc->radius = 0;
    return;
  }
  const Eigen::Vector3f n0 = arc->normal;
  const float offset = n0.dot(arc->center);
  const float azimuth = std::atan2(n0.z(), n0.x());
  const float elevation = std::asin(std::clamp(n0.y(), -1.0f, 1.0f));
  const Eigen::Vector3f n(std::cos(elevation) * std::cos(azimuth), std::sin(elevation),
                          std::cos(elevation) * std::sin(azimuth));
  Eigen::Vector3f u, v;
  ArcBasis(n, &u, &v);
  const float phi = std::atan2(u.dot(arc->v), u.dot(arc->u));
  arc->normal = n;
  arc->u = u;
  arc->v = v;
  arc->center = offset * n;
  arc->radius = std::sqrt(std::max(arc->sphere_radius * arc->sphere_radius -
                                       offset * offset,
                                   0.0f));
  arc->theta_start -= phi;
  arc->theta_end -= phi;
  for (float& t : arc->knot_thetas) t -= phi;
}

size_t ArcFloats(const ArcFeature& arc) {
  if (arc.sphere_radius == 0) return 1;  // r = 0 marks a zero-length bone
  const size_t k = arc.knot_thetas.size();
  if (k == 0) return 4 + 2;  // theta_start, theta_end
  return 4 + k + (k >= 2 ? k - 2 : 0);
}

// Writes a free track's joint: linear interpolation between its knots, plus
// the reconstructed parent (if any).
void EvaluateFree(const FreeTrack& track, int parent, int num_joints, float* out) {
  const size_t k = track.frames.size();
  if (k == 0) return;
  auto write = [&](int f, const float* xa, const float* xb, float w) {
    float* p = out + (static_cast<size_t>(f) * num_joints + track.joint) * 3;
    const float* pp = parent >= 0 ? out + (static_cast<size_t>(f) * num_joints + parent) * 3
                                  : nullptr;
    for (int d = 0; d < 3; ++d) {
      p[d] = xa[d] + w * (xb[d] - xa[d]) + (pp != nullptr ? pp[d] : 0.0f);
    }
  };
  if (k == 1) {
    write(track.frames[0], &track.xyz[0], &track.xyz[0], 0.0f);
    return;
  }
  for (size_t i = 0; i + 1 < k; ++i) {
    const int a = track.frames[i];
    const int b = track.frames[i + 1];
    for (int f = (i == 0 ? a : a + 1); f <= b; ++f) {
      write(f, &track.xyz[3 * i], &track.xyz[3 * (i + 1)],
            b > a ? static_cast<float>(f - a) / (b - a) : 0.0f);
    }
  }
}

// Writes joint `joint` over `interval` from its arc and the (already
// reconstructed) parent.
void EvaluateArc(const ArcFeature& arc, const KineticInterval& interval, int joint,
                 int parent, int num_joints, float* out) {
  const int len = interval.length();
  const float denom = len > 1 ? static_cast<float>(len - 1) : 1.0f;
  for (int i = 0; i < len; ++i) {
    const size_t f = static_cast<size_t>(interval.start + i);
    const Eigen::Vector3f q =
        arc.sphere_radius == 0 ? Eigen::Vector3f::Zero() : arc.Evaluate(i / denom, len);
    const float* pp = out + (f * num_joints + parent) * 3;
    float* p = out + (f * num_joints + joint) * 3;
    for (int d = 0; d < 3; ++d) p[d] = pp[d] + q[d];
  }
}

}  // namespace

bool ReconstructionOptions::IsValid(std::string* error) const {
  if (!ki.IsValid(error)) return false;
  if (!(knot_tolerance >= 0) || !(root_tolerance >= 0) || !std::isfinite(knot_tolerance) ||
      !std::isfinite(root_tolerance) || !(rigid_tolerance >= 0) ||
      !std::isfinite(rigid_tolerance)) {
    if (error != nullptr) {
      *error = "knot_tolerance, root_tolerance and rigid_tolerance must be finite and >= 0";
    }
    return false;
  }
  return true;
}

size_t CompressedMotion::StoredFloats() const {
  size_t total = 0;
  for (const FreeTrack& r : free_tracks) {
    const size_t k = r.frames.size();
    total += 3 * k + (k >= 2 ? k - 2 : 0);
  }
  for (const KineticInterval& interval : intervals) {
    total += 1;  // its length
    for (const ArcFeature& arc : interval.arcs) total += ArcFloats(arc);
  }
  return total;
}

CompressedMotion CompressMotion(const Motion& motion,
                                const ReconstructionOptions& options,
                                CompressionStats* stats) {
  assert(options.IsValid(nullptr));
  const int num_joints = motion.num_joints();
  const int num_frames = motion.num_frames;
  assert(motion.positions.size() == static_cast<size_t>(num_frames) * num_joints * 3);
  CompressionStats local_stats;
  CompressedMotion out;
  out.skeleton = motion.skeleton;
  out.fps = motion.fps;
  out.num_frames = num_frames;
  const double knot_tol = options.knot_tolerance > 0 ? options.knot_tolerance : options.ki.tau;
  const double root_tol = options.root_tolerance > 0 ? options.root_tolerance : knot_tol;
  const std::vector<int>& parents = motion.skeleton.parents;

  // Joints with a parent and a constant bone length are arc tracks; roots
  // and joints whose distance to the parent varies (e.g. a BVH Hips under a
  // static root) are free tracks.
  std::vector<char> is_free(num_joints, 1);
  for (int j = 0; j < num_joints; ++j) {
    if (parents[j] < 0) continue;
    float lo = std::numeric_limits<float>::infinity(), hi = 0;
    for (int f = 0; f < num_frames; ++f) {
      const float len = (motion.joint(f, j) - motion.joint(f, parents[j])).norm();
      lo = std::min(lo, len);
      hi = std::max(hi, len);
    }
    is_free[j] = num_frames > 0 && hi - lo > options.rigid_tolerance;
    if (!is_free[j]) out.tracked_joints.push_back(j);
  }
  // Boundaries from the open-loop tracks (joint minus true parent).
  const int num_tracks = static_cast<int>(out.tracked_joints.size());
  std::vector<float> tracks(static_cast<size_t>(num_frames) * num_tracks * 3);
  for (int f = 0; f < num_frames; ++f) {
    const float* x = motion.frame(f);
    float* t = tracks.data() + static_cast<size_t>(f) * num_tracks * 3;
    for (int k = 0; k < num_tracks; ++k) {
      const int j = out.tracked_joints[k];
      for (int d = 0; d < 3; ++d) t[3 * k + d] = x[3 * j + d] - x[3 * parents[j] + d];
    }
  }
  KineticIntervalOptions ki = options.ki;
  ki.fit_arcs = false;
  out.intervals = SegmentKineticIntervals(tracks.data(), num_frames, num_tracks, ki,
                                          &local_stats.segmentation);
  for (KineticInterval& interval : out.intervals) interval.arcs.resize(num_tracks);

  // Joint by joint, parents first (parents[j] < j), each against the
  // reconstructed (closed loop) or true (open loop) parent.
  std::vector<float> rebuilt(static_cast<size_t>(num_frames) * num_joints * 3, 0.0f);
  std::vector<float> q;
  int track = 0;
  for (int j = 0; j < num_joints; ++j) {
    const int parent = parents[j];
    auto target = [&](int f, float* dst) {
      const float* x = motion.frame(f);
      const float* px = options.closed_loop
                            ? rebuilt.data() + static_cast<size_t>(f) * num_joints * 3
                            : x;
      for (int d = 0; d < 3; ++d) dst[d] = x[3 * j + d] - (parent >= 0 ? px[3 * parent + d] : 0.0f);
    };
    if (is_free[j]) {
      FreeTrack free_track;
      free_track.joint = j;
      q.resize(static_cast<size_t>(num_frames) * 3);
      for (int f = 0; f < num_frames; ++f) target(f, &q[3 * static_cast<size_t>(f)]);
      TimeSeriesKnots(q.data(), num_frames, 3, 3, root_tol, &free_track.frames);
      for (int f : free_track.frames) {
        free_track.xyz.insert(free_track.xyz.end(), &q[3 * static_cast<size_t>(f)],
                              &q[3 * static_cast<size_t>(f)] + 3);
      }
      EvaluateFree(free_track, parent, num_joints, rebuilt.data());
      local_stats.root_knots += static_cast<int>(free_track.frames.size());
      out.free_tracks.push_back(std::move(free_track));
      continue;
    }
    for (KineticInterval& interval : out.intervals) {
      const int len = interval.length();
      q.resize(static_cast<size_t>(len) * 3);
      for (int i = 0; i < len; ++i) target(interval.start + i, &q[3 * static_cast<size_t>(i)]);
      bool converged = true;
      ArcFeature& arc = interval.arcs[track];
      arc = FitArc(q.data(), len, 3, options.ki.refine_with_lm, &converged,
                   options.store_knots ? knot_tol : -1.0);
      if (options.ki.refine_with_lm && len >= 3) {
        ++local_stats.lm_refinements;
        if (!converged) ++local_stats.lm_not_converged;
      }
      CanonicaliseArc(&arc);
      ++local_stats.arcs;
      local_stats.knots += static_cast<int>(arc.knot_thetas.size());
      EvaluateArc(arc, interval, j, parent, num_joints, rebuilt.data());
    }
    ++track;
  }
  if (stats != nullptr) *stats = local_stats;
  return out;
}

Motion ReconstructMotion(const CompressedMotion& compressed) {
  Motion m;
  m.skeleton = compressed.skeleton;
  m.fps = compressed.fps;
  m.num_frames = compressed.num_frames;
  const int num_joints = m.num_joints();
  m.positions.assign(static_cast<size_t>(m.num_frames) * num_joints * 3, 0.0f);
  // Same order as CompressMotion: joint by joint, parents first.
  std::vector<int> free_of(num_joints, -1), track_of(num_joints, -1);
  for (size_t i = 0; i < compressed.free_tracks.size(); ++i) {
    free_of[compressed.free_tracks[i].joint] = static_cast<int>(i);
  }
  for (size_t k = 0; k < compressed.tracked_joints.size(); ++k) {
    track_of[compressed.tracked_joints[k]] = static_cast<int>(k);
  }
  for (int j = 0; j < num_joints; ++j) {
    const int parent = m.skeleton.parents[j];
    if (free_of[j] >= 0) {
      EvaluateFree(compressed.free_tracks[free_of[j]], parent, num_joints, m.positions.data());
    } else if (track_of[j] >= 0) {
      for (const KineticInterval& interval : compressed.intervals) {
        EvaluateArc(interval.arcs[track_of[j]], interval, j, parent, num_joints,
                    m.positions.data());
      }
    }
  }
  return m;
}

ReconstructionError MeasureError(const Motion& original, const Motion& reconstructed,
                                 size_t stored_floats) {
  ReconstructionError e;
  const size_t n = std::min(original.positions.size(), reconstructed.positions.size()) / 3;
  double sum = 0;
  for (size_t i = 0; i < n; ++i) {
    const float* a = &original.positions[3 * i];
    const float* b = &reconstructed.positions[3 * i];
    const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
    const double d = std::sqrt(dx * dx + dy * dy + dz * dz) * 100.0;
    sum += d;
    e.max_cm = std::max(e.max_cm, d);
  }
  e.mean_cm = n > 0 ? sum / n : 0.0;
  e.ratio = stored_floats > 0
                ? static_cast<double>(original.positions.size()) / stored_floats
                : 0.0;
  return e;
}

ReconstructionError EvaluateCompression(const Motion& motion,
                                        const ReconstructionOptions& options,
                                        size_t* stored_floats, CompressionStats* stats) {
  const CompressedMotion c = CompressMotion(motion, options, stats);
  const size_t stored = c.StoredFloats();
  if (stored_floats != nullptr) *stored_floats = stored;
  return MeasureError(motion, ReconstructMotion(c), stored);
}

KeyframeResult KeyframeBaseline(const Motion& motion, size_t float_budget) {
  KeyframeResult r;
  const int num_joints = motion.num_joints();
  const int num_frames = motion.num_frames;
  r.motion.skeleton = motion.skeleton;
  r.motion.fps = motion.fps;
  r.motion.num_frames = num_frames;
  r.motion.positions.assign(motion.positions.size(), 0.0f);
  if (num_frames <= 0 || num_joints <= 0) return r;
  const size_t per_key = static_cast<size_t>(num_joints) * 3;
  int keys = static_cast<int>(std::min<size_t>(float_budget / per_key, num_frames));
  keys = std::max(keys, std::min(2, num_frames));
  r.keyframes = keys;
  r.stored_floats = per_key * keys;
  auto key_frame = [&](int i) {
    return keys > 1 ? static_cast<int>(std::lround(static_cast<double>(i) * (num_frames - 1) /
                                                   (keys - 1)))
                    : 0;
  };
  for (int i = 0; i + 1 < keys || (keys == 1 && i == 0); ++i) {
    const int a = key_frame(i);
    const int b = keys > 1 ? key_frame(i + 1) : a;
    const float* xa = motion.frame(a);
    const float* xb = motion.frame(b);
    for (int f = (i == 0 ? a : a + 1); f <= b; ++f) {
      const float w = b > a ? static_cast<float>(f - a) / (b - a) : 0.0f;
      float* p = r.motion.positions.data() + static_cast<size_t>(f) * per_key;
      for (size_t d = 0; d < per_key; ++d) p[d] = xa[d] + w * (xb[d] - xa[d]);
    }
    if (keys == 1) break;
  }
  // Frames past the last key (only when keys == 1) hold the key pose.
  for (int f = key_frame(keys - 1) + 1; f < num_frames; ++f) {
    std::copy(motion.frame(0), motion.frame(0) + per_key,
              r.motion.positions.data() + static_cast<size_t>(f) * per_key);
  }
  r.error = MeasureError(motion, r.motion, r.stored_floats);
  return r;
}

}  // namespace kinematch
