#include "core/two_level_matcher.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "core/ddtw.h"
#include "core/distance.h"

namespace kinematch {

namespace {
inline float SquaredDistance(const float* x, const float* y, int n) {
  return SquaredL2(x, y, n);
}
}  // namespace

TwoLevelOptions TwoLevelOptions::Paper() {
  TwoLevelOptions o;
  o.value_weight = 0.0f;
  o.interval_warp_penalty = 0.0f;
  o.open_begin_end = false;
  o.level2 = Level2::kArcs;
  return o;
}

bool TwoLevelOptions::IsValid(std::string* error) const {
  auto finite_nonnegative = [](float x) { return std::isfinite(x) && x >= 0; };
  if (!finite_nonnegative(w_d) || !finite_nonnegative(w_i) ||
      !finite_nonnegative(value_weight)) {
    *error = "w_d, w_i and value_weight must be finite and >= 0";
    return false;
  }
  if (!finite_nonnegative(interval_warp_penalty) ||
      !finite_nonnegative(frame_warp_penalty)) {
    *error = "step penalties must be finite and >= 0";
    return false;
  }
  for (float w : joint_weights) {
    if (!finite_nonnegative(w)) {
      *error = "joint weights must be finite and >= 0";
      return false;
    }
  }
  if (max_samples < 0 || corridor_margin < 0 || corridor_intervals < 0) {
    *error = "max_samples and corridor sizes must be >= 0";
    return false;
  }
  if (level2 != Level2::kArcs && level2 != Level2::kFrames &&
      level2 != Level2::kCorridor) {
    *error = "level2 must be arcs, frames or corridor";
    return false;
  }
  return true;
}

float ArcPairDistance(const KineticInterval& a, const KineticInterval& b,
                      const std::vector<float>& joint_weights, int max_samples,
                      int64_t* samples) {
  const int tracks = static_cast<int>(std::min(a.arcs.size(), b.arcs.size()));
  int m = std::max(1, std::min(a.length(), b.length()));
  if (max_samples > 0) m = std::min(m, max_samples);
  double sum = 0;
  for (int k = 0; k < m; ++k) {
    const float s = (k + 0.5f) / m;
    for (int t = 0; t < tracks; ++t) {
      const float w =
          t < static_cast<int>(joint_weights.size()) ? joint_weights[t] : 1.0f;
      if (w == 0) continue;
      const Eigen::Vector3f pa = a.arcs[t].Evaluate(s, a.length());
      const Eigen::Vector3f pb = b.arcs[t].Evaluate(s, b.length());
      sum += w * (pa - pb).squaredNorm();
    }
  }
  // One sample compares every track of a frame: one frame-pair cell.
  if (samples != nullptr) *samples += m;
  return static_cast<float>(sum / m);
}

namespace {
// Linear interpolation of frame x (fractional index) of a sequence into out.
inline void Sample(const float* data, int first, int last, float x, int dims,
                   float* out) {
  const int n = last - first;
  if (n <= 1) {
    std::copy_n(data + static_cast<size_t>(first) * dims, dims, out);
    return;
  }
  int i = static_cast<int>(x);
  if (i >= n - 1) i = n - 2;
  const float w = x - i;
  const float* p = data + static_cast<size_t>(first + i) * dims;
  const float* q = p + dims;
  for (int k = 0; k < dims; ++k) out[k] = p[k] + w * (q[k] - p[k]);
}
}  // namespace

float FramePairDistance(const float* a, int a0, int a1, const float* b, int b0,
                        int b1, int dims, int max_samples, int64_t* samples) {
  const int la = a1 - a0, lb = b1 - b0;
  int m = std::max(1, std::min(la, lb));
  if (max_samples > 0) m = std::min(m, max_samples);
  float pa[256], pb[256];
  assert(dims <= 256);
  double sum = 0;
  for (int k = 0; k < m; ++k) {
    // Instant k of m spans each interval end to end.
    const float s = m == 1 ? 0.5f : static_cast<float>(k) / (m - 1);
    Sample(a, a0, a1, s * (la - 1), dims, pa);
    Sample(b, b0, b1, s * (lb - 1), dims, pb);
    sum += SquaredL2(pa, pb, dims);
  }
  if (samples != nullptr) *samples += m;
  return static_cast<float>(sum / m);
}

namespace {

// Frame-level subsequence DTW of the query's frames against the candidate's,
// restricted per query interval i to the candidate frames of intervals
// [jlo[i], jhi[i]] (from the level-1 path) widened by the margin. Returns the
// cost divided by the query's frame count.
struct CorridorMatch {
  float distance;   // cost / query frames
  int first, last;  // candidate frames of the best path, last exclusive
};

// Per-dimension weights from omega into *weights: 3 pose dims per track
// (the frame layout of core/features.h), 1 for the root channels; empty
// when every joint weighs 1 (no joint_weights).
void CorridorWeights(const IntervalView& query, const TwoLevelOptions& options,
                     std::vector<float>* weights) {
  weights->clear();
  if (options.joint_weights.empty()) return;
  const int d = query.dims;
  weights->assign(d, 1.0f);
  const int tracks = query.tracks;
  for (int t = 0;
       t < tracks && t < static_cast<int>(options.joint_weights.size()); ++t) {
    for (int k = 0; k < 3 && 3 * t + k < d; ++k) {
      (*weights)[3 * t + k] = options.joint_weights[t];
    }
  }
}

// The end of the best path in the last DP row (costs `row`, indexed
// c - c0 + 1, allowed over [lo, hi)): the cheapest cell with an open end
// (the first of equals), else the last frame c1 if the corridor reaches it
// (+inf otherwise). `first` is left to CorridorStart.
CorridorMatch CorridorEnd(const float* row, int lo, int hi, int c0, int c1,
                          bool open_end) {
  CorridorMatch m{std::numeric_limits<float>::infinity(), c0, c1};
  if (open_end) {
    for (int c = lo; c < hi; ++c) {
      if (row[c - c0 + 1] < m.distance) {
        m.distance = row[c - c0 + 1];
        m.last = c + 1;
      }
    }
  } else if (hi == c1) {
    m.distance = row[c1 - c0];
  }
  return m;
}

// Each query row's corridor [lo, hi) of candidate frames, rows q0 .. q1 - 1
// into scratch->corridor_lo / corridor_hi (index r - q0): the candidate
// intervals jlo[i] .. jhi[i] of the row's query interval i, widened by
// corridor_intervals and corridor_margin, within [c0, c1). *span_lo /
// *span_hi: the least lo and the greatest hi.
void CorridorRanges(const IntervalView& query, const IntervalView& candidate,
                    const TwoLevelOptions& options, const int* jlo,
                    const int* jhi, TwoLevelScratch* scratch, int* span_lo,
                    int* span_hi) {
  const int q0 = query.intervals[0].start;
  const int q1 = query.intervals[query.count - 1].end;
  const int c0 = candidate.intervals[0].start;
  const int c1 = candidate.intervals[candidate.count - 1].end;
  scratch->corridor_lo.resize(q1 - q0);
  scratch->corridor_hi.resize(q1 - q0);
  *span_lo = c1;
  *span_hi = c0;
  int qi = 0;
  for (int r = q0; r < q1; ++r) {
    while (r >= query.intervals[qi].end) ++qi;
    const int jl = std::max(0, jlo[qi] - options.corridor_intervals);
    const int jh =
        std::min(candidate.count - 1, jhi[qi] + options.corridor_intervals);
    const int lo =
        std::max(c0, candidate.intervals[jl].start - options.corridor_margin);
    const int hi =
        std::min(c1, candidate.intervals[jh].end + options.corridor_margin);
    scratch->corridor_lo[r - q0] = lo;
    scratch->corridor_hi[r - q0] = hi;
    *span_lo = std::min(*span_lo, lo);
    *span_hi = std::max(*span_hi, hi);
  }
}

// The candidate's frames span_lo .. span_hi - 1 transposed for
// SquaredL2BlockStrided, each dimension scaled by the square root of its
// weight (none without joint weights), columns padded with zeros to a
// multiple of kL2BlockColumns: scratch->corridor_t, d x the returned stride.
int TransposeCorridor(const IntervalView& candidate,
                      const std::vector<float>& root_weights, int span_lo,
                      int span_hi, TwoLevelScratch* scratch) {
  const int d = candidate.dims;
  const int cols = std::max(0, span_hi - span_lo);
  const int stride =
      (cols + kL2BlockColumns - 1) / kL2BlockColumns * kL2BlockColumns;
  std::vector<float>& yt = scratch->corridor_t;
  yt.assign(static_cast<size_t>(d) * stride, 0.0f);
  for (int c = 0; c < cols; ++c) {
    const float* y = candidate.frames + static_cast<size_t>(span_lo + c) * d;
    for (int k = 0; k < d; ++k) {
      yt[static_cast<size_t>(k) * stride + c] =
          root_weights.empty() ? y[k] : y[k] * root_weights[k];
    }
  }
  return stride;
}

// Sets the cells of the previous row's storage that a row over [lo, hi)
// reads (columns lo - 1 to hi - 1) but that lie outside the previous row's
// corridor [prev_lo, prev_hi) to +inf (CorridorRow).
void ClearOutsidePrevious(float* prev, int lo, int hi, int prev_lo, int prev_hi,
                          int c0) {
  const float kInf = std::numeric_limits<float>::infinity();
  for (int c = lo - 1; c < std::min(hi, prev_lo); ++c) prev[c - c0 + 1] = kInf;
  for (int c = std::max(lo - 1, prev_hi); c < hi; ++c) prev[c - c0 + 1] = kInf;
}

// One corridor cell, into *out: its cost plus the least of the diagonal,
// the cell above plus the penalty and *left (the cell to the left plus the
// penalty), which then becomes this cell plus the penalty; *least keeps the
// row's least cell. Returns the cell.
inline float CorridorStep(float cost, float diag, float above, float penalty,
                          float* left, float* least, float* out) {
  const float v = cost + std::min(std::min(diag, above + penalty), *left);
  *out = v;
  *left = v + penalty;
  *least = std::min(*least, v);
  return v;
}

// One DP row of CorridorDtw over its corridor [lo, hi): costs cost[c - base]
// (c in [lo, hi)), the previous row's cells allowed over [prev_lo, prev_hi)
// (none on the first row, `first`), storage index c - c0 + 1 (0 a
// sentinel). Returns the row's least cell.
//
// The previous row's storage outside [prev_lo, prev_hi) holds older rows'
// cells; those this row reads (index lo - c0 to hi - c0) are set to +inf
// first, so that every cell is its cost plus the least of the diagonal,
// up + penalty and left + penalty with no range checks (+inf where a
// neighbour is not allowed, as the checks gave) and no branches: which
// neighbour it took is recovered afterwards, for the best path alone
// (CorridorStart).
float CorridorRow(const float* cost, int base, int lo, int hi, int c0,
                  bool first, bool open_begin_end, float penalty, float* prev,
                  int prev_lo, int prev_hi, float* curr) {
  const float kInf = std::numeric_limits<float>::infinity();
  curr[lo - c0] = kInf;
  float row_min = kInf;
  if (first) {
    for (int c = lo; c < hi; ++c) {
      const int s = c - c0 + 1;
      const float best =
          (open_begin_end || c == c0) ? 0.0f : curr[s - 1] + penalty;
      curr[s] = cost[c - base] + best;
      row_min = std::min(row_min, curr[s]);
    }
    return row_min;
  }
  ClearOutsidePrevious(prev, lo, hi, prev_lo, prev_hi, c0);
  float left = kInf;  // curr[s - 1] + penalty
  for (int c = lo; c < hi; ++c) {
    const int s = c - c0 + 1;
    CorridorStep(cost[c - base], prev[s - 1], prev[s], penalty, &left, &row_min,
                 &curr[s]);
  }
  return row_min;
}

// Two DP rows of CorridorDtw over the same corridor [lo, hi), a then b
// (b's previous row is a): CorridorRow's cells for each, computed side by
// side, b one column behind a in effect, so that the two rows' chains of
// dependent additions overlap. b's cell takes a's as its diagonal and up,
// the same floats CorridorRow would read from a's storage. *min_a and
// *min_b: each row's least cell.
void CorridorRowPair(const float* cost_a, const float* cost_b, int base, int lo,
                     int hi, int c0, float penalty, float* prev, int prev_lo,
                     int prev_hi, float* row_a, float* row_b, float* min_a,
                     float* min_b) {
  const float kInf = std::numeric_limits<float>::infinity();
  ClearOutsidePrevious(prev, lo, hi, prev_lo, prev_hi, c0);
  row_a[lo - c0] = kInf;
  row_b[lo - c0] = kInf;
  float left_a = kInf, left_b = kInf, diag_b = kInf;
  float least_a = kInf, least_b = kInf;
  for (int c = lo; c < hi; ++c) {
    const int s = c - c0 + 1;
    const float va = CorridorStep(cost_a[c - base], prev[s - 1], prev[s],
                                  penalty, &left_a, &least_a, &row_a[s]);
    CorridorStep(cost_b[c - base], diag_b, va, penalty, &left_b, &least_b,
                 &row_b[s]);
    diag_b = va;
  }
  *min_a = least_a;
  *min_b = least_b;
}

// The first candidate frame of the best path ending at column `end` of the
// last row, walked back through the rows CorridorDtw kept (row r's cells
// over [lo_of[r], hi_of[r]) at hist + offset[r]): at each cell the
// neighbour the DP took, the diagonal unless up + penalty is less, then
// left + penalty unless it is less still (the same floats, compared in the
// order the forward pass once did); on the first row the path starts where
// it stands with a free beginning, else at c0.
int CorridorStart(const float* hist, const int* offset, const int* lo_of,
                  const int* hi_of, int rows, int c0, bool open_begin,
                  float penalty, int end) {
  const float kInf = std::numeric_limits<float>::infinity();
  auto at = [&](int r, int c) {
    return c >= lo_of[r] && c < hi_of[r] ? hist[offset[r] + c - lo_of[r]]
                                         : kInf;
  };
  int r = rows - 1, c = end;
  while (r > 0) {
    const float diag = at(r - 1, c - 1);
    const float up = at(r - 1, c) + penalty;
    const float left = c > lo_of[r] ? at(r, c - 1) + penalty : kInf;
    float best = diag;
    int step = 0;  // 0 diagonal, 1 up, 2 left
    if (up < best) {
      best = up;
      step = 1;
    }
    if (left < best) step = 2;
    if (step != 1) --c;
    if (step != 2) --r;
  }
  return open_begin ? c : c0;
}

// The cell costs of CorridorDtw's query rows b .. b + rows - 1 (q0 = the
// query's first frame) over the union of their corridors, in whole tiles of
// kL2BlockColumns from span_lo: scratch->corridor_cells, rows x *n, column
// 0 at tile offset *t0 of the transposed candidate (stride wide). Each
// query frame is scaled by the root weights first, when there are any.
void CorridorBlockCells(const IntervalView& query,
                        const std::vector<float>& root_weights, int b, int rows,
                        int span_lo, int span_hi, int stride,
                        TwoLevelScratch* scratch, int* t0, int* n) {
  const int d = query.dims;
  const int q0 = query.intervals[0].start;
  const int* lo_of = scratch->corridor_lo.data();
  const int* hi_of = scratch->corridor_hi.data();
  int ulo = span_hi, uhi = span_lo;
  for (int k = 0; k < rows; ++k) {
    ulo = std::min(ulo, lo_of[b - q0 + k]);
    uhi = std::max(uhi, hi_of[b - q0 + k]);
  }
  *t0 = std::max(0, ulo - span_lo) / kL2BlockColumns * kL2BlockColumns;
  const int t1 =
      std::min(stride, (std::max(0, uhi - span_lo) + kL2BlockColumns - 1) /
                           kL2BlockColumns * kL2BlockColumns);
  *n = std::max(0, t1 - *t0);
  scratch->corridor_cells.resize(static_cast<size_t>(rows) * *n);
  const float* x = query.frames + static_cast<size_t>(b) * d;
  if (!root_weights.empty()) {
    scratch->corridor_x.assign(x, x + static_cast<size_t>(rows) * d);
    for (int k = 0; k < rows * d; ++k) {
      scratch->corridor_x[k] *= root_weights[k % d];
    }
    x = scratch->corridor_x.data();
  }
  if (*n > 0) {
    SquaredL2BlockStrided(x, rows, scratch->corridor_t.data() + *t0, stride, *n,
                          d, scratch->corridor_cells.data());
  }
}

// jlo / jhi: per query interval, its candidate intervals on the level-1
// path. abandon_raw: the DP stops (distance +inf) once a row's minimum
// exceeds it. The cells' costs come kL2BlockRows query rows at a time from
// SquaredL2BlockStrided over the union of the rows' corridors (the
// candidate's frames transposed once per match), so they equal the
// per-cell squared distance to the rounding of one fused multiply-add per
// term; a joint weight w scales both sides' dimensions by sqrt(w).
CorridorMatch CorridorDtw(const IntervalView& query,
                          const IntervalView& candidate,
                          const TwoLevelOptions& options, const int* jlo,
                          const int* jhi, double abandon_raw,
                          TwoLevelScratch* scratch, int64_t* cells) {
  const int q0 = query.intervals[0].start;
  const int q1 = query.intervals[query.count - 1].end;
  const int c0 = candidate.intervals[0].start;
  const int c1 = candidate.intervals[candidate.count - 1].end;
  const int width = c1 - c0;
  const float kInf = std::numeric_limits<float>::infinity();
  std::vector<float>& root_weights = scratch->dim_weights;
  CorridorWeights(query, options, &root_weights);
  for (float& w : root_weights) w = std::sqrt(w);
  int span_lo, span_hi;
  CorridorRanges(query, candidate, options, jlo, jhi, scratch, &span_lo,
                 &span_hi);
  const int stride =
      TransposeCorridor(candidate, root_weights, span_lo, span_hi, scratch);
  scratch->row0.assign(width + 1, kInf);
  scratch->row1.assign(width + 1, kInf);
  scratch->row2.assign(width + 1, kInf);
  float* prev = scratch->row0.data();  // index c - c0 + 1; 0 is a sentinel
  float* curr = scratch->row1.data();
  float* next = scratch->row2.data();  // a pair's second row
  int prev_lo = 0, prev_hi = 0;        // allowed [lo, hi) of the last row
  const int* lo_of = scratch->corridor_lo.data();
  const int* hi_of = scratch->corridor_hi.data();
  // Every row's cells, kept for CorridorStart: row r - q0 at offset[r - q0].
  std::vector<int>& offset = scratch->corridor_offset;
  offset.resize(q1 - q0);
  int total = 0;
  for (int r = 0; r < q1 - q0; ++r) {
    offset[r] = total;
    total += std::max(0, hi_of[r] - lo_of[r]);
  }
  scratch->corridor_hist.resize(total);
  float* hist = scratch->corridor_hist.data();
  for (int b = q0; b < q1; b += kL2BlockRows) {
    const int rows = std::min(kL2BlockRows, q1 - b);
    int t0, n;
    CorridorBlockCells(query, root_weights, b, rows, span_lo, span_hi, stride,
                       scratch, &t0, &n);
    // One finished row r (its cells in `row`, least `row_min`): counted,
    // checked, kept. False when it abandons.
    auto finish = [&](int r, int lo, int hi, const float* row, float row_min) {
      *cells += hi - lo;
      if (static_cast<double>(row_min) > abandon_raw) return false;
      if (hi > lo) {
        std::copy(row + (lo - c0 + 1), row + (hi - c0 + 1),
                  hist + offset[r - q0]);
      }
      return true;
    };
    for (int k = 0; k < rows;) {
      const int r = b + k;
      const int lo = lo_of[r - q0], hi = hi_of[r - q0];
      const float* cost =
          scratch->corridor_cells.data() + static_cast<size_t>(k) * n;
      // Two rows of one query interval (the same corridor) side by side.
      if (k + 1 < rows && r != q0 && lo_of[r + 1 - q0] == lo &&
          hi_of[r + 1 - q0] == hi) {
        float min_a, min_b;
        CorridorRowPair(cost, cost + n, span_lo + t0, lo, hi, c0,
                        options.frame_warp_penalty, prev, prev_lo, prev_hi,
                        curr, next, &min_a, &min_b);
        if (!finish(r, lo, hi, curr, min_a) ||
            !finish(r + 1, lo, hi, next, min_b)) {
          return CorridorMatch{kInf, -1, -1};
        }
        std::swap(prev, next);  // the pair's second row is the last
        k += 2;
      } else {
        const float row_min = CorridorRow(
            cost, span_lo + t0, lo, hi, c0, r == q0, options.open_begin_end,
            options.frame_warp_penalty, prev, prev_lo, prev_hi, curr);
        if (!finish(r, lo, hi, curr, row_min)) {
          return CorridorMatch{kInf, -1, -1};
        }
        std::swap(prev, curr);
        k += 1;
      }
      prev_lo = lo;
      prev_hi = hi;
    }
  }
  CorridorMatch m = CorridorEnd(prev, prev_lo, prev_hi, c0, c1,
                                options.open_begin_end || options.open_end);
  if (std::isfinite(m.distance)) {
    m.first = CorridorStart(hist, offset.data(), lo_of, hi_of, q1 - q0, c0,
                            options.open_begin_end, options.frame_warp_penalty,
                            m.last - 1);
  }
  m.distance /= std::max(1, q1 - q0);
  return m;
}

}  // namespace

void SampleArcs(const KineticInterval* intervals, int count,
                std::vector<float>* out) {
  out->clear();
  if (count == 0) return;
  const int tracks = static_cast<int>(intervals[0].arcs.size());
  out->reserve(static_cast<size_t>(count) * tracks * kArcSamples * 3);
  for (int i = 0; i < count; ++i) {
    const KineticInterval& ki = intervals[i];
    for (int t = 0; t < tracks; ++t) {
      for (int k = 0; k < kArcSamples; ++k) {
        const Eigen::Vector3f p =
            ki.arcs[t].Evaluate((k + 0.5f) / kArcSamples, ki.length());
        out->insert(out->end(), {p.x(), p.y(), p.z()});
      }
    }
  }
}

namespace {
// Level-2 arc distance from precomputed samples (see SampleArcs).
float SampledPairDistance(const float* a, const float* b, int tracks,
                          const std::vector<float>& weights) {
  double sum = 0;
  for (int t = 0; t < tracks; ++t) {
    const float w = t < static_cast<int>(weights.size()) ? weights[t] : 1.0f;
    if (w == 0) continue;
    const float* x = a + static_cast<size_t>(t) * kArcSamples * 3;
    const float* y = b + static_cast<size_t>(t) * kArcSamples * 3;
    sum += w * SquaredDistance(x, y, kArcSamples * 3);
  }
  return static_cast<float>(sum / kArcSamples);
}
}  // namespace

namespace {

// The DerivativeTransform rows MatchTwoLevel reads for `v`: v.derivs for
// runs of 3 or more intervals (whose end rows are read from their
// neighbours, IntervalView::derivs), else the run's own transform in *own.
const float* DerivativeRows(const IntervalView& v, std::vector<float>* own) {
  if (v.derivs != nullptr && v.count >= 3) return v.derivs;
  DerivativeTransform(SeqView{v.means, v.count, v.dims}, own);
  return own->data();
}

// Row i of a run of `count` intervals in DerivativeRows' output.
const float* DerivativeRow(const float* rows, int count, int d, int i) {
  if (count >= 3) i = std::clamp(i, 1, count - 2);
  return rows + static_cast<size_t>(i) * d;
}

}  // namespace

void Level1Rows(const IntervalView& v, float value_weight,
                std::vector<float>* out, std::vector<float>* derivs) {
  const int d = v.dims, w = 2 * d;
  const float* rows = DerivativeRows(v, derivs);
  const float root_alpha = std::sqrt(value_weight);
  out->resize(static_cast<size_t>(v.count) * w);
  for (int i = 0; i < v.count; ++i) {
    float* row = out->data() + static_cast<size_t>(i) * w;
    const float* dq = DerivativeRow(rows, v.count, d, i);
    for (int k = 0; k < d; ++k) {
      row[k] = dq[k];
      row[d + k] = root_alpha * v.means[static_cast<size_t>(i) * d + k];
    }
  }
}

namespace {

// The candidate's level-1 rows [dc, sqrt(alpha) c] transposed into lc
// (w = 2d rows of np floats; columns past n are zeros whose costs are never
// read).
void TransposedLevel1Rows(const IntervalView& candidate, float root_alpha,
                          int np, TwoLevelScratch* scratch) {
  const int n = candidate.count, d = candidate.dims, w = 2 * d;
  const float* candidate_derivs = DerivativeRows(candidate, &scratch->dc);
  scratch->lc.resize(static_cast<size_t>(w) * np);
  float* lc = scratch->lc.data();
  for (int j = 0; j < n; ++j) {
    const float* dc = DerivativeRow(candidate_derivs, n, d, j);
    const float* mean = candidate.means + static_cast<size_t>(j) * d;
    for (int k = 0; k < d; ++k) {
      lc[static_cast<size_t>(k) * np + j] = dc[k];
      lc[static_cast<size_t>(d + k) * np + j] = root_alpha * mean[k];
    }
  }
  for (int k = 0; k < w; ++k) {
    std::fill(lc + static_cast<size_t>(k) * np + n,
              lc + static_cast<size_t>(k + 1) * np, 0.0f);
  }
}

// Level 1: (D)DTW on the interval means into scratch->cost (m x n
// accumulated costs). Returns the number of rows filled: m, or fewer when a
// row minimum exceeded abandon_l1 (the match is abandoned). *cost_rows: the
// rows whose cell costs were computed (the filled ones rounded up to a
// whole block of kL2BlockRows, at most m), for the cell count.
int FillLevel1(const IntervalView& query, const IntervalView& candidate,
               float value_weight, float penalty, bool open_begin,
               double abandon_l1, TwoLevelScratch* scratch, int* cost_rows) {
  const int m = query.count, n = candidate.count, d = query.dims;
  // The cell cost |dq - dc|^2 + alpha |q - c|^2 is one squared distance
  // between rows [dq, sqrt(alpha) q] and [dc, sqrt(alpha) c] of w = 2d
  // floats: the query's as rows (Level1Rows, m x w; built once per search by
  // the caller, or here), the candidate's transposed (lc, w x np, padded),
  // so SquaredL2Block fills kL2BlockRows cost rows a call, just before the
  // DP reaches them (an abandoned match costs its rows).
  const int w = 2 * d;
  const float root_alpha = std::sqrt(value_weight);
  const float* lq = query.level1_rows;
  if (lq == nullptr || query.level1_value_weight != value_weight) {
    Level1Rows(query, value_weight, &scratch->lq, &scratch->dq);
    lq = scratch->lq.data();
  }
  // Columns up to a multiple of kL2BlockColumns.
  const int np = (n + kL2BlockColumns - 1) / kL2BlockColumns * kL2BlockColumns;
  TransposedLevel1Rows(candidate, root_alpha, np, scratch);
  const float* lc = scratch->lc.data();
  // Cost rows live in a ring of two blocks: a pair of DP rows may straddle
  // blocks, and a block is computed when the DP first needs one of its rows.
  constexpr int kRing = 2 * kL2BlockRows;
  scratch->cells.resize(static_cast<size_t>(kRing) * np);
  *cost_rows = 0;
  auto cost_row = [&](int i) {
    if (i >= *cost_rows) {
      const int rows = std::min(kL2BlockRows, m - i);
      SquaredL2Block(
          lq + static_cast<size_t>(i) * w, rows, lc, np, w,
          scratch->cells.data() + static_cast<size_t>(i % kRing) * np);
      *cost_rows = i + rows;
    }
    return static_cast<const float*>(scratch->cells.data() +
                                     static_cast<size_t>(i % kRing) * np);
  };
  scratch->cost.resize(static_cast<size_t>(m) * n);
  float* D = scratch->cost.data();
  // Row 0: free or paid beginning.
  {
    const float* cell = cost_row(0);
    D[0] = cell[0];
    for (int j = 1; j < n; ++j) {
      D[j] = cell[j] + (open_begin ? 0.0f : D[j - 1] + penalty);
    }
    if (static_cast<double>(*std::min_element(D, D + n)) > abandon_l1) {
      return 1;
    }
  }
  // D[i][j] = c + min(up + penalty, diagonal, left + penalty), computed as
  // min(c + min(up + penalty, diagonal), left + (c + penalty)): equal to
  // rounding, and the left term, the only one carried along the row, costs
  // one add and one min a cell. Rows go in pairs, the second one column
  // behind the first in effect, so the two rows' chains overlap (the second
  // reads the first's cell j as soon as it is final).
  int i = 1;
  for (; i + 1 < m; i += 2) {
    const float* ca = cost_row(i);
    const float* cb = cost_row(i + 1);
    const float* up = D + static_cast<size_t>(i - 1) * n;
    float* ra = D + static_cast<size_t>(i) * n;
    float* rb = ra + n;
    float la = ca[0] + (up[0] + penalty);
    float lb = cb[0] + (la + penalty);
    ra[0] = la;
    rb[0] = lb;
    float min_a = la, min_b = lb;
    for (int j = 1; j < n; ++j) {
      const float diag_b = la;  // ra[j - 1]
      la = std::min(ca[j] + std::min(up[j] + penalty, up[j - 1]),
                    la + (ca[j] + penalty));
      ra[j] = la;
      lb = std::min(cb[j] + std::min(la + penalty, diag_b),
                    lb + (cb[j] + penalty));
      rb[j] = lb;
      min_a = std::min(min_a, la);
      min_b = std::min(min_b, lb);
    }
    if (static_cast<double>(min_a) > abandon_l1) return i + 1;
    if (static_cast<double>(min_b) > abandon_l1) return i + 2;
  }
  if (i < m) {  // the last row, alone
    const float* cell = cost_row(i);
    const float* up = D + static_cast<size_t>(i - 1) * n;
    float* row = D + static_cast<size_t>(i) * n;
    float left = cell[0] + (up[0] + penalty);
    row[0] = left;
    float row_min = left;
    for (int j = 1; j < n; ++j) {
      left = std::min(cell[j] + std::min(up[j] + penalty, up[j - 1]),
                      left + (cell[j] + penalty));
      row[j] = left;
      row_min = std::min(row_min, left);
    }
    if (static_cast<double>(row_min) > abandon_l1) return i + 1;
  }
  return m;
}

// One step back along the level-1 path through the accumulated costs D
// (rows of n): the predecessor FillLevel1 took (diagonal on ties, then up).
// Returns false at the path's start: row 0 with a free beginning, else (0, 0).
bool StepBack(const float* D, int n, float penalty, bool open_begin, int* i,
              int* j) {
  if (*i == 0 && (open_begin || *j == 0)) return false;
  if (*i == 0) {
    --*j;
    return true;
  }
  if (*j == 0) {
    --*i;
    return true;
  }
  const float up = D[static_cast<size_t>(*i - 1) * n + *j] + penalty;
  const float left = D[static_cast<size_t>(*i) * n + *j - 1] + penalty;
  const float diag = D[static_cast<size_t>(*i - 1) * n + *j - 1];
  if (diag <= up && diag <= left) {
    --*i;
    --*j;
  } else if (up <= left) {
    --*i;
  } else {
    --*j;
  }
  return true;
}

// Level 2 by the frame corridor along the level-1 path (jlo / jhi, as
// CorridorDtw), whose level-1 cost is sim: fills result's distance, level1,
// level2 and frames, and adds the corridor's cells. False when the corridor
// is abandoned against abandon_above (result.cells still counts it).
bool ScoreCorridor(const IntervalView& query, const IntervalView& candidate,
                   const TwoLevelOptions& options, float abandon_above,
                   const int* jlo, const int* jhi, float sim,
                   TwoLevelScratch* scratch, TwoLevelResult* result) {
  const int m = query.count;
  int64_t cells = 0;
  // distance = w_d * level1 + w_i * corridor distance (per query frame).
  const double budget = static_cast<double>(abandon_above) -
                        static_cast<double>(options.w_d) * (sim / m);
  const double abandon_raw =
      options.w_i > 0 ? budget / options.w_i *
                                std::max(1, query.intervals[m - 1].end -
                                                query.intervals[0].start) *
                                (1.0 + 1e-6) +
                            1e-6
                      : std::numeric_limits<double>::infinity();
  const CorridorMatch cm = CorridorDtw(query, candidate, options, jlo, jhi,
                                       abandon_raw, scratch, &cells);
  result->cells += cells;
  result->cell_dims += cells * query.dims;
  if (!std::isfinite(cm.distance)) return false;
  const float inv_m = 1.0f / m;
  result->first_frame = cm.first;
  result->last_frame = cm.last;
  result->level1 = sim * inv_m;
  result->level2 =
      static_cast<float>(static_cast<double>(cm.distance) * m) * inv_m;
  result->distance =
      options.w_d * result->level1 + options.w_i * result->level2;
  return true;
}

// Level 2 of one pair on the level-1 path, query interval i against
// candidate interval j (by frames or by arcs, as options.level2 says; not
// the corridor), times their length ratio; adds the samples it compared.
float Level2Pair(const IntervalView& query, const IntervalView& candidate,
                 const TwoLevelOptions& options, int i, int j,
                 int64_t* samples) {
  const FrameRange& a = query.intervals[i];
  const FrameRange& b = candidate.intervals[j];
  const int la = std::max(1, a.length()), lb = std::max(1, b.length());
  const float ratio = static_cast<float>(std::max(la, lb)) /
                      static_cast<float>(std::min(la, lb));
  if (options.level2 == Level2::kFrames && query.frames != nullptr &&
      candidate.frames != nullptr) {
    return ratio * FramePairDistance(query.frames, a.start, a.end,
                                     candidate.frames, b.start, b.end,
                                     query.dims, options.max_samples, samples);
  }
  assert(query.samples != nullptr && candidate.samples != nullptr);
  const int tracks = query.tracks;
  const size_t stride = static_cast<size_t>(tracks) * kArcSamples * 3;
  *samples += kArcSamples;
  return ratio * SampledPairDistance(query.samples + i * stride,
                                     candidate.samples + j * stride, tracks,
                                     options.joint_weights);
}

// The column of the level-1 path's end in the last row of D (m x n): the
// cheapest with an open end, else the last.
int Level1End(const float* D, int m, int n, bool open_end) {
  int end = n - 1;
  if (open_end) {
    float best = std::numeric_limits<float>::infinity();
    for (int j = 0; j < n; ++j) {
      const float v = D[static_cast<size_t>(m - 1) * n + j];
      if (v < best) {
        best = v;
        end = j;
      }
    }
  }
  return end;
}

}  // namespace

TwoLevelResult MatchTwoLevel(const IntervalView& query,
                             const IntervalView& candidate,
                             const TwoLevelOptions& options,
                             float abandon_above, TwoLevelScratch* scratch,
                             Level1Path* path) {
  assert(query.count >= 1 && candidate.count >= 1);
  assert(query.dims == candidate.dims && query.tracks == candidate.tracks);
  const int m = query.count, n = candidate.count, d = query.dims;
  TwoLevelResult result;
  const float kInf = std::numeric_limits<float>::infinity();
  const float penalty = options.interval_warp_penalty;
  // distance = w_d * level1 / m + w_i * level2 / m with level2 >= 0, so a
  // level-1 row minimum above this proves distance > abandon_above. The
  // slack keeps float rounding of the quotients from abandoning a tie.
  const double abandon_l1 =
      options.w_d > 0
          ? static_cast<double>(abandon_above) * m / options.w_d * (1.0 + 1e-6)
          : std::numeric_limits<double>::infinity();
  TwoLevelResult abandoned;
  abandoned.distance = abandoned.level1 = abandoned.level2 = kInf;
  int cost_rows = 0;
  const int rows =
      FillLevel1(query, candidate, options.value_weight, penalty,
                 options.open_begin_end, abandon_l1, scratch, &cost_rows);
  if (rows < m) {
    abandoned.cells = static_cast<int64_t>(cost_rows) * n;
    abandoned.cell_dims = abandoned.cells * d * 2;
    return abandoned;
  }
  const float* D = scratch->cost.data();
  result.cells += static_cast<int64_t>(m) * n;
  result.cell_dims += static_cast<int64_t>(m) * n * d * 2;
  const int end =
      Level1End(D, m, n, options.open_begin_end || options.open_end);
  const float sim = D[static_cast<size_t>(m - 1) * n + end];

  // Level 2 along the path, walked back from (m-1, end).
  int64_t samples = 0;
  double refine = 0;
  const bool corridor = options.level2 == Level2::kCorridor &&
                        query.frames != nullptr && candidate.frames != nullptr;
  scratch->jlo.assign(m, n);
  scratch->jhi.assign(m, -1);
  // w_d * sim + w_i * refine (both unnormalised) above this proves distance
  // > abandon_above.
  const double abandon_total =
      static_cast<double>(abandon_above) * m * (1.0 + 1e-6) + 1e-9;
  int i = m - 1, j = end;
  while (true) {
    scratch->jlo[i] = std::min(scratch->jlo[i], j);
    scratch->jhi[i] = std::max(scratch->jhi[i], j);
    // The corridor is scored below, as a whole.
    if (!corridor) {
      refine += Level2Pair(query, candidate, options, i, j, &samples);
    }
    // Every pair adds >= 0, so a partial sum past the bound proves distance
    // > abandon_above (the slack as for level 1).
    if (!corridor && options.w_i > 0 &&
        (options.w_d * static_cast<double>(sim) + options.w_i * refine) >
            abandon_total) {
      abandoned.cells = result.cells + samples;
      abandoned.cell_dims =
          result.cell_dims +
          samples * (options.level2 == Level2::kFrames ? d : 3);
      return abandoned;
    }
    if (!StepBack(D, n, penalty, options.open_begin_end, &i, &j)) break;
  }
  result.first = j;
  result.last = end + 1;
  if (path != nullptr) {
    path->sim = sim;
    path->first = result.first;
    path->last = result.last;
    path->jlo = scratch->jlo;
    path->jhi = scratch->jhi;
  }
  if (corridor) {
    if (!ScoreCorridor(query, candidate, options, abandon_above,
                       scratch->jlo.data(), scratch->jhi.data(), sim, scratch,
                       &result)) {
      abandoned.cells = result.cells + samples;
      abandoned.cell_dims = abandoned.cells * d;
      return abandoned;
    }
    return result;
  }
  result.cells += samples;
  result.cell_dims += samples * (options.level2 == Level2::kFrames ? d : 3);
  const float inv_m = 1.0f / m;
  result.level1 = sim * inv_m;
  result.level2 = static_cast<float>(refine) * inv_m;
  result.distance = options.w_d * result.level1 + options.w_i * result.level2;
  return result;
}

TwoLevelResult MatchCorridorOnPath(const IntervalView& query,
                                   const IntervalView& candidate,
                                   const TwoLevelOptions& options,
                                   const Level1Path& path, float abandon_above,
                                   TwoLevelScratch* scratch) {
  assert(query.frames != nullptr && candidate.frames != nullptr);
  assert(static_cast<int>(path.jlo.size()) == query.count);
  TwoLevelResult result;
  result.first = path.first;
  result.last = path.last;
  if (!ScoreCorridor(query, candidate, options, abandon_above, path.jlo.data(),
                     path.jhi.data(), path.sim, scratch, &result)) {
    result.distance = result.level1 = result.level2 =
        std::numeric_limits<float>::infinity();
    result.first_frame = result.last_frame = -1;
  }
  return result;
}

DdtwOnIntervalsResult MatchDdtwOnIntervals(const IntervalView& a,
                                           const IntervalView& b,
                                           TwoLevelScratch* scratch,
                                           DtwScratch* dtw_scratch) {
  assert(a.count >= 1 && b.count >= 1 && a.dims == b.dims);
  assert(a.frames != nullptr && b.frames != nullptr);
  const int m = a.count, n = b.count, d = a.dims;
  const double never = std::numeric_limits<double>::infinity();
  int cost_rows = 0;
  FillLevel1(a, b, /*value_weight=*/0.0f, /*penalty=*/0.0f,
             /*open_begin=*/false, never, scratch, &cost_rows);
  const float* D = scratch->cost.data();
  DdtwOnIntervalsResult r;
  r.cells = static_cast<int64_t>(m) * n;
  double total = D[static_cast<size_t>(m) * n - 1];
  DtwOptions dtw;
  dtw.normalization = DtwNormalization::kSumOfLengths;
  DtwStats stats;
  int i = m - 1, j = n - 1;
  do {
    const FrameRange& ka = a.intervals[i];
    const FrameRange& kb = b.intervals[j];
    total += DdtwDistance(
        SeqView{a.frames + static_cast<size_t>(ka.start) * d, ka.length(), d},
        SeqView{b.frames + static_cast<size_t>(kb.start) * d, kb.length(), d},
        dtw, dtw_scratch, std::numeric_limits<float>::infinity(), &stats);
  } while (StepBack(D, n, 0.0f, /*open_begin=*/false, &i, &j));
  r.cells += stats.cells;
  r.distance = static_cast<float>(total / m);
  return r;
}

}  // namespace kinematch
