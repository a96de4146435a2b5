// core/ddtw.h: dynamic time warping and derivative DTW (paper section 4).
//
// DTW aligns two sequences a (m frames) and b (n frames) by a monotone,
// continuous path from (0, 0) to (m-1, n-1); its cost is the sum of the local
// costs of the path's cells. The local cost is the squared Euclidean distance
// between the two frames (paper eq. 7, summed over channels). DDTW (Keogh and
// Pazzani) is DTW on the derivative estimate of eq. 6, so that a sequence that
// is slightly higher or lower than the other still aligns well.
//
// Data layout, stated once: a sequence is frames x dims floats, row-major,
// contiguous: data[f * dims + k]. Functions take SeqView (a borrowed view);
// the caller's data must outlive the call.
//
// Band: Sakoe-Chiba, cell (i, j) is allowed when |i - j| <= w. The half-width
// w comes from band_fraction (of the longer length, rounded up) and/or
// band_frames; when both are set the narrower wins. w is then widened to
// |m - n| so that a path to (m-1, n-1) always exists.
//
// Early abandon: every function that takes `abandon_above` returns +inf as
// soon as it can prove that the result exceeds abandon_above (in the units of
// the returned, possibly normalised, distance). A result <= abandon_above is
// never changed by abandoning; pass +inf to disable it.
//
// Stats: DtwStats accumulate (+=) across calls, so a caller may sum a whole
// query; pass nullptr when not wanted.
//
// Allocation: the DP keeps two rows in the caller's DtwScratch, which grows
// (amortised, at most once per call when a longer sequence arrives) outside the
// inner loops. Reuse one scratch per thread.
//
// Thread safety: pure functions; each thread brings its own scratch.

#ifndef KINEMATCH_CORE_DDTW_H_
#define KINEMATCH_CORE_DDTW_H_

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace kinematch {

// A borrowed frames x dims sequence. Does NOT own data.
struct SeqView {
  const float* data = nullptr;
  int length = 0;  // frames
  int dims = 0;    // floats per frame

  const float* frame(int f) const {
    return data + static_cast<size_t>(f) * dims;
  }
};

enum class DtwNormalization {
  kNone,          // the raw sum of local costs along the path
  kPathLength,    // divided by the number of cells on the optimal path
  kSumOfLengths,  // divided by (m + n)
};

struct DtwOptions {
  // Sakoe-Chiba half-width as a fraction of max(m, n), rounded up; < 0 = not
  // used. E.g. 0.2 for a 20% band.
  double band_fraction = -1;
  // Sakoe-Chiba half-width in frames; < 0 = not used. With neither set the
  // alignment is unconstrained.
  int band_frames = -1;
  DtwNormalization normalization = DtwNormalization::kNone;
  // Added to every vertical or horizontal step (a frame of one sequence held
  // while the other advances). 0 is classic DTW. Subsequence search needs it:
  // without it a whole query folds into a window of a few frames that
  // resembles its average pose.
  float warp_penalty = 0;

  bool IsValid(std::string* error) const;
};

// Scratch for the DP rows and derivative buffers. Contents are meaningless
// between calls.
struct DtwScratch {
  std::vector<float> row0, row1;
  std::vector<int> len0, len1;      // path length, kPathLength only
  std::vector<int> start0, start1;  // window start, subsequence only
  std::vector<float> deriv_a, deriv_b;
  std::vector<float> lower, upper;  // LB_Keogh envelope
  std::vector<float> clip_t;        // ClipDtwDistance: the clip transposed
  std::vector<float> cost_block;    // ClipDtwDistance: a block of cell rows
  std::vector<float> held_charge;   // ClipDtwDistance: per held-frame count
  std::vector<float> piece_box;     // ClipDtwDistance: the clip pieces' boxes
  std::vector<float> block_gap;     // ClipDtwDistance: per query block
  std::vector<double> row_limit;    // ClipDtwDistance: per query row
  std::vector<float> end_cost;      // subsequence, per end column
  std::vector<int> end_start, end_len;
};

struct DtwStats {
  int64_t calls = 0;
  int64_t cells = 0;      // distance cells computed ("DTW cells")
  int64_t abandoned = 0;  // calls that returned +inf by early abandon
};

// Effective Sakoe-Chiba half-width for lengths m and n after widening to
// |m - n|; max(m, n) when unconstrained.
int DtwBandHalfWidth(int m, int n, const DtwOptions& options);

// Keogh-Pazzani derivative (eq. 6) per channel:
//   D[i] = ((x_i - x_{i-1}) + (x_{i+1} - x_{i-1}) / 2) / 2, 0 < i < n-1,
// D[0] = D[1] and D[n-1] = D[n-2]. For n == 2 both frames get x_1 - x_0; for
// n == 1 the derivative is zero. *out is resized to in.length * in.dims.
void DerivativeTransform(SeqView in, std::vector<float>* out);

// DTW distance of a and b (squared Euclidean local cost).
// REQUIRES: a.dims == b.dims. An empty sequence against a non-empty one is
// +inf; two empty sequences are 0.
float DtwDistance(SeqView a, SeqView b, const DtwOptions& options,
                  DtwScratch* scratch, float abandon_above, DtwStats* stats);

// DTW of the derivative transforms of a and b.
float DdtwDistance(SeqView a, SeqView b, const DtwOptions& options,
                   DtwScratch* scratch, float abandon_above, DtwStats* stats);

// ClipDtwDistance's bound on the query side: its frames in blocks of
// kClipBoundRows (the last may be shorter), each block's per-dimension
// [lo, hi]. lo and hi are dims x stride (blocks rounded up to a multiple of
// 4, zeros past them), dimension-major, so that a clip's gaps to every
// block are computed along the blocks, four at a time. Built once per
// query.
constexpr int kClipBoundRows = 4;
// The clip side: its frames in this many pieces, each piece's [lo, hi].
constexpr int kClipBoundPieces = 4;
struct ClipQueryBoxes {
  int dims = 0;
  int length = 0;  // query frames
  int blocks = 0;
  int stride = 0;
  std::vector<float> lo, hi;
};
void BuildClipQueryBoxes(SeqView query, ClipQueryBoxes* out);

// Whole-clip DTW for exhaustive search's clip scores of short clips
// (SearchOptions::short_clip_ratio): DtwDistance's recurrence with no band
// and no normalisation, `query` (n frames) the rows, `clip` (m frames) the
// columns, returning the raw path cost. Two things differ, both for speed:
//   - the cells come from SquaredL2Block, four query rows against the whole
//     clip at a time, so the result equals DtwDistance's to the rounding of
//     the cells (one fused multiply-add per term, summed in order);
//   - it abandons earlier: from cell (i, j) any path to the corner still
//     takes at least |(n - 1 - i) - (m - 1 - j)| non-diagonal steps, so once
//     every cell of a row plus that charge exceeds abandon_above, nothing is
//     below it (costs and penalties >= 0). For a clip much shorter than the
//     query the charge is the |n - m| held frames that DtwDistance's row
//     minima see only at the end.
// With `boxes` (BuildClipQueryBoxes of `query`) it abandons earlier still:
// each query row's cell on the path costs at least the squared gap between
// its block's box and the nearest of kClipBoundPieces boxes of the clip's
// frames, so once a row's minimum plus the later rows' gaps exceeds
// abandon_above (with slack for float rounding, ClipRowLimits), so does the
// cost; where the gaps alone do, no cell is computed. The cost is the same.
// Returns +inf whenever the cost exceeds abandon_above, the cost otherwise.
// *cells (if not null) += the distance cells computed.
// REQUIRES: query.dims == clip.dims, both lengths > 0, warp_penalty >= 0;
// boxes null or built from `query`.
float ClipDtwDistance(SeqView query, SeqView clip, float warp_penalty,
                      float abandon_above, DtwScratch* scratch,
                      int64_t* cells = nullptr,
                      const ClipQueryBoxes* boxes = nullptr);

// The best-matching window series[start, end) for the whole query.
struct SubsequenceMatch {
  float distance = std::numeric_limits<float>::infinity();
  int start = -1;
  int end = -1;  // exclusive
};

// Subsequence DTW: open begin and open end on the series side, the whole
// query aligned (query = rows). The DP minimises the raw cost into every end
// cell and tracks the start of that path; the best end is then chosen by the
// (normalised) distance. With kNone this equals the minimum over all windows
// of DtwDistance(query, window); with a normalisation it is the usual
// approximation (the DP does not minimise a ratio). The band is not applied
// (a window may start anywhere). Ties prefer the earliest end.
// REQUIRES: query.dims == series.dims, query.length >= 1.
SubsequenceMatch BestSubsequence(SeqView query, SeqView series,
                                 const DtwOptions& options, DtwScratch* scratch,
                                 float abandon_above, DtwStats* stats);

// Up to k non-overlapping windows, best first: the end row of the same DP,
// sorted by distance, taken greedily while a window does not overlap one
// already taken. Windows with distance > abandon_above are not returned.
void BestSubsequences(SeqView query, SeqView series, int k,
                      const DtwOptions& options, DtwScratch* scratch,
                      float abandon_above, DtwStats* stats,
                      std::vector<SubsequenceMatch>* out);

// BestSubsequence on the derivative transforms (the series is transformed as
// a whole, so a window's derivative near its ends uses its neighbours).
SubsequenceMatch DdtwBestSubsequence(SeqView query, SeqView series,
                                     const DtwOptions& options,
                                     DtwScratch* scratch, float abandon_above,
                                     DtwStats* stats);

// Lower bounds on DtwDistance(a, b, options) (same normalisation), for
// pruning before the exact cost. Both are O(length * dims) given the
// envelope.
//
// LB_Kim (first/last): the path holds (0, 0) and (m-1, n-1).
float LbKim(SeqView a, SeqView b, const DtwOptions& options);

// LB_Keogh: every row i of `query` is matched to some frame of `candidate`
// within the band, so it costs at least its squared distance to the band's
// per-channel [min, max] envelope. The envelope is built into the scratch
// (O(m * w * dims); build once per candidate with ComputeEnvelope and call
// LbKeoghFromEnvelope to reuse it).
float LbKeogh(SeqView query, SeqView candidate, const DtwOptions& options,
              DtwScratch* scratch);

// Envelope of `candidate` for query rows 0..query_length-1 with half-width w:
// lower/upper[i * dims + k] = min/max over j in [i-w, i+w] ∩ [0, n) of
// candidate[j][k]. Resizes *lower and *upper to query_length * dims.
// REQUIRES: candidate.length >= 1, w >= 0.
void ComputeEnvelope(SeqView candidate, int query_length, int w,
                     std::vector<float>* lower, std::vector<float>* upper);

// Raw (unnormalised) LB_Keogh of query against an envelope of
// query.length * query.dims floats each.
float LbKeoghFromEnvelope(SeqView query, const float* lower,
                          const float* upper);

// Divides a raw lower bound by the largest denominator the normalisation can
// use for lengths m and n, so it stays a lower bound of the normalised
// distance.
float NormalizeLowerBound(float raw, int m, int n,
                          DtwNormalization normalization);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_DDTW_H_
