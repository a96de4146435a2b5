// core/kinetic_interval.h: kinetic intervals (paper section 3).
//
// Each tracked joint, expressed in its parent's frame, moves on a sphere
// around the parent. A run of frames whose points lie near one plane is an arc
// (plane ∩ sphere). A kinetic interval is a run of frames over which every
// tracked joint stays near its own plane; all joints share the interval
// boundaries. For each joint the interval's feature is the arc
// {u, v, c, R, p_start, p_end} (plus what reconstruction needs).
//
// Input layout, stated once: a frame is num_tracks x 3 floats, row-major,
// track t at [3t, 3t+3): the joint's position minus its parent's position
// (in whatever frame and unit the caller chose; tau is in the same unit).
//
// Interval end: with running moments (sum p, sum p p^T) per joint the RMS
// point-plane distance of the best plane through the open run is the square
// root of the smallest eigenvalue of the run's covariance, O(1) per frame and
// joint (eq. 5's mean costs O(run); docs/design.md "Kinetic intervals"). When
// any joint's RMS reaches tau, the open interval closes before the current
// frame, and the current frame starts the next interval.
//
// The segmenter grows one frame at a time (the live service feeds it frame by
// frame); the batch function is the same code fed in a loop, so the two agree
// bit for bit.
//
// Thread safety: a KineticIntervalSegmenter is not thread-safe; use one per
// stream. The free functions are pure.

#ifndef KINEMATCH_CORE_KINETIC_INTERVAL_H_
#define KINEMATCH_CORE_KINETIC_INTERVAL_H_

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "core/share.h"

namespace kinematch {

struct KineticIntervalOptions {
  // RMS point-plane distance (input units) at which an interval closes.
  double tau = 0.01;
  // An interval holds at least this many frames (3 points always fit a
  // plane exactly, so shorter runs carry no information).
  int min_frames = 3;
  // 0 = unbounded. Otherwise an interval is closed after this many frames
  // (bounds the live path's latency on very planar motion).
  int max_frames = 0;
  // Refine each closed interval's plane by Levenberg-Marquardt (Ceres),
  // seeded by the closed-form (eigenvector) plane.
  bool refine_with_lm = true;
  // Fit an ArcFeature per track when an interval closes. false: boundaries
  // only, KineticInterval::arcs left empty (callers that refit, e.g.
  // reconstruction.h, skip the work).
  bool fit_arcs = true;
  // Knot tolerance (input units) for ArcFeature::knot_frames/knot_thetas:
  // knots are chosen by Douglas-Peucker on theta(t) so that R * |theta(t) -
  // interpolated theta| <= knot_tolerance at every frame. 0 = use tau;
  // negative = store no knots (uniform angular speed, the paper's scheme).
  double knot_tolerance = 0;

  bool IsValid(std::string* error) const;
};

// One joint over one interval: the arc c + R (u cos t + v sin t).
struct ArcFeature {
  Eigen::Vector3f normal = Eigen::Vector3f::UnitY();  // unit plane normal n
  Eigen::Vector3f u = Eigen::Vector3f::UnitX();       // unit, in the plane
  Eigen::Vector3f v = Eigen::Vector3f::UnitZ();       // n x u
  Eigen::Vector3f center = Eigen::Vector3f::Zero();   // c, on the plane
  float radius = 0;                                   // R, arc radius
  float sphere_radius = 0;  // r, mean |p| over the interval
  Eigen::Vector3f p_start = Eigen::Vector3f::Zero();
  Eigen::Vector3f p_end = Eigen::Vector3f::Zero();
  float theta_start = 0;  // angle of p_start in (u, v), atan2
  float theta_end = 0;    // angle of p_end, unwrapped across the frames
  float rms_error = 0;    // RMS point-plane distance of the fitted plane
  // Angle at knot frames (offsets from the interval start, strictly
  // increasing, first 0 and last length-1), for reconstruction; empty means
  // uniform angular speed from theta_start to theta_end.
  std::vector<int> knot_frames;
  std::vector<float> knot_thetas;

  // Point on the arc at normalised time s in [0, 1] across the interval,
  // scaled so that its norm is the sphere radius r.
  Eigen::Vector3f Evaluate(float s, int interval_length) const;
};

// A run of frames [start, end) of one motion.
struct FrameRange {
  int32_t start = 0;
  int32_t end = 0;  // exclusive
  int length() const { return end - start; }
};

struct KineticInterval {
  int start = 0;                 // first frame
  int end = 0;                   // one past the last frame
  std::vector<ArcFeature> arcs;  // one per track
  int length() const { return end - start; }
};

struct KineticIntervalStats {
  int intervals = 0;
  int frames = 0;
  int lm_refinements = 0;    // arcs refined by LM (seed not provably optimal)
  int lm_not_converged = 0;  // of those: kept the closed-form plane
  int lm_seed_optimal = 0;   // arcs whose seed is the least-squares plane
};

// Incremental segmentation: AddFrame() one frame at a time, then drain the
// closed intervals with PopInterval(); Finish() closes the open run.
class KineticIntervalSegmenter {
 public:
  KineticIntervalSegmenter(int num_tracks,
                           const KineticIntervalOptions& options);
  KineticIntervalSegmenter(const KineticIntervalSegmenter&) = delete;
  KineticIntervalSegmenter& operator=(const KineticIntervalSegmenter&) = delete;

  // REQUIRES: points has num_tracks * 3 finite floats.
  void AddFrame(const float* points);
  // Closes the open interval, if it has any frame.
  void Finish();
  // Moves the oldest closed interval into *out; false when none is ready.
  bool PopInterval(KineticInterval* out);

  int num_tracks() const { return num_tracks_; }
  int frames_seen() const { return frames_seen_; }
  const KineticIntervalStats& stats() const { return stats_; }

 private:
  struct Moments;
  void CloseInterval();

  const int num_tracks_;
  const KineticIntervalOptions options_;
  int frames_seen_ = 0;
  int open_start_ = 0;
  std::vector<float> open_points_;  // frames of the open run (for the fit)
  std::vector<double> moments_;     // per track: n, sum p (3), sum pp^T (6)
  std::deque<KineticInterval> ready_;
  KineticIntervalStats stats_;
};

// Batch form: the segmenter fed frame by frame, then Finish().
// With `share` (core/share.h) and options.fit_arcs, the boundaries come
// first (they depend only on the moments), then the arcs are fitted, an
// interval an item, through `share`: the same intervals, arcs and stats as
// fitting each as it closes.
std::vector<KineticInterval> SegmentKineticIntervals(
    const float* points, int num_frames, int num_tracks,
    const KineticIntervalOptions& options, KineticIntervalStats* stats,
    const ShareFn& share = {});

// Fits an arc to `n` points, point i at points + i * stride_floats (3
// floats). The plane seed is closed form (mean + smallest eigenvector of the
// covariance): for the point-plane residual that is the least-squares plane
// itself, so with refine_with_lm Ceres' Levenberg-Marquardt (point-plane
// residual per point, normal on SphereManifold<3>, offset free) runs only
// when the seed cannot be shown optimal: the eigen solve failed (degenerate
// or non-finite points) or the seed is not a stationary point of the
// objective on the sphere (|C n - (n'C n) n| above a tolerance relative to
// trace(C)). Measured in docs/design.md ("Plane fit"). A refined plane is
// kept only if its RMS is not above the seed's. *lm_converged (may be null)
// is true when LM was not run or reported convergence; *lm_ran (may be null)
// says whether it ran. The normal is oriented so that the
// angle sweep theta_end - theta_start is >= 0. knot_tolerance as in
// KineticIntervalOptions (< 0: no knots; 0 here also means no knots).
// n == 0 gives the default arc; degenerate runs (constant point, zero-length
// bone, collinear points) give finite values.
ArcFeature FitArc(const float* points, int n, int stride_floats,
                  bool refine_with_lm, bool* lm_converged,
                  double knot_tolerance = -1.0, bool* lm_ran = nullptr);

// Fills u, v from normal: u = normalize(n x z) (the paper's [B, -A, 0]),
// falling back to n x x when n is within ~25 degrees of z; v = n x u.
void ArcBasis(const Eigen::Vector3f& normal, Eigen::Vector3f* u,
              Eigen::Vector3f* v);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_KINETIC_INTERVAL_H_
