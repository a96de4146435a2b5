// core/reconstruction.h: motion compression and reconstruction from kinetic
// interval features (paper section 3), and the keyframe baseline it is
// measured against.
//
// CompressMotion takes a raw Motion (every joint of the rig, global
// positions, metres) and stores:
//   - free tracks: each root (parent -1), and each joint whose distance to
//     its parent is not constant (a BVH Hips under a static root), as
//     Douglas-Peucker knots of its position (global, or minus the
//     reconstructed parent), linear interpolation in time;
//   - the kinetic-interval boundaries, found on the tracks "joint minus
//     parent" (translation-only parent frame, so |p| is the bone length):
//     by default each joint's own track alone (per_joint_intervals; the
//     shared boundaries of the paper's retrieval design are kept behind
//     per_joint_intervals = false / --shared-boundaries);
//   - the sphere radius r once per rigid bone (radius_per_arc: per arc);
//   - per interval and non-root joint one arc: the plane normal (2 angles),
//     the plane offset |c| (c = offset * n, eq. 3; R = sqrt(r^2 -
//     offset^2)), and K uniformly spaced knot angles (K stored, knot frames
//     implied) with Catmull-Rom interpolation, least-squares knot values,
//     the fewest K whose RMS along-arc error is within knot_tolerance.
//
// Error does not accumulate down the chain: with closed_loop (default) each
// joint's arc is fitted to "true global position minus the *reconstructed*
// parent", joints in file order (parents first), so a joint's error is its
// own fit error, not the sum of its ancestors' (as in DPCM coding). The
// segmentation itself is on the true parent-relative tracks.
//
// Storage is counted honestly (StoredFloats): every float the decoder reads,
// knot frame indices included (the first and last knot of an arc or of the
// root trajectory sit at the interval ends, so they are implied), one
// length per interval. The skeleton (names, parents, rest offsets) is
// metadata that neither side counts; the decoder never reads its offsets.
//
// Thread safety: pure functions.

#ifndef KINEMATCH_CORE_RECONSTRUCTION_H_
#define KINEMATCH_CORE_RECONSTRUCTION_H_

#include <cstddef>
#include <string>
#include <vector>

#include "core/kinetic_interval.h"
#include "core/motion.h"

namespace kinematch {

struct ReconstructionOptions {
  // Segmentation (tau in metres; ki.fit_arcs and ki.knot_tolerance are
  // ignored: arcs are refitted here). ki.refine_with_lm applies to the fits.
  KineticIntervalOptions ki;
  // Metres along the arc; 0 = ki.tau.
  double knot_tolerance = 0;
  // Metres, for the knots of free tracks (roots, non-rigid joints); 0 =
  // knot_tolerance.
  double root_tolerance = 0;
  // Metres: a joint whose distance to its parent varies by more than this
  // over the motion is not on a sphere and becomes a free track.
  double rigid_tolerance = 0.002;
  // Fit each joint against its reconstructed parent (no error accumulation).
  // false: against the true parent (the paper's open-loop scheme).
  bool closed_loop = true;
  // Store knot angles (false: theta_start/theta_end only, uniform angular
  // speed, the paper's features; for comparison).
  bool store_knots = true;
  // Each joint gets its own interval boundaries (segmentation of that joint's
  // track alone, at the same tau), so a joint that moves on one plane for a
  // long time is one arc however busy the rest of the body is. false: the
  // shared boundaries of the paper (what retrieval needs; stored once).
  // tools/scripts/reconstruct_table.sh over the dev split, equal ratio: shared
  // boundaries with r per arc were as good or better on HDM05 and Bandai.
  bool per_joint_intervals = false;
  // Store r per arc (mean |target| over the interval, absorbs the rebuilt
  // parent's radial error) instead of once per bone.
  bool radius_per_arc = true;

  bool IsValid(std::string* error) const;
};

// A joint stored as a trajectory rather than arcs: a root (global
// position) or a joint whose distance to its parent is not constant (its
// position minus the reconstructed parent). Douglas-Peucker knots, linear
// interpolation in time.
struct FreeTrack {
  int joint = 0;
  std::vector<int> frames;  // increasing, first 0, last num_frames - 1
  std::vector<float> xyz;   // frames.size() x 3, metres
};

struct CompressedMotion {
  Skeleton skeleton;  // metadata (names, parents), not counted
  double fps = 0;
  int num_frames = 0;
  std::vector<FreeTrack> free_tracks;
  // Joint index of each arc track (joints with a parent and a constant bone
  // length, file order).
  std::vector<int> tracked_joints;
  // bone_lengths[t]: the sphere radius r of track t, stored once per rigid
  // bone (1 float each); 0 marks a zero-length bone (its arcs store nothing).
  std::vector<float> bone_lengths;
  // true: every track has the same interval boundaries (the paper's
  // retrieval design), stored once; false: each track has its own.
  bool shared_boundaries = false;
  // true: each arc stores its own r (1 float, arc.sphere_radius), and
  // bone_lengths is not read (not counted) except for r == 0.
  bool radius_per_arc = false;
  // track_intervals[t]: the intervals of tracked_joints[t], covering
  // [0, num_frames) in order, each with exactly one arc (arcs[0]). Fields
  // that the decoder derives (u, v, centre direction, R, r) are recomputed
  // from the stored ones at compression, so reconstruction uses exactly what
  // StoredFloats counts.
  std::vector<std::vector<KineticInterval>> track_intervals;

  // Floats the decoder reads: free-track knots (xyz, interior frame
  // indices), one r per track, interval lengths (all but the last of each
  // boundary list: num_frames implies it; once if shared_boundaries), and
  // per arc with r > 0: normal (2 angles), plane offset, knot angles and
  // interior knot frames (no knots: theta_start, theta_end).
  size_t StoredFloats() const;
  // frames x joints x 3.
  size_t RawFloats() const {
    return static_cast<size_t>(num_frames) * skeleton.num_joints() * 3;
  }
};

// The floats one arc stores (r is per bone, not per arc): 0 when
// sphere_radius == 0, else 3 + knots + interior knot frames (2 angles when
// there are no knots).
size_t ArcStoredFloats(const ArcFeature& arc, bool radius_per_arc);

struct CompressionStats {
  KineticIntervalStats segmentation;  // boundaries only (no arcs fitted)
  int arcs = 0;
  int knots = 0;           // arc knots, endpoints included
  int root_knots = 0;      // knots of free tracks
  int lm_refinements = 0;  // arcs refined by LM (seed not provably optimal)
  int lm_not_converged = 0;
  int lm_seed_optimal = 0;  // arcs whose closed-form seed is the LS plane
};

// REQUIRES: options.IsValid(), motion.positions.size() == frames*joints*3.
CompressedMotion CompressMotion(const Motion& motion,
                                const ReconstructionOptions& options,
                                CompressionStats* stats = nullptr);

// Global positions of every joint at every frame.
Motion ReconstructMotion(const CompressedMotion& compressed);

struct ReconstructionError {
  double mean_cm = 0;  // mean over frames and joints of |x - x'|, cm
  double max_cm = 0;
  double ratio = 0;  // raw floats / stored floats
};

// Error of `reconstructed` against `original` (same shape), with ratio =
// original's raw floats / stored_floats (0 if stored_floats == 0).
ReconstructionError MeasureError(const Motion& original,
                                 const Motion& reconstructed,
                                 size_t stored_floats);

// Compress, reconstruct, measure.
ReconstructionError EvaluateCompression(const Motion& motion,
                                        const ReconstructionOptions& options,
                                        size_t* stored_floats = nullptr,
                                        CompressionStats* stats = nullptr);

struct KeyframeResult {
  Motion motion;  // reconstructed
  ReconstructionError error;
  int keyframes = 0;
  size_t stored_floats = 0;  // keyframes x joints x 3 (uniform: no indices)
};

// Plain keyframe interpolation of global positions: K = float_budget /
// (joints * 3) key frames (at least 2, at most num_frames), uniformly
// spaced, first and last frame included, linear interpolation between them.
KeyframeResult KeyframeBaseline(const Motion& motion, size_t float_budget);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_RECONSTRUCTION_H_
