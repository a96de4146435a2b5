#include "core/sketch_bound.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <utility>
#include <vector>
#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "core/clip_sketch.h"

namespace kinematch {
namespace {

// Twice float's unit roundoff: every rounding error term below is charged
// at this rate, a margin over the textbook bounds.
constexpr double kU = 1.0 / (1 << 23);

bool Finite(const float* x, int n) {
  for (int j = 0; j < n; ++j) {
    if (!std::isfinite(x[j])) return false;
  }
  return true;
}

}  // namespace

void SketchBound::FreeDeleter::operator()(float* p) const { std::free(p); }

std::unique_ptr<SketchBound> SketchBound::Build(const float* sketches, int num,
                                                int dims, int rank,
                                                const int* frames, int block) {
  if (num <= 0 || dims <= 0) return nullptr;
  const int64_t rows = static_cast<int64_t>(num) * kSketchFrames;
  // The sample: up to kSample rows, evenly spaced, finite ones only.
  constexpr int64_t kSample = 16384;
  const int64_t step = std::max<int64_t>(1, rows / kSample);
  std::vector<int64_t> sample;
  for (int64_t r = 0; r < rows; r += step) {
    if (Finite(sketches + r * dims, dims)) sample.push_back(r);
  }
  if (sample.empty()) return nullptr;
  std::unique_ptr<SketchBound> b(new SketchBound);
  b->num_ = num;
  b->dims_ = dims;
  b->rank_ = std::clamp(rank, 1, dims);
  b->mean_.assign(dims, 0.0);
  for (int64_t r : sample) {
    const float* x = sketches + r * dims;
    for (int j = 0; j < dims; ++j) b->mean_[j] += x[j];
  }
  for (double& m : b->mean_) m /= static_cast<double>(sample.size());
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(dims, dims);
  Eigen::VectorXd y(dims);
  for (int64_t r : sample) {
    const float* x = sketches + r * dims;
    for (int j = 0; j < dims; ++j) y[j] = x[j] - b->mean_[j];
    cov.selfadjointView<Eigen::Lower>().rankUpdate(y);
  }
  cov = cov.selfadjointView<Eigen::Lower>();
  // Eigenvalues ascending: the last `rank` eigenvectors are the axes.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  const Eigen::MatrixXd& v = eig.eigenvectors();
  b->axes_.resize(static_cast<size_t>(b->rank_) * dims);
  for (int c = 0; c < b->rank_; ++c) {
    const Eigen::VectorXd axis = v.col(dims - 1 - c).normalized();
    for (int j = 0; j < dims; ++j) b->axes_[c * dims + j] = axis[j];
  }
  const int pf = b->projected_floats();
  b->level_begin_[0] = 0;
  for (int l = 1; l < kLevels; ++l) {
    b->level_begin_[l] = kSketchFrames * std::min(kLevelEnds[l - 1], b->rank_);
  }
  b->level_begin_[kLevels] = pf;
  const size_t total = static_cast<size_t>(num) * pf;
  constexpr size_t kHuge = size_t{2} << 20;
  const size_t bytes = (total * sizeof(float) + kHuge - 1) / kHuge * kHuge;
  void* memory = nullptr;
  if (posix_memalign(&memory, kHuge, bytes) != 0) return nullptr;
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(memory, bytes, MADV_HUGEPAGE);  // advice only: ignore a refusal
#endif
  b->storage_.reset(static_cast<float*>(memory));
  float* levels[kLevels];
  for (int l = 0; l < kLevels; ++l) {
    levels[l] =
        b->storage_.get() + static_cast<size_t>(num) * b->level_begin_[l];
    b->levels_[l] = levels[l];
  }
  b->frames_.assign(num, 0);
  if (frames != nullptr) b->frames_.assign(frames, frames + num);
  std::vector<float> p(pf);
  float max_abs = 0;
  for (int id = 0; id < num; ++id) {
    const float m = b->Project(
        sketches + static_cast<size_t>(id) * kSketchFrames * dims, p.data());
    if (std::isfinite(m)) max_abs = std::max(max_abs, m);
    for (int l = 0; l < kLevels; ++l) {
      const int n = b->level_floats(l);
      std::copy(p.begin() + b->level_begin_[l],
                p.begin() + b->level_begin_[l] + n,
                levels[l] + static_cast<size_t>(id) * n);
    }
  }
  b->max_abs_ = max_abs;
  // The boxes. Per coordinate, float subtraction is monotone, so the
  // query's gap to a box is at most its |difference| to every motion in it;
  // a float sum of n squares is within (n + 4) kU of the exact one, so a
  // box sum above threshold x (1 + g) / (1 - g) (g = (2 n + 8) kU, a
  // margin) is above every motion's own sum, which then exceeds threshold.
  b->block_ = std::max(1, block);
  const int n0 = b->level_floats(0);
  // The order: motions with a coordinate past kBoxLimit (or not finite)
  // last, in blocks of their own where they fill them; the others split
  // k-d fashion at a multiple of the block size on their widest coordinate.
  auto clean = [&](int pos) {
    const float* c = b->level(0, pos);
    for (int j = 0; j < n0; ++j) {
      if (!(std::fabs(c[j]) <= kBoxLimit)) return false;
    }
    return true;
  };
  b->order_.resize(num);
  for (int id = 0; id < num; ++id) b->order_[id] = id;
  const int finite = static_cast<int>(
      std::stable_partition(b->order_.begin(), b->order_.end(), clean) -
      b->order_.begin());
  std::vector<std::pair<int, int>> todo = {{0, finite}};
  while (!todo.empty()) {
    const auto [begin, end] = todo.back();
    todo.pop_back();
    if (end - begin <= b->block_) continue;
    float lo[kSketchFrames * 2], hi[kSketchFrames * 2];
    std::fill(lo, lo + n0, std::numeric_limits<float>::infinity());
    std::fill(hi, hi + n0, -std::numeric_limits<float>::infinity());
    for (int k = begin; k < end; ++k) {
      const float* c = b->level(0, b->order_[k]);
      for (int j = 0; j < n0; ++j) {
        lo[j] = std::min(lo[j], c[j]);
        hi[j] = std::max(hi[j], c[j]);
      }
    }
    int widest = 0;
    for (int j = 1; j < n0; ++j) {
      if (hi[j] - lo[j] > hi[widest] - lo[widest]) widest = j;
    }
    const int half = (end - begin) / 2;
    const int mid = begin + (half + b->block_ - 1) / b->block_ * b->block_;
    std::nth_element(b->order_.begin() + begin, b->order_.begin() + mid,
                     b->order_.begin() + end, [&](int x, int y) {
                       return b->level(0, x)[widest] < b->level(0, y)[widest];
                     });
    todo.emplace_back(begin, mid);
    todo.emplace_back(mid, end);
  }
  // The rows (written in motion order) and frames moved to the block order.
  {
    std::vector<float> moved;
    for (int l = 0; l < kLevels; ++l) {
      const int n = b->level_floats(l);
      float* row = levels[l];
      moved.assign(row, row + static_cast<size_t>(num) * n);
      for (int pos = 0; pos < num; ++pos) {
        std::copy_n(moved.data() + static_cast<size_t>(b->order_[pos]) * n, n,
                    row + static_cast<size_t>(pos) * n);
      }
    }
    std::vector<int> by_position(num);
    b->position_.resize(num);
    for (int pos = 0; pos < num; ++pos) {
      by_position[pos] = b->frames_[b->order_[pos]];
      b->position_[b->order_[pos]] = pos;
    }
    b->frames_.swap(by_position);
  }
  const int blocks = (num + b->block_ - 1) / b->block_;
  b->boxes_.assign(static_cast<size_t>(blocks) * 2 * n0, 0.0f);
  b->block_ok_.assign(blocks, 1);
  for (int k = 0; k < blocks; ++k) {
    float* lo = b->boxes_.data() + static_cast<size_t>(k) * 2 * n0;
    float* hi = lo + n0;
    std::fill(lo, lo + n0, std::numeric_limits<float>::infinity());
    std::fill(hi, hi + n0, -std::numeric_limits<float>::infinity());
    for (int pos = b->block_first(k); pos < b->block_last(k); ++pos) {
      if (!clean(pos)) b->block_ok_[k] = 0;
      const float* c = b->level(0, pos);
      for (int j = 0; j < n0; ++j) {
        lo[j] = std::min(lo[j], c[j]);
        hi[j] = std::max(hi[j], c[j]);
      }
    }
  }
  const double g = (2.0 * n0 + 8) * kU;
  b->box_factor_ = (1.0 + g) / (1.0 - g) * (1.0 + 4 * kU);
  b->raw_factor_ = 1.0 - (pf + 4) * kU;
  b->square_factor_ =
      (1.0 - (8.0 * dims + 8) * kU) / kSketchFrames * (1.0 - 4 * kU);
  b->root_error_ = std::sqrt(static_cast<double>(pf)) * kU;
  return b;
}

float SketchBound::Project(const float* sketch, float* out) const {
  float max_abs = 0;
  bool nan = false;  // a non-finite input: NaN wins over any maximum
  std::vector<double> y(dims_);
  for (int k = 0; k < kSketchFrames; ++k) {
    const float* x = sketch + static_cast<size_t>(k) * dims_;
    for (int j = 0; j < dims_; ++j) y[j] = x[j] - mean_[j];
    for (int c = 0; c < rank_; ++c) {
      const double* axis = axes_.data() + static_cast<size_t>(c) * dims_;
      double s = 0;
      for (int j = 0; j < dims_; ++j) s += axis[j] * y[j];
      const float f = static_cast<float>(s);
      out[c * kSketchFrames + k] = f;
      if (std::isnan(f)) {
        nan = true;
      } else {
        max_abs = std::max(max_abs, std::fabs(f));
      }
    }
  }
  return nan ? std::numeric_limits<float>::quiet_NaN() : max_abs;
}

// Each stored coordinate is within kU x its magnitude of the exact
// projection (double sums, one rounding to float), so the stored difference
// vector is within e = sqrt(n) kU (query_max + max_abs_) of the exact one in
// L2 (triangle inequality); the float sum of its n squares is within
// (n + 4) kU of its squared norm (raw_factor_); SketchDistance's float sum
// of 8 x dims squares within (8 dims + 8) kU of the exact distance, which
// is at least the exact projection's (square_factor_, with the division by
// kSketchFrames and a final rounding).
float SketchBound::LinearBound(const float* query_projected, float query_max,
                               int id) const {
  const float sum = ProjectedDistance(query_projected, id);
  if (!std::isfinite(sum) || !std::isfinite(query_max)) {
    return std::numeric_limits<float>::quiet_NaN();
  }
  const double e = root_error_ * (static_cast<double>(query_max) + max_abs_);
  const double norm = std::sqrt(static_cast<double>(sum) * raw_factor_);
  const double lower = std::max(0.0, norm - e);
  return static_cast<float>(lower * lower * square_factor_);
}

double SketchBound::RawThreshold(float distance, float query_max) const {
  if (!(distance < std::numeric_limits<float>::infinity()) ||
      !std::isfinite(query_max)) {
    return std::numeric_limits<double>::infinity();
  }
  // LinearBound > distance iff norm - e > sqrt(distance / square_factor_),
  // inverted, with a margin for this arithmetic.
  const double e = root_error_ * (static_cast<double>(query_max) + max_abs_);
  const double root = std::sqrt(std::max(0.0f, distance) / square_factor_) + e;
  return root * root / raw_factor_ * (1.0 + 8 * kU);
}

}  // namespace kinematch
