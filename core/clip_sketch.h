// core/clip_sketch.h: a whole-clip summary of a motion for the candidate
// stage: its feature frames averaged over kSketchFrames equal spans of time
// (piecewise aggregate approximation, Keogh et al. 2001).
//
// Why: the index tree votes with Gaussian segments, local pieces of motion.
// In a library of cut clips, a clip of the query's class can lose every vote
// to long recordings whose many segments crowd the tree's leaves (an HDM05
// hop lost to Bandai walks in the mixed protocol), though matched as a whole
// it is by far the closest. A sketch compares the query with every clip
// whole, in kSketchFrames cells per clip, so the closest clips by their
// shape over time join the candidates however the votes fell
// (docs/design.md, "Clip sketches").
//
// Thread safety: pure functions.

#ifndef KINEMATCH_CORE_CLIP_SKETCH_H_
#define KINEMATCH_CORE_CLIP_SKETCH_H_

#include "core/ddtw.h"

namespace kinematch {

constexpr int kSketchFrames = 8;

// Writes kSketchFrames x seq.dims floats to out: row k is the mean of frames
// [k n / K, (k + 1) n / K) (at least one frame each; a motion shorter than K
// frames repeats frames). REQUIRES: seq.length > 0.
void ClipSketch(SeqView seq, float* out);

// Mean over the kSketchFrames rows of the squared L2 distance between two
// sketches of `dims` floats per row: the per-frame cost of laying one clip
// linearly over the other, on the averaged frames.
float SketchDistance(const float* a, const float* b, int dims);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_CLIP_SKETCH_H_
