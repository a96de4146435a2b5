// core/reconstruction.cc: see reconstruction.h.

#include "core/reconstruction.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "core/douglas_peucker.h"

namespace kinematch {

namespace {

constexpr float kZeroBone = 1e-6f;  // metres: below this a bone is zero-length

// Douglas-Peucker on a time series of `dims` floats per frame (frame i at
// x + i * stride): knots such that linear interpolation in time stays within
// eps (Euclidean, same time) of every frame. First 0, last n - 1.
void TimeSeriesKnots(const float* x, int n, int stride, int dims, double eps,
                     std::vector<int>* knots) {
  // The squared distance of frame i from the chord's point at its time.
  auto chord = [x, stride, dims](int a, int b) {
    const float* xa = x + static_cast<size_t>(a) * stride;
    const float* xb = x + static_cast<size_t>(b) * stride;
    return [x, stride, dims, a, b, xa, xb](int i) {
      const double w = static_cast<double>(i - a) / (b - a);
      const float* xi = x + static_cast<size_t>(i) * stride;
      double e2 = 0;
      for (int d = 0; d < dims; ++d) {
        const double e = xi[d] - (xa[d] + w * (xb[d] - xa[d]));
        e2 += e * e;
      }
      return e2;
    };
  };
  DouglasPeuckerKnots(n, eps * eps, chord, knots);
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
  const Eigen::Vector3f n(std::cos(elevation) * std::cos(azimuth),
                          std::sin(elevation),
                          std::cos(elevation) * std::sin(azimuth));
  Eigen::Vector3f u, v;
  ArcBasis(n, &u, &v);
  const float phi = std::atan2(u.dot(arc->v), u.dot(arc->u));
  arc->normal = n;
  arc->u = u;
  arc->v = v;
  arc->center = offset * n;
  arc->radius = std::sqrt(std::max(
      arc->sphere_radius * arc->sphere_radius - offset * offset, 0.0f));
  arc->theta_start -= phi;
  arc->theta_end -= phi;
  for (float& t : arc->knot_thetas) t -= phi;
}

// Writes a free track's joint: linear interpolation between its knots, plus
// the reconstructed parent (if any).
void EvaluateFree(const FreeTrack& track, int parent, int num_joints,
                  float* out) {
  const size_t k = track.frames.size();
  if (k == 0) return;
  auto write = [&](int f, const float* xa, const float* xb, float w) {
    float* p = out + (static_cast<size_t>(f) * num_joints + track.joint) * 3;
    const float* pp =
        parent >= 0 ? out + (static_cast<size_t>(f) * num_joints + parent) * 3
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

// Uniform knots: K knot angles at frames k (len - 1) / (K - 1), Catmull-Rom
// interpolation between them (end tangents by linear extrapolation), so a
// frame's angle is a fixed linear combination of at most 4 knot angles.
// Writes the weights of frame i into w[0..K) (w zeroed by the caller).
void KnotWeights(int i, int len, int K, double* w) {
  if (K == 1) {
    w[0] = 1;
    return;
  }
  const double x = len > 1 ? static_cast<double>(i) * (K - 1) / (len - 1) : 0.0;
  int k = std::min(static_cast<int>(x), K - 2);
  const double t = x - k;
  if (K == 2) {
    w[0] += 1 - t;
    w[1] += t;
    return;
  }
  // Catmull-Rom: p(t) = p1 + t (p2 - p0)/2 + t^2 (p0 - 5/2 p1 + 2 p2 - p3/2)
  //                     + t^3 (-p0/2 + 3/2 p1 - 3/2 p2 + p3/2).
  const double t2 = t * t, t3 = t2 * t;
  const double c0 = -0.5 * t + t2 - 0.5 * t3;
  const double c1 = 1 - 2.5 * t2 + 1.5 * t3;
  const double c2 = 0.5 * t + 2 * t2 - 1.5 * t3;
  const double c3 = -0.5 * t2 + 0.5 * t3;
  // Phantom knots: p(-1) = 2 p0 - p1, p(K) = 2 p(K-1) - p(K-2).
  auto add = [&](int idx, double c) {
    if (idx < 0) {
      w[0] += 2 * c;
      w[1] -= c;
    } else if (idx >= K) {
      w[K - 1] += 2 * c;
      w[K - 2] -= c;
    } else {
      w[idx] += c;
    }
  };
  add(k - 1, c0);
  add(k, c1);
  add(k + 1, c2);
  add(k + 2, c3);
}

// Angle of frame i of an arc (see KnotWeights; no knots: uniform speed from
// theta_start to theta_end).
float ArcTheta(const ArcFeature& arc, int i, int len) {
  const int K = static_cast<int>(arc.knot_thetas.size());
  if (K == 0) {
    const float s = len > 1 ? static_cast<float>(i) / (len - 1) : 0.0f;
    return arc.theta_start + s * (arc.theta_end - arc.theta_start);
  }
  double w[64 + 4];
  std::vector<double> big;
  double* wp = w;
  if (K > 64) {
    big.assign(K, 0.0);
    wp = big.data();
  } else {
    std::fill(w, w + K, 0.0);
  }
  KnotWeights(i, len, K, wp);
  double theta = 0;
  for (int k = 0; k < K; ++k) theta += wp[k] * arc.knot_thetas[k];
  return static_cast<float>(theta);
}

// Point of frame i on the arc, scaled to the sphere radius r.
Eigen::Vector3f ArcPoint(const ArcFeature& arc, int i, int len) {
  if (arc.sphere_radius == 0) return Eigen::Vector3f::Zero();
  const float theta = ArcTheta(arc, i, len);
  Eigen::Vector3f p = arc.center + arc.radius * (arc.u * std::cos(theta) +
                                                 arc.v * std::sin(theta));
  const float norm = p.norm();
  return norm > 1e-12f ? Eigen::Vector3f(p * (arc.sphere_radius / norm))
                       : Eigen::Vector3f::Zero();
}

// Least-squares knot angles for `theta` (n frames) with K uniform knots.
// Returns the RMS along-arc error R |theta - fit| over the frames.
double FitUniformKnots(const std::vector<double>& theta, int K, double R,
                       std::vector<float>* knots) {
  const int n = static_cast<int>(theta.size());
  // Normal equations (each row has at most 4 non-zero weights).
  Eigen::MatrixXd AtA = Eigen::MatrixXd::Zero(K, K);
  Eigen::VectorXd Atb = Eigen::VectorXd::Zero(K);
  std::vector<double> w(K);
  std::vector<int> nz;
  for (int i = 0; i < n; ++i) {
    std::fill(w.begin(), w.end(), 0.0);
    KnotWeights(i, n, K, w.data());
    nz.clear();
    for (int k = 0; k < K; ++k) {
      if (w[k] != 0) nz.push_back(k);
    }
    for (int a : nz) {
      Atb[a] += w[a] * theta[i];
      for (int c : nz) AtA(a, c) += w[a] * w[c];
    }
  }
  Eigen::VectorXd x = AtA.ldlt().solve(Atb);
  if (!x.allFinite()) x = AtA.colPivHouseholderQr().solve(Atb);
  knots->resize(K);
  for (int k = 0; k < K; ++k) (*knots)[k] = static_cast<float>(x[k]);
  // Error with the float knots, as the decoder sees them.
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    std::fill(w.begin(), w.end(), 0.0);
    KnotWeights(i, n, K, w.data());
    double f = 0;
    for (int k = 0; k < K; ++k) f += w[k] * (*knots)[k];
    worst += (f - theta[i]) * (f - theta[i]);
  }
  return R * std::sqrt(worst / std::max(n, 1));
}

// Replaces an arc's knots by the fewest uniform knots (least squares) whose
// RMS along-arc error on `points` (n x 3, the fit target) is within
// tolerance; the arc must be canonical.
void FitArcKnots(const float* points, int n, double tolerance,
                 ArcFeature* arc) {
  if (arc->sphere_radius == 0 || n <= 0) return;
  std::vector<double> theta(n);
  const Eigen::Vector3d u = arc->u.cast<double>(), v = arc->v.cast<double>();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d q(points[3 * i], points[3 * i + 1],
                            points[3 * i + 2]);
    double t = std::atan2(q.dot(v), q.dot(u));
    if (i > 0) t += 2 * M_PI * std::round((theta[i - 1] - t) / (2 * M_PI));
    theta[i] = t;
  }
  const double R = arc->radius;
  // Fewest K: doubling, then bisection (the error is close to monotone in K).
  std::vector<float> knots, best;
  int lo = 1, hi = std::min(2, n);
  while (FitUniformKnots(theta, hi, R, &knots) > tolerance && hi < n) {
    lo = hi;
    hi = std::min(2 * hi, n);
  }
  best = knots;
  while (hi - lo > 1) {
    const int mid = (lo + hi) / 2;
    if (FitUniformKnots(theta, mid, R, &knots) <= tolerance) {
      hi = mid;
      best = knots;
    } else {
      lo = mid;
    }
  }
  arc->knot_thetas = best;
  arc->knot_frames.clear();  // uniform: implied
}

// Writes joint `joint` over `interval` from its arc and the (already
// reconstructed) parent.
void EvaluateArc(const ArcFeature& arc, const KineticInterval& interval,
                 int joint, int parent, int num_joints, float* out) {
  const int len = interval.length();
  for (int i = 0; i < len; ++i) {
    const size_t f = static_cast<size_t>(interval.start + i);
    const Eigen::Vector3f q = ArcPoint(arc, i, len);
    const float* pp = out + (f * num_joints + parent) * 3;
    float* p = out + (f * num_joints + joint) * 3;
    for (int d = 0; d < 3; ++d) p[d] = pp[d] + q[d];
  }
}

}  // namespace

bool ReconstructionOptions::IsValid(std::string* error) const {
  if (!ki.IsValid(error)) return false;
  if (!(knot_tolerance >= 0) || !(root_tolerance >= 0) ||
      !std::isfinite(knot_tolerance) || !std::isfinite(root_tolerance) ||
      !(rigid_tolerance >= 0) || !std::isfinite(rigid_tolerance)) {
    if (error != nullptr) {
      *error =
          "knot_tolerance, root_tolerance and rigid_tolerance must be finite "
          "and >= 0";
    }
    return false;
  }
  return true;
}

size_t ArcStoredFloats(const ArcFeature& arc, bool radius_per_arc) {
  if (arc.sphere_radius == 0) return 0;  // zero-length bone: r = 0 says it all
  if (radius_per_arc) return 1 + ArcStoredFloats(arc, false);
  const size_t k = arc.knot_thetas.size();
  if (k == 0) return 3 + 2;  // normal (2), offset; theta_start, theta_end
  return 3 + 1 + k;          // normal (2), offset; K; K uniform knot angles
}

size_t CompressedMotion::StoredFloats() const {
  size_t total = 0;
  for (const FreeTrack& r : free_tracks) {
    const size_t k = r.frames.size();
    total += 3 * k + (k >= 2 ? k - 2 : 0);
  }
  if (!radius_per_arc) total += bone_lengths.size();
  for (size_t t = 0; t < track_intervals.size(); ++t) {
    const std::vector<KineticInterval>& ivs = track_intervals[t];
    // Interval lengths: the last one is implied by num_frames.
    if ((!shared_boundaries || t == 0) && !ivs.empty()) total += ivs.size() - 1;
    for (const KineticInterval& iv : ivs) {
      for (const ArcFeature& arc : iv.arcs)
        total += ArcStoredFloats(arc, radius_per_arc);
    }
  }
  return total;
}

namespace {

// Joints with a parent and a constant bone length are arc tracks (into
// out->tracked_joints and out->bone_lengths; track_of[j] is j's track);
// roots and joints whose distance to the parent varies (e.g. a BVH Hips
// under a static root) are free tracks (is_free[j]).
void ClassifyJoints(const Motion& motion, const ReconstructionOptions& options,
                    CompressedMotion* out, std::vector<char>* is_free,
                    std::vector<int>* track_of) {
  const int num_joints = motion.num_joints();
  const int num_frames = motion.num_frames;
  const std::vector<int>& parents = motion.skeleton.parents;
  is_free->assign(num_joints, 1);
  track_of->assign(num_joints, -1);
  for (int j = 0; j < num_joints; ++j) {
    if (parents[j] < 0) continue;
    float lo = std::numeric_limits<float>::infinity(), hi = 0;
    double sum = 0;
    for (int f = 0; f < num_frames; ++f) {
      const float len =
          (motion.joint(f, j) - motion.joint(f, parents[j])).norm();
      lo = std::min(lo, len);
      hi = std::max(hi, len);
      sum += len;
    }
    (*is_free)[j] = num_frames > 0 && hi - lo > options.rigid_tolerance;
    if (!(*is_free)[j]) {
      (*track_of)[j] = static_cast<int>(out->tracked_joints.size());
      out->tracked_joints.push_back(j);
      const float r =
          num_frames > 0 ? static_cast<float>(sum / num_frames) : 0.0f;
      out->bone_lengths.push_back(r >= kZeroBone ? r : 0.0f);
    }
  }
}

// Interval boundaries of every arc track (out->track_intervals, each
// interval with one empty arc), from the open-loop tracks (joint minus true
// parent): shared by all tracks, or per track with per_joint_intervals.
void SegmentTracks(const Motion& motion, const ReconstructionOptions& options,
                   CompressedMotion* out, CompressionStats* stats) {
  const int num_frames = motion.num_frames;
  const std::vector<int>& parents = motion.skeleton.parents;
  const int num_tracks = static_cast<int>(out->tracked_joints.size());
  std::vector<float> tracks(static_cast<size_t>(num_frames) * num_tracks * 3);
  for (int f = 0; f < num_frames; ++f) {
    const float* x = motion.frame(f);
    float* t = tracks.data() + static_cast<size_t>(f) * num_tracks * 3;
    for (int k = 0; k < num_tracks; ++k) {
      const int j = out->tracked_joints[k];
      for (int d = 0; d < 3; ++d)
        t[3 * k + d] = x[3 * j + d] - x[3 * parents[j] + d];
    }
  }
  KineticIntervalOptions ki = options.ki;
  ki.fit_arcs = false;
  out->track_intervals.resize(num_tracks);
  auto strip = [](std::vector<KineticInterval> ivs) {
    for (KineticInterval& iv : ivs) iv.arcs.assign(1, ArcFeature());
    return ivs;
  };
  if (!options.per_joint_intervals) {
    const std::vector<KineticInterval> shared = strip(SegmentKineticIntervals(
        tracks.data(), num_frames, num_tracks, ki, &stats->segmentation));
    for (int k = 0; k < num_tracks; ++k) out->track_intervals[k] = shared;
    return;
  }
  std::vector<float> one(static_cast<size_t>(num_frames) * 3);
  for (int k = 0; k < num_tracks; ++k) {
    if (out->bone_lengths[k] == 0) {
      // Zero-length bone: one interval, nothing stored.
      KineticInterval iv;
      iv.start = 0;
      iv.end = num_frames;
      out->track_intervals[k] = strip({iv});
      continue;
    }
    for (int f = 0; f < num_frames; ++f) {
      std::copy_n(tracks.data() + (static_cast<size_t>(f) * num_tracks + k) * 3,
                  3, one.data() + static_cast<size_t>(f) * 3);
    }
    KineticIntervalStats s;
    out->track_intervals[k] =
        strip(SegmentKineticIntervals(one.data(), num_frames, 1, ki, &s));
    stats->segmentation.intervals += s.intervals;
    stats->segmentation.frames = s.frames;
  }
}

// What joint j's track is fitted to: its position minus its parent's, the
// parent as reconstructed so far (closed loop) or as given (open loop).
struct JointTarget {
  const Motion& motion;
  const std::vector<float>& rebuilt;
  bool closed_loop;
  int joint;
  int parent;

  void At(int f, float* dst) const {
    const int num_joints = motion.num_joints();
    const float* x = motion.frame(f);
    const float* px =
        closed_loop ? rebuilt.data() + static_cast<size_t>(f) * num_joints * 3
                    : x;
    for (int d = 0; d < 3; ++d)
      dst[d] = x[3 * joint + d] - (parent >= 0 ? px[3 * parent + d] : 0.0f);
  }
};

// A free joint: knots of its target through time (root_tol), reconstructed
// into *rebuilt.
FreeTrack CompressFreeJoint(const JointTarget& target, int num_frames,
                            double root_tol, std::vector<float>* q,
                            std::vector<float>* rebuilt) {
  FreeTrack free_track;
  free_track.joint = target.joint;
  q->resize(static_cast<size_t>(num_frames) * 3);
  for (int f = 0; f < num_frames; ++f)
    target.At(f, &(*q)[3 * static_cast<size_t>(f)]);
  TimeSeriesKnots(q->data(), num_frames, 3, 3, root_tol, &free_track.frames);
  for (int f : free_track.frames) {
    free_track.xyz.insert(free_track.xyz.end(),
                          &(*q)[3 * static_cast<size_t>(f)],
                          &(*q)[3 * static_cast<size_t>(f)] + 3);
  }
  EvaluateFree(free_track, target.parent, target.motion.num_joints(),
               rebuilt->data());
  return free_track;
}

// An arc joint: one arc per interval of its track (bone length r, knots to
// knot_tol), each reconstructed into *rebuilt.
void FitJointArcs(const JointTarget& target, float r,
                  const ReconstructionOptions& options, double knot_tol,
                  std::vector<KineticInterval>* intervals,
                  std::vector<float>* q, std::vector<float>* rebuilt,
                  CompressionStats* stats) {
  for (KineticInterval& interval : *intervals) {
    ArcFeature& arc = interval.arcs[0];
    const int len = interval.length();
    if (r == 0) {
      arc = ArcFeature();
      CanonicaliseArc(&arc);  // the zero-bone arc
    } else {
      q->resize(static_cast<size_t>(len) * 3);
      for (int i = 0; i < len; ++i)
        target.At(interval.start + i, &(*q)[3 * static_cast<size_t>(i)]);
      bool converged = true, ran = false;
      arc = FitArc(q->data(), len, 3, options.ki.refine_with_lm, &converged,
                   -1.0, &ran);
      if (ran) {
        ++stats->lm_refinements;
        if (!converged) ++stats->lm_not_converged;
      } else if (options.ki.refine_with_lm && len >= 3) {
        ++stats->lm_seed_optimal;
      }
      if (!options.radius_per_arc) arc.sphere_radius = r;  // per bone
      CanonicaliseArc(&arc);
      if (options.store_knots) FitArcKnots(q->data(), len, knot_tol, &arc);
      ++stats->arcs;
      stats->knots += static_cast<int>(arc.knot_thetas.size());
    }
    EvaluateArc(arc, interval, target.joint, target.parent,
                target.motion.num_joints(), rebuilt->data());
  }
}

}  // namespace

CompressedMotion CompressMotion(const Motion& motion,
                                const ReconstructionOptions& options,
                                CompressionStats* stats) {
  assert(options.IsValid(nullptr));
  const int num_joints = motion.num_joints();
  const int num_frames = motion.num_frames;
  assert(motion.positions.size() ==
         static_cast<size_t>(num_frames) * num_joints * 3);
  CompressionStats local_stats;
  CompressedMotion out;
  out.skeleton = motion.skeleton;
  out.fps = motion.fps;
  out.num_frames = num_frames;
  out.shared_boundaries = !options.per_joint_intervals;
  out.radius_per_arc = options.radius_per_arc;
  const double knot_tol =
      options.knot_tolerance > 0 ? options.knot_tolerance : options.ki.tau;
  const double root_tol =
      options.root_tolerance > 0 ? options.root_tolerance : knot_tol;
  const std::vector<int>& parents = motion.skeleton.parents;

  std::vector<char> is_free;
  std::vector<int> track_of;
  ClassifyJoints(motion, options, &out, &is_free, &track_of);
  SegmentTracks(motion, options, &out, &local_stats);

  // Joint by joint, parents first (parents[j] < j), each against the
  // reconstructed (closed loop) or true (open loop) parent.
  std::vector<float> rebuilt(static_cast<size_t>(num_frames) * num_joints * 3,
                             0.0f);
  std::vector<float> q;
  for (int j = 0; j < num_joints; ++j) {
    const JointTarget target{motion, rebuilt, options.closed_loop, j,
                             parents[j]};
    if (is_free[j]) {
      out.free_tracks.push_back(
          CompressFreeJoint(target, num_frames, root_tol, &q, &rebuilt));
      local_stats.root_knots +=
          static_cast<int>(out.free_tracks.back().frames.size());
      continue;
    }
    if (track_of[j] < 0) continue;
    const int track = track_of[j];
    FitJointArcs(target, out.bone_lengths[track], options, knot_tol,
                 &out.track_intervals[track], &q, &rebuilt, &local_stats);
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
      EvaluateFree(compressed.free_tracks[free_of[j]], parent, num_joints,
                   m.positions.data());
    } else if (track_of[j] >= 0) {
      for (const KineticInterval& interval :
           compressed.track_intervals[track_of[j]]) {
        EvaluateArc(interval.arcs[0], interval, j, parent, num_joints,
                    m.positions.data());
      }
    }
  }
  return m;
}

ReconstructionError MeasureError(const Motion& original,
                                 const Motion& reconstructed,
                                 size_t stored_floats) {
  ReconstructionError e;
  const size_t n =
      std::min(original.positions.size(), reconstructed.positions.size()) / 3;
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
                                        size_t* stored_floats,
                                        CompressionStats* stats) {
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
  int keys =
      static_cast<int>(std::min<size_t>(float_budget / per_key, num_frames));
  keys = std::max(keys, std::min(2, num_frames));
  r.keyframes = keys;
  r.stored_floats = per_key * keys;
  auto key_frame = [&](int i) {
    return keys > 1
               ? static_cast<int>(std::lround(static_cast<double>(i) *
                                              (num_frames - 1) / (keys - 1)))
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
