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

#include <cstdint>

#include "core/ddtw.h"

namespace kinematch {

constexpr int kSketchFrames = 8;

// Writes kSketchFrames x seq.dims floats to out: row k is the mean of frames
// [k n / K, (k + 1) n / K) (at least one frame each; a motion shorter than K
// frames repeats frames). REQUIRES: seq.length > 0.
void ClipSketch(SeqView seq, float* out);

// Writes rows x seq.dims floats to out: row k is the mean of frames
// [k n / rows, (k + 1) n / rows) (at least one frame each); ClipSketch is
// this at kSketchFrames rows. REQUIRES: seq.length > 0, rows > 0.
void PiecewiseMeans(SeqView seq, int rows, float* out);

// An estimate of whole-clip DTW (exhaustive search's clip score, per query
// frame) for a clip much shorter than the query, from the query's
// `query_rows` piecewise means (PiecewiseMeans of its `query_frames`) and
// the clip's sketch: each query row costs its span of frames times its
// squared distance to the nearest clip sketch row, plus the |query - clip|
// held frames' penalty (every frame path pays them). Frame DTW lets a short
// clip's frames lie anywhere along the query, and a row's nearest sketch
// row is what it would hold; the estimate drops only the order of the rows
// and what varies within them. Not a bound: it orders the short clips
// (SearchOptions::short_clip_max). query_rows x kSketchFrames distance
// cells.
float ShortClipEstimate(const float* query_means, int query_rows,
                        int query_frames, const float* clip_sketch,
                        int clip_frames, int dims, float warp_penalty);

// Mean over the kSketchFrames rows of the squared L2 distance between two
// sketches of `dims` floats per row: the per-frame cost of laying one clip
// linearly over the other, on the averaged frames.
float SketchDistance(const float* a, const float* b, int dims);

// Whole-clip DTW as exhaustive search scores a clip (squared L2 cells,
// `warp_penalty` per non-diagonal step, divided by the query's frames),
// estimated on the sketches of a query of `query_frames` and a clip of
// `clip_frames` feature frames: DTW over the kSketchFrames x kSketchFrames
// sketch rows, each row standing for its span of frames (u = query_frames /
// K of the query's, v = clip_frames / K of the clip's). A step into row pair
// (a, b) costs what the frame path through that block costs at least, with
// the block's frames compared by their row means (d = the rows' squared L2):
//   - diagonal (and the start): max(u, v) cells and |u - v| held frames,
//     max(u, v) d + p |u - v|;
//   - the query's row advancing, the clip's held: u d + p u;
//   - the clip's row advancing, the query's held: v d + p v.
// Why (docs/design.md, "Clip sketches"): frame DTW lets a clip much shorter
// than the query lay its frames anywhere along it at no cost past the
// |query - clip| held frames it pays anyway, and charges a longer one
// max(query, clip) cells; laying the rows linearly (SketchDistance) ranks
// short clips far behind where exhaustive search puts them. For clips of the
// query's length the diagonal is SketchDistance exactly, and a path off it
// pays 2 p u per detour, as frame DTW pays 2 p per frame.
// Returns +inf when the result exceeds abandon_above (from the first row
// that proves it: costs and penalties are >= 0); *rows
// (if not null) = the query rows computed, kSketchFrames distance cells
// each.
// REQUIRES: query_frames, clip_frames > 0; warp_penalty >= 0.
float SketchDtwDistance(const float* query_sketch, int query_frames,
                        const float* clip_sketch, int clip_frames, int dims,
                        float warp_penalty, float abandon_above,
                        int* rows = nullptr);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_CLIP_SKETCH_H_
