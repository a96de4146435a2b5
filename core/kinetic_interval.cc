// core/kinetic_interval.cc: incremental kinetic-interval segmentation and arc
// fitting (paper section 3, as changed in docs/design.md "Kinetic intervals").
//
// Segmentation: per track, running moments of the open run (count, sum d,
// sum d d^T with d = p - first point of the run, shifted for numerical
// stability). The RMS point-plane distance of the best plane is the square
// root of the smallest eigenvalue of the covariance; it is compared with tau
// only when the cheap bound min(diag C) >= tau^2 allows it to reach tau
// (lambda_min <= every Rayleigh quotient, so the decision is unchanged).
//
// Arc fit: closed-form least-squares plane (mean + eigenvector), optional
// Ceres LM refinement, basis u = normalize(n x z) with a fallback, theta by
// atan2 in (u, v) unwrapped across frames, knots by Douglas-Peucker on theta.

#include "core/kinetic_interval.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

#include "core/douglas_peucker.h"
#include "core/segment_batch.h"
#include "core/status.h"

namespace kinematch {

namespace {

constexpr int kMomentStride =
    10;  // n, sum d (3), sum d d^T (6: xx xy xz yy yz zz)
constexpr double kPi = 3.14159265358979323846;

// Residual r_i = n . q_i - delta for centred points q_i (n x 3, row-major):
// one point-plane residual per point, analytic Jacobian.
// Ceres reports through glog; a failed residual evaluation is a WARNING
// with a ~1.7 KB table, once per fit, unthrottled. Only errors get through:
// the fit's outcome is read from its Summary, never from the log.
void QuietCeresLogging() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (FLAGS_minloglevel < google::GLOG_ERROR) {
      FLAGS_minloglevel = google::GLOG_ERROR;
    }
  });
}

class PlaneResiduals final : public ceres::CostFunction {
 public:
  PlaneResiduals(const double* centred, int n) : q_(centred), n_(n) {
    set_num_residuals(n);
    mutable_parameter_block_sizes()->push_back(3);
    mutable_parameter_block_sizes()->push_back(1);
  }
  bool Evaluate(double const* const* params, double* residuals,
                double** jacobians) const override {
    const double* nrm = params[0];
    const double delta = params[1][0];
    for (int i = 0; i < n_; ++i) {
      const double* q = q_ + 3 * i;
      residuals[i] = nrm[0] * q[0] + nrm[1] * q[1] + nrm[2] * q[2] - delta;
    }
    if (jacobians != nullptr) {
      if (jacobians[0] != nullptr) {
        std::copy(q_, q_ + 3 * n_, jacobians[0]);
      }
      if (jacobians[1] != nullptr) {
        std::fill(jacobians[1], jacobians[1] + n_, -1.0);
      }
    }
    return true;
  }

 private:
  const double* q_;  // does NOT take ownership
  int n_;
};

double PlaneRms(const std::vector<double>& centred, int n,
                const Eigen::Vector3d& normal, double delta) {
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double r =
        normal.dot(Eigen::Vector3d(centred[3 * i], centred[3 * i + 1],
                                   centred[3 * i + 2])) -
        delta;
    sum += r * r;
  }
  return n > 0 ? std::sqrt(sum / n) : 0.0;
}

// Douglas-Peucker on (i, theta_i), i in [0, n): appends the knot indices in
// increasing order, first 0 and last n-1.
void DouglasPeucker(const std::vector<double>& theta, int n, double eps,
                    std::vector<int>* knots) {
  auto chord = [&theta](int a, int b) {
    const double ta = theta[a];
    const double slope = (theta[b] - ta) / (b - a);
    return [&theta, a, ta, slope](int i) {
      return std::abs(theta[i] - (ta + slope * (i - a)));
    };
  };
  DouglasPeuckerKnots(n, eps, chord, knots);
}

}  // namespace

bool KineticIntervalOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) { return InvalidOption(error, m); };
  if (!(tau > 0) || !std::isfinite(tau))
    return fail("tau must be > 0 and finite");
  if (min_frames < 1) return fail("min_frames must be >= 1");
  if (max_frames < 0) return fail("max_frames must be >= 0");
  if (max_frames > 0 && max_frames < min_frames) {
    return fail("max_frames must be 0 or >= min_frames");
  }
  if (!std::isfinite(knot_tolerance))
    return fail("knot_tolerance must be finite");
  return true;
}

void ArcBasis(const Eigen::Vector3f& normal, Eigen::Vector3f* u,
              Eigen::Vector3f* v) {
  const Eigen::Vector3d n = normal.cast<double>();
  // n x z = [n_y, -n_x, 0], the paper's [B, -A, 0]; degenerate near +-z.
  Eigen::Vector3d a = std::abs(n.z()) < 0.9 ? n.cross(Eigen::Vector3d::UnitZ())
                                            : n.cross(Eigen::Vector3d::UnitX());
  const double len = a.norm();
  a = len > 0 ? Eigen::Vector3d(a / len) : Eigen::Vector3d::UnitX();
  *u = a.cast<float>();
  *v = n.cross(a).cast<float>();
}

Eigen::Vector3f ArcFeature::Evaluate(float s, int interval_length) const {
  float theta;
  if (knot_frames.size() >= 2 && knot_frames.size() == knot_thetas.size()) {
    const float last = static_cast<float>(std::max(interval_length - 1, 0));
    float f = std::clamp(s, 0.0f, 1.0f) * last;
    f = std::clamp(f, static_cast<float>(knot_frames.front()),
                   static_cast<float>(knot_frames.back()));
    size_t k = static_cast<size_t>(
        std::upper_bound(
            knot_frames.begin(), knot_frames.end(), f,
            [](float x, int kf) { return x < static_cast<float>(kf); }) -
        knot_frames.begin());
    k = std::clamp<size_t>(k, 1, knot_frames.size() - 1);
    const float a = static_cast<float>(knot_frames[k - 1]);
    const float b = static_cast<float>(knot_frames[k]);
    const float w = b > a ? (f - a) / (b - a) : 0.0f;
    theta = knot_thetas[k - 1] + w * (knot_thetas[k] - knot_thetas[k - 1]);
  } else if (knot_thetas.size() == 1) {
    theta = knot_thetas[0];
  } else {
    theta = theta_start + std::clamp(s, 0.0f, 1.0f) * (theta_end - theta_start);
  }
  Eigen::Vector3f p =
      center + radius * (u * std::cos(theta) + v * std::sin(theta));
  const float norm = p.norm();
  if (norm > 1e-12f && sphere_radius > 0) {
    p *= sphere_radius / norm;
  } else {
    p.setZero();
  }
  return p;
}

namespace {

// The fit's input as doubles: point i, and the moments of all n.
struct ArcPoints {
  const float* points;
  int n;
  int stride_floats;

  Eigen::Vector3d operator()(int i) const {
    const float* p = points + static_cast<size_t>(i) * stride_floats;
    return Eigen::Vector3d(p[0], p[1], p[2]);
  }
};

struct PointMoments {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  double mean_norm = 0;                           // mean |p|
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();  // of the centred points
};

// Mean, mean |p| and covariance; *centred gets the centred points (x, y, z
// per point). REQUIRES: pts.n > 0.
PointMoments Moments(const ArcPoints& pts, std::vector<double>* centred) {
  const int n = pts.n;
  PointMoments m;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p = pts(i);
    m.mean += p;
    m.mean_norm += p.norm();
  }
  m.mean /= n;
  m.mean_norm /= n;
  centred->resize(3 * static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d q = pts(i) - m.mean;
    (*centred)[3 * i] = q.x();
    (*centred)[3 * i + 1] = q.y();
    (*centred)[3 * i + 2] = q.z();
    m.cov.noalias() += q * q.transpose();
  }
  m.cov /= n;
  return m;
}

// Closed-form seed: the unit eigenvector of the covariance's smallest
// eigenvalue into *normal (+y if the solver fails). Returns whether it is
// provably the least-squares plane, leaving LM nothing to improve.
bool SeedPlane(const Eigen::Matrix3d& cov, Eigen::Vector3d* normal) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  *normal = eig.eigenvectors().col(0);
  bool seed_optimal = eig.info() == Eigen::Success && normal->allFinite() &&
                      normal->norm() >= 0.5;
  if (!seed_optimal) *normal = Eigen::Vector3d::UnitY();
  normal->normalize();
  if (seed_optimal) {
    // The mean squared point-plane residual of a unit normal n through the
    // mean is n'C n; on the sphere its gradient is C n - (n'C n) n, zero at
    // an eigenvector. The smallest eigenvector is the global minimum, so a
    // stationary seed leaves LM nothing to improve.
    const Eigen::Vector3d& n = *normal;
    const Eigen::Vector3d g = cov * n - n.dot(cov * n) * n;
    seed_optimal = g.norm() <= 1e-9 * (cov.trace() + 1e-300);
  }
  return seed_optimal;
}

// Levenberg-Marquardt on (normal on the sphere, delta) from the seed; keeps
// the result only if it is finite and no worse than seed_rms.
void RefinePlaneWithLm(const std::vector<double>& centred, int n,
                       double seed_rms, Eigen::Vector3d* normal, double* delta,
                       bool* lm_converged) {
  QuietCeresLogging();
  double params_n[3] = {normal->x(), normal->y(), normal->z()};
  double params_d[1] = {*delta};
  PlaneResiduals cost(centred.data(), n);
  ceres::SphereManifold<3> sphere;
  ceres::Problem::Options popts;
  popts.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  popts.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popts);
  problem.AddResidualBlock(&cost, nullptr, params_n, params_d);
  problem.SetManifold(params_n, &sphere);
  ceres::Solver::Options sopts;
  sopts.linear_solver_type = ceres::DENSE_QR;
  sopts.max_num_iterations = 5;
  sopts.logging_type = ceres::SILENT;
  sopts.minimizer_progress_to_stdout = false;
  sopts.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(sopts, &problem, &summary);
  const bool converged = summary.termination_type == ceres::CONVERGENCE;
  if (lm_converged != nullptr) *lm_converged = converged;
  Eigen::Vector3d refined(params_n[0], params_n[1], params_n[2]);
  if (refined.allFinite() && refined.norm() > 0.5 &&
      std::isfinite(params_d[0])) {
    refined.normalize();
    if (PlaneRms(centred, n, refined, params_d[0]) <= seed_rms) {
      *normal = refined;
      *delta = params_d[0];
    }
  }
}

// Orientation, basis and angles into *arc and *theta (unwrapped, one per
// point); flipping n maps theta to pi - theta, so the sweep changes sign
// and is made non-negative. Everything derived from the float fields so
// that Evaluate() agrees with the stored angles. Returns the plane's offset
// (n . p = offset).
double OrientArc(const ArcPoints& pts, const Eigen::Vector3d& mean,
                 Eigen::Vector3d normal, double delta, ArcFeature* arc,
                 std::vector<double>* theta) {
  const int n = pts.n;
  theta->resize(n);
  double offset = 0;
  for (int pass = 0; pass < 2; ++pass) {
    offset = normal.dot(mean) + delta;
    arc->normal = normal.cast<float>();
    ArcBasis(arc->normal, &arc->u, &arc->v);
    arc->center = (offset * normal).cast<float>();
    const Eigen::Vector3d c = arc->center.cast<double>();
    const Eigen::Vector3d u = arc->u.cast<double>();
    const Eigen::Vector3d v = arc->v.cast<double>();
    double prev = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d q = pts(i) - c;
      double t = std::atan2(q.dot(v), q.dot(u));
      if (i > 0) {
        // Unwrap: keep each step within (-pi, pi].
        t += 2 * kPi * std::round((prev - t) / (2 * kPi));
      }
      (*theta)[i] = t;
      prev = t;
    }
    if ((*theta)[n - 1] - (*theta)[0] >= 0 || pass == 1) break;
    normal = -normal;
    delta = -delta;
  }
  return offset;
}

// RMS distance of the points to the arc's (float) plane.
float ArcPlaneRms(const ArcPoints& pts, const ArcFeature& arc) {
  const Eigen::Vector3d nf = arc.normal.cast<double>();
  const double of = nf.dot(arc.center.cast<double>());
  double sum = 0;
  for (int i = 0; i < pts.n; ++i) {
    const double r = nf.dot(pts(i)) - of;
    sum += r * r;
  }
  return static_cast<float>(std::sqrt(sum / pts.n));
}

// Angle knots: Douglas-Peucker on theta with tolerance knot_tolerance in
// input units along the arc (R * dtheta).
void FitThetaKnots(const std::vector<double>& theta, int n,
                   double knot_tolerance, ArcFeature* arc) {
  // A tiny R makes any angle error invisible, so two knots suffice.
  const double eps = arc->radius > 1e-9f
                         ? knot_tolerance / arc->radius
                         : std::numeric_limits<double>::infinity();
  // Into reused storage, then one exact-size copy: the live path closes
  // an interval with one allocation per knot array, not a growth series.
  thread_local std::vector<int> knots;
  DouglasPeucker(theta, n, eps, &knots);
  arc->knot_frames.assign(knots.begin(), knots.end());
  arc->knot_thetas.resize(arc->knot_frames.size());
  for (size_t k = 0; k < arc->knot_frames.size(); ++k) {
    arc->knot_thetas[k] = static_cast<float>(theta[arc->knot_frames[k]]);
  }
}

}  // namespace

ArcFeature FitArc(const float* points, int n, int stride_floats,
                  bool refine_with_lm, bool* lm_converged,
                  double knot_tolerance, bool* lm_ran) {
  if (lm_converged != nullptr) *lm_converged = true;
  if (lm_ran != nullptr) *lm_ran = false;
  ArcFeature arc;
  if (n <= 0) return arc;
  const ArcPoints pts{points, n, stride_floats};
  thread_local std::vector<double> centred;
  const PointMoments m = Moments(pts, &centred);

  Eigen::Vector3d normal;
  const bool seed_optimal = SeedPlane(m.cov, &normal);
  double delta = 0;  // plane: normal . (p - mean) = delta
  // Non-finite input makes Ceres fail (and, through glog, print a residual
  // table per fit): keep the closed-form seed instead.
  const double seed_rms = refine_with_lm && n >= 3 && !seed_optimal
                              ? PlaneRms(centred, n, normal, delta)
                              : 0;
  if (refine_with_lm && n >= 3 && !seed_optimal && std::isfinite(seed_rms)) {
    if (lm_ran != nullptr) *lm_ran = true;
    RefinePlaneWithLm(centred, n, seed_rms, &normal, &delta, lm_converged);
  }

  thread_local std::vector<double> theta;
  const double offset = OrientArc(pts, m.mean, normal, delta, &arc, &theta);
  arc.sphere_radius = static_cast<float>(m.mean_norm);
  const double c2 = offset * offset;
  arc.radius = static_cast<float>(
      std::sqrt(std::max(m.mean_norm * m.mean_norm - c2, 0.0)));
  arc.p_start = pts(0).cast<float>();
  arc.p_end = pts(n - 1).cast<float>();
  arc.theta_start = static_cast<float>(theta[0]);
  arc.theta_end = static_cast<float>(theta[n - 1]);
  arc.rms_error = ArcPlaneRms(pts, arc);
  if (knot_tolerance > 0) FitThetaKnots(theta, n, knot_tolerance, &arc);
  return arc;
}

KineticIntervalSegmenter::KineticIntervalSegmenter(
    int num_tracks, const KineticIntervalOptions& options)
    : num_tracks_(num_tracks),
      options_(options),
      moments_(static_cast<size_t>(num_tracks) * kMomentStride, 0.0) {
  open_points_.reserve(static_cast<size_t>(num_tracks) * 3 * 256);
}

void KineticIntervalSegmenter::AddFrame(const float* points) {
  const int open_len = frames_seen_ - open_start_;
  const size_t frame_floats = static_cast<size_t>(num_tracks_) * 3;
  bool close = options_.max_frames > 0 && open_len >= options_.max_frames;
  if (open_len > 0 && !close) {
    // Add the frame to the moments, then test: an interval closes when any
    // track's RMS reaches tau, once min_frames is reached.
    const double tau2 = options_.tau * options_.tau;
    const bool test = open_len >= options_.min_frames;
    const float* first = open_points_.data();
    for (int t = 0; t < num_tracks_; ++t) {
      double* m = moments_.data() + static_cast<size_t>(t) * kMomentStride;
      const double dx = static_cast<double>(points[3 * t]) - first[3 * t];
      const double dy =
          static_cast<double>(points[3 * t + 1]) - first[3 * t + 1];
      const double dz =
          static_cast<double>(points[3 * t + 2]) - first[3 * t + 2];
      m[0] += 1;
      m[1] += dx;
      m[2] += dy;
      m[3] += dz;
      m[4] += dx * dx;
      m[5] += dx * dy;
      m[6] += dx * dz;
      m[7] += dy * dy;
      m[8] += dy * dz;
      m[9] += dz * dz;
      if (!test || close) continue;
      const double inv = 1.0 / m[0];
      const double mx = m[1] * inv, my = m[2] * inv, mz = m[3] * inv;
      const double cxx = m[4] * inv - mx * mx;
      const double cyy = m[7] * inv - my * my;
      const double czz = m[9] * inv - mz * mz;
      if (std::min(cxx, std::min(cyy, czz)) < tau2)
        continue;  // lambda_min < tau^2
      Eigen::Matrix3d cov;
      cov(0, 0) = cxx;
      cov(1, 1) = cyy;
      cov(2, 2) = czz;
      cov(0, 1) = cov(1, 0) = m[5] * inv - mx * my;
      cov(0, 2) = cov(2, 0) = m[6] * inv - mx * mz;
      cov(1, 2) = cov(2, 1) = m[8] * inv - my * mz;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
      eig.computeDirect(cov, Eigen::EigenvaluesOnly);
      if (eig.eigenvalues()(0) >= tau2) close = true;
    }
  }
  if (close) CloseInterval();
  if (frames_seen_ == open_start_) {
    // The current frame starts the run: d = 0, count 1.
    std::fill(moments_.begin(), moments_.end(), 0.0);
    for (int t = 0; t < num_tracks_; ++t)
      moments_[static_cast<size_t>(t) * kMomentStride] = 1;
  }
  open_points_.insert(open_points_.end(), points, points + frame_floats);
  ++frames_seen_;
  stats_.frames = frames_seen_;
}

namespace {

// The arcs of `interval` (every track), its frames' points from `points`
// (frame 0 of the interval first, 3 * num_tracks floats a frame), with the
// LM counts added to *stats.
void FitIntervalArcs(const float* points, int num_tracks,
                     const KineticIntervalOptions& options,
                     KineticInterval* interval, KineticIntervalStats* stats) {
  const int len = interval->length();
  const double knot_tol =
      options.knot_tolerance == 0 ? options.tau : options.knot_tolerance;
  interval->arcs.resize(num_tracks);
  for (int t = 0; t < num_tracks; ++t) {
    bool converged = true, ran = false;
    interval->arcs[t] =
        FitArc(points + 3 * t, len, 3 * num_tracks, options.refine_with_lm,
               &converged, knot_tol, &ran);
    if (ran) {
      ++stats->lm_refinements;
      if (!converged) ++stats->lm_not_converged;
    } else if (options.refine_with_lm && len >= 3) {
      ++stats->lm_seed_optimal;
    }
  }
}

}  // namespace

void KineticIntervalSegmenter::CloseInterval() {
  const int len = frames_seen_ - open_start_;
  if (len <= 0) return;
  KineticInterval interval;
  interval.start = open_start_;
  interval.end = frames_seen_;
  if (options_.fit_arcs) {
    FitIntervalArcs(open_points_.data(), num_tracks_, options_, &interval,
                    &stats_);
  }
  ready_.push_back(std::move(interval));
  ++stats_.intervals;
  open_points_.clear();
  open_start_ = frames_seen_;
}

void KineticIntervalSegmenter::Finish() { CloseInterval(); }

bool KineticIntervalSegmenter::PopInterval(KineticInterval* out) {
  if (ready_.empty()) return false;
  *out = std::move(ready_.front());
  ready_.pop_front();
  return true;
}

std::vector<KineticInterval> SegmentKineticIntervals(
    const float* points, int num_frames, int num_tracks,
    const KineticIntervalOptions& options, KineticIntervalStats* stats,
    const ShareFn& share) {
  if (!share || !options.fit_arcs) {
    KineticIntervalSegmenter segmenter(num_tracks, options);
    return SegmentBatch(&segmenter, &KineticIntervalSegmenter::PopInterval,
                        points, num_frames, static_cast<size_t>(num_tracks) * 3,
                        stats);
  }
  // Boundaries first (the moments alone decide them), then the fits.
  KineticIntervalOptions boundaries = options;
  boundaries.fit_arcs = false;
  KineticIntervalSegmenter segmenter(num_tracks, boundaries);
  std::vector<KineticInterval> out =
      SegmentBatch(&segmenter, &KineticIntervalSegmenter::PopInterval, points,
                   num_frames, static_cast<size_t>(num_tracks) * 3, stats);
  std::vector<KineticIntervalStats> fits(out.size());
  const size_t frame_floats = static_cast<size_t>(num_tracks) * 3;
  share(static_cast<int>(out.size()), [&](int i) {
    FitIntervalArcs(points + static_cast<size_t>(out[i].start) * frame_floats,
                    num_tracks, options, &out[i], &fits[i]);
  });
  if (stats != nullptr) {
    for (const KineticIntervalStats& f : fits) {
      stats->lm_refinements += f.lm_refinements;
      stats->lm_not_converged += f.lm_not_converged;
      stats->lm_seed_optimal += f.lm_seed_optimal;
    }
  }
  return out;
}

}  // namespace kinematch
