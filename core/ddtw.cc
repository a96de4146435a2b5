// core/ddtw.cc: see ddtw.h.

#include "core/ddtw.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "core/distance.h"

namespace kinematch {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

inline float SquaredDistance(const float* x, const float* y, int dims) {
  return SquaredL2(x, y, dims);
}

// The largest denominator a normalisation can divide a raw cost by for a
// query of m frames against n frames (full DTW: the exact (m + n); a path has
// at most m + n - 1 cells).
double MaxDenominator(int m, int n, DtwNormalization normalization) {
  switch (normalization) {
    case DtwNormalization::kNone:
      return 1.0;
    case DtwNormalization::kPathLength:
      return std::max(1, m + n - 1);
    case DtwNormalization::kSumOfLengths:
      return std::max(1, m + n);
  }
  return 1.0;
}

// Raw-cost threshold above which a row minimum proves the (normalised)
// result exceeds abandon_above. With a normalisation the result is a rounded
// quotient, so the threshold gets a few ulps of slack: abandoning must never
// hide a result that rounds to <= abandon_above.
double AbandonThreshold(float abandon_above, int m, int n,
                        DtwNormalization normalization) {
  const double den = MaxDenominator(m, n, normalization);
  const double slack =
      normalization == DtwNormalization::kNone ? 1.0 : 1.0 + 1e-6;
  return static_cast<double>(abandon_above) * den * slack;
}

void Grow(std::vector<float>* v, size_t n) {
  if (v->size() < n) v->resize(n);
}
void Grow(std::vector<int>* v, size_t n) {
  if (v->size() < n) v->resize(n);
}

// Room for two DP rows of `width` in *scratch: costs, and path lengths
// (kLen) and starts (kSub) when RunDp tracks them.
template <bool kLen, bool kSub>
void GrowDpRows(DtwScratch* scratch, size_t width) {
  Grow(&scratch->row0, width);
  Grow(&scratch->row1, width);
  if (kLen) {
    Grow(&scratch->len0, width);
    Grow(&scratch->len1, width);
  }
  if (kSub) {
    Grow(&scratch->start0, width);
    Grow(&scratch->start1, width);
  }
}

// The last DP row that RunDp leaves: cumulative costs, and the path lengths
// and start columns when it tracks them (nullptr otherwise).
struct DpRow {
  const float* cost = nullptr;
  const int* len = nullptr;
  const int* start = nullptr;
};

// Where the DPs' local costs c(i, j) = |a_i - b_j|^2 come from. RunDp calls
// Row(i) for i = 0, 1, ... in order, then Cell(j) for that row's columns.
//
// FrameCosts: one SquaredL2 per cell, when the cell is needed (DtwDistance,
// the subsequence DP).
class FrameCosts {
 public:
  FrameCosts(SeqView a, SeqView b) : a_(a), b_(b) {}
  void Row(int i) { x_ = a_.frame(i); }
  float Cell(int j) const { return SquaredDistance(x_, b_.frame(j), a_.dims); }

 private:
  SeqView a_, b_;
  const float* x_ = nullptr;
};

// BlockCosts: kL2BlockRows rows of `a` against every frame of `b` at a time
// (SquaredL2Block on b transposed, d x padded with zero columns past its
// end, in scratch->clip_t); every column of every row (ClipDtwDistance's
// RunClipDp, which reads a row's cells whole after Row(i)).
class BlockCosts {
 public:
  BlockCosts(SeqView a, SeqView b, DtwScratch* scratch)
      : a_(a),
        padded_((b.length + kL2BlockColumns - 1) / kL2BlockColumns *
                kL2BlockColumns) {
    std::vector<float>& yt = scratch->clip_t;
    yt.assign(static_cast<size_t>(a.dims) * padded_, 0.0f);
    for (int j = 0; j < b.length; ++j) {
      const float* f = b.frame(j);
      for (int k = 0; k < a.dims; ++k) {
        yt[static_cast<size_t>(k) * padded_ + j] = f[k];
      }
    }
    scratch->cost_block.resize(static_cast<size_t>(kL2BlockRows) * padded_);
    yt_ = yt.data();
    block_ = scratch->cost_block.data();
  }
  void Row(int i) {
    const int r = i % kL2BlockRows;
    if (r == 0) {
      SquaredL2Block(a_.frame(i), std::min(kL2BlockRows, a_.length - i), yt_,
                     padded_, a_.dims, block_);
    }
    row_ = block_ + static_cast<size_t>(r) * padded_;
  }
  // The cells of the row Row() last made current.
  const float* row() const { return row_; }

 private:
  SeqView a_;
  int padded_;
  const float* yt_;
  float* block_;
  const float* row_ = nullptr;
};

// The DTW recurrence over rows of `a` (i) and columns of `b` (j), two rows of
// storage, local costs from `costs`. Storage index j + 1 holds column j;
// index 0 is column -1 (a sentinel). kLen tracks the path length, kSub runs
// the subsequence variant (open begin/end along b, no band). It abandons
// once a row's minimum exceeds abandon_raw (RunClipDp, below, is the
// whole-clip form with a sharper check). Returns false when abandoned;
// otherwise the last row is left in *last.
template <bool kLen, bool kSub, class Costs>
bool RunDp(SeqView a, SeqView b, int w, double abandon_raw, Costs* costs,
           DtwScratch* scratch, DtwStats* stats, DpRow* last,
           float warp_penalty) {
  const int m = a.length;
  const int n = b.length;
  GrowDpRows<kLen, kSub>(scratch, static_cast<size_t>(n) + 2);
  float* prev = scratch->row0.data();
  float* curr = scratch->row1.data();
  int* prev_len = kLen ? scratch->len0.data() : nullptr;
  int* curr_len = kLen ? scratch->len1.data() : nullptr;
  int* prev_start = kSub ? scratch->start0.data() : nullptr;
  int* curr_start = kSub ? scratch->start1.data() : nullptr;

  int64_t cells = 0;
  int first_row = 0;
  if (kSub) {
    // Row 0: every column may start a window, D(0, j) = c(0, j).
    costs->Row(0);
    prev[0] = kInf;  // column -1 of row 0
    for (int j = 0; j < n; ++j) {
      prev[j + 1] = costs->Cell(j);
      if (kLen) prev_len[j + 1] = 1;
      prev_start[j + 1] = j;
    }
    cells += n;
    first_row = 1;
    float row_min = kInf;
    for (int j = 0; j < n; ++j) row_min = std::min(row_min, prev[j + 1]);
    if (static_cast<double>(row_min) > abandon_raw) {
      if (stats) stats->cells += cells;
      return false;
    }
  } else {
    // Row -1: only the corner D(-1, -1) = 0 is reachable.
    prev[0] = 0;
    std::fill(prev + 1, prev + n + 1, kInf);
    if (kLen) prev_len[0] = 0;
  }

  for (int i = first_row; i < m; ++i) {
    const int jlo = kSub ? 0 : std::max(0, i - w);
    const int jhi = kSub ? n - 1 : std::min(n - 1, i + w);
    costs->Row(i);
    curr[jlo] = kInf;  // column jlo - 1
    float row_min = kInf;
    for (int j = jlo; j <= jhi; ++j) {
      const float cost = costs->Cell(j);
      // Predecessors: diagonal (i-1, j-1), vertical (i-1, j), horizontal
      // (i, j-1); ties prefer that order.
      float best = prev[j];
      int pick = 0;
      if (prev[j + 1] + warp_penalty < best) {
        best = prev[j + 1] + warp_penalty;
        pick = 1;
      }
      if (curr[j] + warp_penalty < best) {
        best = curr[j] + warp_penalty;
        pick = 2;
      }
      const float value = cost + best;
      curr[j + 1] = value;
      if (kLen) {
        curr_len[j + 1] = 1 + (pick == 0   ? prev_len[j]
                               : pick == 1 ? prev_len[j + 1]
                                           : curr_len[j]);
      }
      if (kSub) {
        curr_start[j + 1] = pick == 0   ? prev_start[j]
                            : pick == 1 ? prev_start[j + 1]
                                        : curr_start[j];
      }
      row_min = std::min(row_min, value);
    }
    if (jhi + 1 < n) curr[jhi + 2] = kInf;  // column jhi + 1, read next row
    cells += jhi - jlo + 1;
    std::swap(prev, curr);
    if (kLen) std::swap(prev_len, curr_len);
    if (kSub) std::swap(prev_start, curr_start);
    if (static_cast<double>(row_min) > abandon_raw) {
      if (stats) stats->cells += cells;
      return false;
    }
  }
  if (stats) stats->cells += cells;
  last->cost = prev + 1;
  if (kLen) last->len = prev_len + 1;
  if (kSub) last->start = prev_start + 1;
  return true;
}

// K query rows r0 .. r0 + K - 1 of ClipDtwDistance's DP (RunClipDp), each
// cell computed as RunDp computes it: c + the least of the diagonal, the cell
// above + penalty and the cell to the left + penalty, compared in that order.
// `row` holds row r0 - 1 (index j + 1 for column j, 0 for column -1) and
// receives row r0 + K - 1; cells[k] are row r0 + k's costs; row_min[k] its
// least cell plus its held-frame charge, held_at[rows_left + j] (RunClipDp).
// The DP's carried term (the cell to the left) makes each row a chain of
// dependent adds; row k + 1 reads row k's cell j as soon as it is final, so
// the K chains overlap.
template <int K>
void ClipRows(const float* const* cells, int cols, float penalty,
              const float* held_at, int rows_left, float* row, float* row_min) {
  float diag = row[0];  // row r0 - 1, column j - 1
  row[0] = kInf;        // column -1 of row r0 + K - 1
  float left[K], least[K];
  for (int k = 0; k < K; ++k) left[k] = least[k] = kInf;
  for (int j = 0; j < cols; ++j) {
    float up = row[j + 1];  // row r0 - 1, column j
    for (int k = 0; k < K; ++k) {
      float best = diag;
      if (up + penalty < best) best = up + penalty;
      if (left[k] + penalty < best) best = left[k] + penalty;
      const float v = cells[k][j] + best;
      diag = left[k];  // row r0 + k, column j - 1: row k + 1's diagonal
      up = v;
      left[k] = v;
      least[k] = std::min(least[k], v + held_at[rows_left - k + j]);
    }
    diag = row[j + 1];
    row[j + 1] = up;
  }
  for (int k = 0; k < K; ++k) row_min[k] = least[k];
}

// The clip's frames in kClipBoundPieces pieces, each piece's per-dimension
// lo then hi, into *box (pieces x 2 dims). A clip of fewer frames than
// pieces repeats frames (a piece of one frame's box then): the pieces still
// cover every frame, which is all the bound needs.
void ClipPieceBoxes(SeqView clip, std::vector<float>* box) {
  const int d = clip.dims, n = clip.length;
  box->resize(static_cast<size_t>(kClipBoundPieces) * 2 * d);
  for (int p = 0; p < kClipBoundPieces; ++p) {
    const int a = std::min(n - 1, static_cast<int>(static_cast<int64_t>(n) * p /
                                                   kClipBoundPieces));
    const int b = std::max(a + 1, static_cast<int>(static_cast<int64_t>(n) *
                                                   (p + 1) / kClipBoundPieces));
    float* lo = box->data() + static_cast<size_t>(p) * 2 * d;
    float* hi = lo + d;
    std::copy(clip.frame(a), clip.frame(a) + d, lo);
    std::copy(clip.frame(a), clip.frame(a) + d, hi);
    for (int j = a + 1; j < b; ++j) {
      const float* f = clip.frame(j);
      for (int k = 0; k < d; ++k) {
        lo[k] = f[k] < lo[k] ? f[k] : lo[k];
        hi[k] = f[k] > hi[k] ? f[k] : hi[k];
      }
    }
  }
}

// ClipDtwDistance's per-row abandon limits, into scratch->row_limit: row i
// may abandon once its minimum exceeds
//   min(abandon_above, abandon_above / (1 - eps) - S_i),
// S_i = (1 - 1e-3) x the gaps of the rows after i (each its block's least
// squared gap to a piece's box, which no cell of the row is below).
//   - Why it holds: from the row's best cell (its charge included in the
//     minimum) a path still pays at least S_i in cells, so the exact cost
//     is at least minimum + S_i; the float DP rounds each of its at most
//     2 (rows + cols) additions of non-negative terms by at most 2^-24
//     relative, which eps = (rows + cols + 8) x 2^-21 covers 4 times over,
//     and 1e-3 covers the rounding of the gaps and of the cells' sums.
//   - abandon_above itself is the plain check (ddtw.h), so no row abandons
//     later than without the bound.
// Returns false when S_-1, the gaps of every row, already proves the cost
// exceeds abandon_above: no row needs computing.
bool ClipRowLimits(const ClipQueryBoxes& q, SeqView clip, float abandon_above,
                   DtwScratch* scratch) {
  const int d = q.dims;
  ClipPieceBoxes(clip, &scratch->piece_box);
  // best[b]: block b's least gap over the pieces, four blocks at a time
  // (the lanes of an SSE vector; the blocks past q.blocks are padding, never
  // read), each piece's gap summed over the dimensions in its own
  // accumulator.
  typedef float Float4 __attribute__((vector_size(16)));
  const int stride = q.stride;
  std::vector<float>& gap = scratch->block_gap;
  gap.resize(stride);
  const float* box = scratch->piece_box.data();
  for (int b = 0; b < stride; b += 4) {
    Float4 sum[kClipBoundPieces] = {};
    for (int k = 0; k < d; ++k) {
      Float4 qlo, qhi;
      std::memcpy(&qlo, q.lo.data() + static_cast<size_t>(k) * stride + b,
                  sizeof(qlo));
      std::memcpy(&qhi, q.hi.data() + static_cast<size_t>(k) * stride + b,
                  sizeof(qhi));
      for (int p = 0; p < kClipBoundPieces; ++p) {
        const float* lo = box + static_cast<size_t>(p) * 2 * d;
        const Float4 above = qlo - lo[d + k], below = lo[k] - qhi;
        Float4 g = above > below ? above : below;
        g = g > 0.0f ? g : 0.0f;
        sum[p] += g * g;
      }
    }
    Float4 best = sum[0];
    for (int p = 1; p < kClipBoundPieces; ++p) {
      best = sum[p] < best ? sum[p] : best;
    }
    std::memcpy(gap.data() + b, &best, sizeof(best));
  }
  const float* best = gap.data();
  const int n = q.length;
  const double above = static_cast<double>(abandon_above);
  const double eps = (n + clip.length + 8) * std::ldexp(1.0, -21);
  const double relaxed = above / (1.0 - eps);
  std::vector<double>& limit = scratch->row_limit;
  limit.resize(n);
  double later = 0;  // the gaps of the rows after i
  for (int i = n - 1; i >= 0; --i) {
    limit[i] = std::min(above, relaxed - later * (1.0 - 1e-3));
    later += best[i / kClipBoundRows];
  }
  return !(later * (1.0 - 1e-3) > relaxed);
}

// ClipDtwDistance's DP: RunDp<false, false>'s recurrence and row checks,
// with the held-frame charge (ddtw.h), over `rows` query rows and `cols`
// clip columns, no band, in blocks of kL2BlockRows rows (ClipRows). Every
// cell is RunDp's, and so is the cost. Returns false when row i's minimum
// (held frames charged) exceeds limit[i] (at most abandon_raw: with limit
// abandon_raw for every row, the abandoning row and the cells counted are
// RunDp's too), after counting the cells of the rows up to it; else *cost =
// the corner's.
bool RunClipDp(int rows, int cols, const double* limit, float penalty,
               BlockCosts* costs, DtwScratch* scratch, int64_t* cells,
               float* cost) {
  GrowDpRows<false, false>(scratch, static_cast<size_t>(cols) + 2);
  float* row = scratch->row0.data();
  row[0] = 0;  // row -1: only the corner D(-1, -1) = 0 is reachable
  std::fill(row + 1, row + cols + 1, kInf);
  // The charge of cell (r, j): any path from it still takes
  // |(rows - 1 - r) - (cols - 1 - j)| non-diagonal steps, penalty x that
  // (the same float product as computing it in place), at
  // held_charge[(rows - 1 - r) + j].
  std::vector<float>& charge = scratch->held_charge;
  charge.resize(static_cast<size_t>(rows) + cols);
  for (int k = 0; k < rows + cols; ++k) {
    charge[k] = penalty * std::abs(k - (cols - 1));
  }
  constexpr int kBlock = kL2BlockRows;
  const float* block[kBlock];
  float row_min[kBlock];
  for (int i = 0; i < rows;) {
    const int k_rows = rows - i >= kBlock ? kBlock : 1;
    for (int k = 0; k < k_rows; ++k) {
      costs->Row(i + k);
      block[k] = costs->row();
    }
    if (k_rows == kBlock) {
      ClipRows<kBlock>(block, cols, penalty, charge.data(), rows - 1 - i, row,
                       row_min);
    } else {
      ClipRows<1>(block, cols, penalty, charge.data(), rows - 1 - i, row,
                  row_min);
    }
    for (int k = 0; k < k_rows; ++k, ++i) {
      *cells += cols;
      if (static_cast<double>(row_min[k]) > limit[i]) return false;
    }
  }
  *cost = row[cols];
  return true;
}

// A raw path cost divided as `normalization` says, for a path of `path_len`
// cells between `m` query frames and `cols` series frames.
inline float Normalised(float raw, DtwNormalization normalization, int path_len,
                        int m, int cols) {
  switch (normalization) {
    case DtwNormalization::kNone:
      return raw;
    case DtwNormalization::kPathLength:
      return raw / static_cast<float>(path_len);
    case DtwNormalization::kSumOfLengths:
      return raw / static_cast<float>(m + cols);
  }
  return raw;
}

// What both DTW entry points do first: a call of two sequences of the same
// dimension, counted in *stats (when not null).
inline void CountCall([[maybe_unused]] SeqView a, [[maybe_unused]] SeqView b,
                      DtwStats* stats) {
  assert(a.dims == b.dims);
  if (stats) ++stats->calls;
}

// The DP both DTW entry points share: turns `abandon_above` into the raw
// threshold and runs RunDp with the path length tracked when `options`
// normalises by it. Counts an abandoned run in *stats.
// REQUIRES: a.length > 0 and b.length > 0.
template <bool kSub>
bool RunDpFor(const DtwOptions& options, SeqView a, SeqView b, int w,
              float abandon_above, DtwScratch* scratch, DtwStats* stats,
              DpRow* row) {
  const double abandon_raw = AbandonThreshold(abandon_above, a.length, b.length,
                                              options.normalization);
  FrameCosts costs(a, b);
  const bool done =
      options.normalization == DtwNormalization::kPathLength
          ? RunDp<true, kSub>(a, b, w, abandon_raw, &costs, scratch, stats, row,
                              options.warp_penalty)
          : RunDp<false, kSub>(a, b, w, abandon_raw, &costs, scratch, stats,
                               row, options.warp_penalty);
  if (!done && stats) ++stats->abandoned;
  return done;
}

// Runs the subsequence DP and leaves the normalised distance and the start of
// every end column in scratch->end_cost / end_start. False when abandoned.
bool RunSubsequence(SeqView query, SeqView series, const DtwOptions& options,
                    DtwScratch* scratch, float abandon_above, DtwStats* stats) {
  CountCall(query, series, stats);
  const int m = query.length;
  const int n = series.length;
  if (m <= 0 || n <= 0) return false;
  DpRow row;
  if (!RunDpFor<true>(options, query, series, n, abandon_above, scratch, stats,
                      &row)) {
    return false;
  }
  scratch->end_cost.resize(n);
  scratch->end_start.resize(n);
  for (int j = 0; j < n; ++j) {
    const int path_len = row.len ? row.len[j] : 0;
    scratch->end_cost[j] = Normalised(row.cost[j], options.normalization,
                                      path_len, m, j - row.start[j] + 1);
    scratch->end_start[j] = row.start[j];
  }
  return true;
}

}  // namespace

bool DtwOptions::IsValid(std::string* error) const {
  if (!(warp_penalty >= 0) || !std::isfinite(warp_penalty)) {
    *error = "warp_penalty must be finite and >= 0";
    return false;
  }
  if (std::isnan(band_fraction)) {
    if (error) *error = "band_fraction is NaN";
    return false;
  }
  if (band_fraction >= 0 && !std::isfinite(band_fraction)) {
    if (error) *error = "band_fraction must be finite (or < 0 for no band)";
    return false;
  }
  return true;
}

int DtwBandHalfWidth(int m, int n, const DtwOptions& options) {
  const int longest = std::max(m, n);
  int w = longest;
  if (options.band_fraction >= 0) {
    // The small slack keeps 0.2 * 1000 at 200 despite 0.2's binary value.
    const double wf = std::ceil(options.band_fraction * longest - 1e-9);
    w = std::min(w, static_cast<int>(std::max(0.0, wf)));
  }
  if (options.band_frames >= 0) w = std::min(w, options.band_frames);
  w = std::max(w, std::abs(m - n));
  return std::min(w, longest);
}

void DerivativeTransform(SeqView in, std::vector<float>* out) {
  const int n = in.length;
  const int d = in.dims;
  out->resize(static_cast<size_t>(std::max(0, n)) * std::max(0, d));
  if (n <= 0 || d <= 0) return;
  float* o = out->data();
  if (n == 1) {
    std::fill(o, o + d, 0.0f);
    return;
  }
  if (n == 2) {
    for (int k = 0; k < d; ++k) o[k] = o[d + k] = in.data[d + k] - in.data[k];
    return;
  }
  for (int i = 1; i + 1 < n; ++i) {
    const float* p = in.frame(i - 1);
    const float* x = in.frame(i);
    const float* q = in.frame(i + 1);
    float* y = o + static_cast<size_t>(i) * d;
    for (int k = 0; k < d; ++k) {
      y[k] = ((x[k] - p[k]) + (q[k] - p[k]) * 0.5f) * 0.5f;
    }
  }
  std::copy(o + d, o + 2 * d, o);
  std::copy(o + static_cast<size_t>(n - 2) * d,
            o + static_cast<size_t>(n - 1) * d,
            o + static_cast<size_t>(n - 1) * d);
}

float DtwDistance(SeqView a, SeqView b, const DtwOptions& options,
                  DtwScratch* scratch, float abandon_above, DtwStats* stats) {
  CountCall(a, b, stats);
  const int m = a.length;
  const int n = b.length;
  if (m <= 0 || n <= 0) return (m <= 0 && n <= 0) ? 0.0f : kInf;
  const int w = DtwBandHalfWidth(m, n, options);
  DpRow row;
  if (!RunDpFor<false>(options, a, b, w, abandon_above, scratch, stats, &row)) {
    return kInf;
  }
  const int path_len = row.len ? row.len[n - 1] : 0;
  return Normalised(row.cost[n - 1], options.normalization, path_len, m, n);
}

float DdtwDistance(SeqView a, SeqView b, const DtwOptions& options,
                   DtwScratch* scratch, float abandon_above, DtwStats* stats) {
  DerivativeTransform(a, &scratch->deriv_a);
  DerivativeTransform(b, &scratch->deriv_b);
  return DtwDistance(SeqView{scratch->deriv_a.data(), a.length, a.dims},
                     SeqView{scratch->deriv_b.data(), b.length, b.dims},
                     options, scratch, abandon_above, stats);
}

float ClipDtwDistance(SeqView query, SeqView clip, float warp_penalty,
                      float abandon_above, DtwScratch* scratch, int64_t* cells,
                      const ClipQueryBoxes* boxes) {
  const int n = query.length, m = clip.length;
  assert(boxes == nullptr || (boxes->length == n && boxes->dims == query.dims));
  std::vector<double>& limit = scratch->row_limit;
  if (boxes != nullptr) {
    if (!ClipRowLimits(*boxes, clip, abandon_above, scratch)) return kInf;
  } else {
    limit.assign(n, static_cast<double>(abandon_above));
  }
  BlockCosts costs(query, clip, scratch);
  int64_t computed = 0;
  float cost = kInf;
  const bool done = RunClipDp(n, m, limit.data(), warp_penalty, &costs, scratch,
                              &computed, &cost);
  if (cells != nullptr) *cells += computed;
  if (!done || cost > abandon_above) return kInf;
  return cost;
}

void BuildClipQueryBoxes(SeqView query, ClipQueryBoxes* out) {
  const int d = query.dims, n = query.length;
  const int nb = (n + kClipBoundRows - 1) / kClipBoundRows;
  out->dims = d;
  out->length = n;
  out->blocks = nb;
  out->stride = (nb + 3) / 4 * 4;
  const int stride = out->stride;
  out->lo.assign(static_cast<size_t>(d) * stride, 0.0f);
  out->hi.assign(static_cast<size_t>(d) * stride, 0.0f);
  for (int b = 0; b < nb; ++b) {
    const int i1 = std::min(n, (b + 1) * kClipBoundRows);
    for (int k = 0; k < d; ++k) {
      float lo = query.frame(b * kClipBoundRows)[k], hi = lo;
      for (int i = b * kClipBoundRows + 1; i < i1; ++i) {
        lo = std::min(lo, query.frame(i)[k]);
        hi = std::max(hi, query.frame(i)[k]);
      }
      out->lo[static_cast<size_t>(k) * stride + b] = lo;
      out->hi[static_cast<size_t>(k) * stride + b] = hi;
    }
  }
}

SubsequenceMatch BestSubsequence(SeqView query, SeqView series,
                                 const DtwOptions& options, DtwScratch* scratch,
                                 float abandon_above, DtwStats* stats) {
  SubsequenceMatch best;
  if (!RunSubsequence(query, series, options, scratch, abandon_above, stats)) {
    return best;
  }
  for (int j = 0; j < series.length; ++j) {
    if (scratch->end_cost[j] < best.distance) {
      best.distance = scratch->end_cost[j];
      best.start = scratch->end_start[j];
      best.end = j + 1;
    }
  }
  if (best.distance > abandon_above) return SubsequenceMatch();
  return best;
}

void BestSubsequences(SeqView query, SeqView series, int k,
                      const DtwOptions& options, DtwScratch* scratch,
                      float abandon_above, DtwStats* stats,
                      std::vector<SubsequenceMatch>* out) {
  out->clear();
  if (k <= 0) return;
  if (!RunSubsequence(query, series, options, scratch, abandon_above, stats)) {
    return;
  }
  const int n = series.length;
  std::vector<int> order;
  order.reserve(n);
  for (int j = 0; j < n; ++j) {
    if (scratch->end_cost[j] <= abandon_above) order.push_back(j);
  }
  const std::vector<float>& cost = scratch->end_cost;
  std::sort(order.begin(), order.end(), [&cost](int x, int y) {
    return cost[x] < cost[y] || (cost[x] == cost[y] && x < y);
  });
  for (int j : order) {
    const int start = scratch->end_start[j];
    const int end = j + 1;
    bool overlaps = false;
    for (const SubsequenceMatch& taken : *out) {
      if (start < taken.end && taken.start < end) {
        overlaps = true;
        break;
      }
    }
    if (overlaps) continue;
    out->push_back(SubsequenceMatch{cost[j], start, end});
    if (static_cast<int>(out->size()) == k) break;
  }
}

SubsequenceMatch DdtwBestSubsequence(SeqView query, SeqView series,
                                     const DtwOptions& options,
                                     DtwScratch* scratch, float abandon_above,
                                     DtwStats* stats) {
  DerivativeTransform(query, &scratch->deriv_a);
  DerivativeTransform(series, &scratch->deriv_b);
  return BestSubsequence(
      SeqView{scratch->deriv_a.data(), query.length, query.dims},
      SeqView{scratch->deriv_b.data(), series.length, series.dims}, options,
      scratch, abandon_above, stats);
}

float NormalizeLowerBound(float raw, int m, int n,
                          DtwNormalization normalization) {
  return static_cast<float>(raw / MaxDenominator(m, n, normalization));
}

float LbKim(SeqView a, SeqView b, const DtwOptions& options) {
  const int m = a.length;
  const int n = b.length;
  if (m <= 0 || n <= 0) return 0;
  float raw = SquaredDistance(a.frame(0), b.frame(0), a.dims);
  if (m > 1 || n > 1) {
    raw += SquaredDistance(a.frame(m - 1), b.frame(n - 1), a.dims);
  }
  return NormalizeLowerBound(raw, m, n, options.normalization);
}

void ComputeEnvelope(SeqView candidate, int query_length, int w,
                     std::vector<float>* lower, std::vector<float>* upper) {
  const int n = candidate.length;
  const int d = candidate.dims;
  const size_t size = static_cast<size_t>(std::max(0, query_length)) * d;
  lower->resize(size);
  upper->resize(size);
  for (int i = 0; i < query_length; ++i) {
    const int jlo = std::max(0, i - w);
    const int jhi = std::min(n - 1, i + w);
    float* lo = lower->data() + static_cast<size_t>(i) * d;
    float* hi = upper->data() + static_cast<size_t>(i) * d;
    std::fill(lo, lo + d, kInf);
    std::fill(hi, hi + d, -kInf);
    for (int j = jlo; j <= jhi; ++j) {
      const float* c = candidate.frame(j);
      for (int k = 0; k < d; ++k) {
        lo[k] = std::min(lo[k], c[k]);
        hi[k] = std::max(hi[k], c[k]);
      }
    }
  }
}

float LbKeoghFromEnvelope(SeqView query, const float* lower,
                          const float* upper) {
  const size_t size = static_cast<size_t>(query.length) * query.dims;
  float sum = 0;
  for (size_t t = 0; t < size; ++t) {
    const float q = query.data[t];
    if (q > upper[t]) {
      const float e = q - upper[t];
      sum += e * e;
    } else if (q < lower[t]) {
      const float e = lower[t] - q;
      sum += e * e;
    }
  }
  return sum;
}

float LbKeogh(SeqView query, SeqView candidate, const DtwOptions& options,
              DtwScratch* scratch) {
  const int m = query.length;
  const int n = candidate.length;
  if (m <= 0 || n <= 0) return 0;
  const int w = DtwBandHalfWidth(m, n, options);
  ComputeEnvelope(candidate, m, w, &scratch->lower, &scratch->upper);
  const float raw =
      LbKeoghFromEnvelope(query, scratch->lower.data(), scratch->upper.data());
  return NormalizeLowerBound(raw, m, n, options.normalization);
}

}  // namespace kinematch
