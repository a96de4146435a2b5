// Evaluation only: the baseline `kinematch eval` measures against; build,
// query and serve never call it.
// core/reference_dtw.h: the whole-clip DTW reference that retrieval quality
// is measured against (`kinematch eval`'s "whole-clip DTW" row): the number
// to beat, as an exhaustive DTW written from its recipe.
//
// Recipe:
//   - features: the F15 joints (wrists, ankles, head) minus the root, turned
//     about Y each frame to face +Z, divided by body size, at 30 Hz: the pose
//     part of NormalizeMotion with FeatureSet::kF15 at 30 Hz, without the
//     root channels (ReferencePose);
//   - whole-clip DTW: both ends aligned, (0, 0) to (n-1, m-1);
//   - Sakoe-Chiba band of band_fraction (20 %) of the longer clip along the
//     diagonal from (0, 0) to (n-1, m-1) (see WholeClipBandHalfWidth);
//   - squared Euclidean local cost c(i, j);
//   - symmetric2 step weights: D(i, j) = min(D(i-1, j-1) + 2 c(i, j),
//     D(i-1, j) + c(i, j), D(i, j-1) + c(i, j)), D(0, 0) = c(0, 0) (the
//     convention of dtw-python's symmetric2);
//   - the total D(n-1, m-1) divided by n + m.
//
// Data layout: frames x stride floats, row-major (SeqView, core/ddtw.h); the
// first `dims` floats of each frame are compared, so a view of full feature
// frames (3 * joints + 4 floats) compares only the leading joints.
//
// Thread safety: pure functions; each thread brings its own scratch.

#ifndef KINEMATCH_CORE_REFERENCE_DTW_H_
#define KINEMATCH_CORE_REFERENCE_DTW_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/ddtw.h"
#include "core/motion.h"

namespace kinematch {

// Floats per frame of ReferencePose: 5 joints x 3.
constexpr int kReferenceDims = 15;
constexpr double kReferenceFps = 30;

struct WholeClipDtwOptions {
  // Band half-width as a share of the longer clip, rounded up.
  double band_fraction = 0.2;

  bool IsValid(std::string* error) const;
};

// The band, for clips of n and m frames. Let L = max(n, m) and S = min(n, m).
// With S == 1 every cell is in the band. Otherwise a cell, written (p, q) with
// p on the longer clip and q on the shorter, is in the band when its distance
// from the diagonal along the longer clip is at most w:
//   |p (S - 1) - q (L - 1)| <= w (S - 1),
// w = max(ceil(band_fraction * L), ceil((L - 1) / (2 (S - 1)))). The second
// term widens the band where the clips' lengths differ so much that a
// band of ceil(band_fraction * L) frames would hold no path (slope over 2w);
// with it every pair of lengths has one. For n == m this is the classic
// |i - j| <= w.
int WholeClipBandHalfWidth(int n, int m, const WholeClipDtwOptions& options);
bool InWholeClipBand(int i, int j, int n, int m, int half_width);

// The first `dims` floats of each frame of a (n frames) and b (m frames),
// by the recipe above. 0 for a clip against itself; +inf when either clip is
// empty. `scratch` keeps the DP rows between calls (may be null); `cells`
// (may be null) is increased by the number of band cells computed.
// REQUIRES: options.IsValid(); 1 <= dims <= a.dims, b.dims.
float WholeClipDtw(SeqView a, SeqView b, int dims,
                   const WholeClipDtwOptions& options,
                   std::vector<float>* scratch, int64_t* cells);

// The recipe's features of a body motion: frames x kReferenceDims at
// kReferenceFps (NormalizeMotion's F15 pose channels).
std::vector<float> ReferencePose(const BodyMotion& motion);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_REFERENCE_DTW_H_
