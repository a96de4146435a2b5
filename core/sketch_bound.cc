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
  std::unique_ptr<SketchBound> b(new SketchBound);
  b->num_ = num;
  b->dims_ = dims;
  b->rank_ = std::clamp(rank, 1, dims);
  if (!b->FitAxes(sketches, static_cast<int64_t>(num) * kSketchFrames)) {
    return nullptr;
  }
  b->frames_.assign(num, 0);
  if (frames != nullptr) b->frames_.assign(frames, frames + num);
  std::vector<float> projected;
  b->ProjectAll(sketches, &projected);
  // The boxes. Per coordinate, float subtraction is monotone, so the
  // query's gap to a box is at most its |difference| to every motion in it;
  // a float sum of n squares is within (n + 4) kU of the exact one, so a
  // box sum above threshold x (1 + g) / (1 - g) (g = (2 n + 8) kU, a
  // margin) is above every motion's own sum, which then exceeds threshold.
  b->block_ = std::max(1, block);
  b->KdOrder(projected);
  if (!b->StoreInOrder(projected)) return nullptr;
  b->BuildBoxes(projected);
  const int pf = b->projected_floats();
  const double g = (2.0 * b->level_floats(0) + 8) * kU;
  b->box_factor_ = (1.0 + g) / (1.0 - g) * (1.0 + 4 * kU);
  b->raw_factor_ = 1.0 - (pf + 4) * kU;
  b->square_factor_ =
      (1.0 - (8.0 * dims + 8) * kU) / kSketchFrames * (1.0 - 4 * kU);
  b->root_error_ = std::sqrt(static_cast<double>(pf)) * kU;
  return b;
}

bool SketchBound::FitAxes(const float* sketches, int64_t rows) {
  const int dims = dims_;
  // The sample: up to kSample rows, evenly spaced, finite ones only.
  constexpr int64_t kSample = 16384;
  const int64_t step = std::max<int64_t>(1, rows / kSample);
  std::vector<int64_t> sample;
  for (int64_t r = 0; r < rows; r += step) {
    if (Finite(sketches + r * dims, dims)) sample.push_back(r);
  }
  if (sample.empty()) return false;
  mean_.assign(dims, 0.0);
  for (int64_t r : sample) {
    const float* x = sketches + r * dims;
    for (int j = 0; j < dims; ++j) mean_[j] += x[j];
  }
  for (double& m : mean_) m /= static_cast<double>(sample.size());
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(dims, dims);
  Eigen::VectorXd y(dims);
  for (int64_t r : sample) {
    const float* x = sketches + r * dims;
    for (int j = 0; j < dims; ++j) y[j] = x[j] - mean_[j];
    cov.selfadjointView<Eigen::Lower>().rankUpdate(y);
  }
  cov = cov.selfadjointView<Eigen::Lower>();
  // Eigenvalues ascending: the last `rank` eigenvectors are the axes.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  const Eigen::MatrixXd& v = eig.eigenvectors();
  axes_.resize(static_cast<size_t>(rank_) * dims);
  for (int c = 0; c < rank_; ++c) {
    const Eigen::VectorXd axis = v.col(dims - 1 - c).normalized();
    for (int j = 0; j < dims; ++j) axes_[c * dims + j] = axis[j];
  }
  return true;
}

void SketchBound::ProjectAll(const float* sketches,
                             std::vector<float>* projected) {
  const int num = num_;
  const int pf = projected_floats();
  level_begin_[0] = 0;
  for (int l = 1; l < kLevels; ++l) {
    level_begin_[l] = kSketchFrames * std::min(kLevelEnds[l - 1], rank_);
  }
  level_begin_[kLevels] = pf;
  projected->resize(static_cast<size_t>(num) * pf);
  float max_abs = 0;
  for (int id = 0; id < num; ++id) {
    const float m =
        Project(sketches + static_cast<size_t>(id) * kSketchFrames * dims_,
                projected->data() + static_cast<size_t>(id) * pf);
    if (std::isfinite(m)) max_abs = std::max(max_abs, m);
  }
  max_abs_ = max_abs;
}

bool SketchBound::Clean(const float* first_level) const {
  for (int j = 0; j < level_floats(0); ++j) {
    if (!(std::fabs(first_level[j]) <= kBoxLimit)) return false;
  }
  return true;
}

void SketchBound::KdOrder(const std::vector<float>& projected) {
  const int num = num_;
  const int n0 = level_floats(0);
  const size_t pf = projected_floats();
  // Motion id's first level: the first n0 floats of its projection.
  auto first = [&](int id) { return projected.data() + id * pf; };
  order_.resize(num);
  for (int id = 0; id < num; ++id) order_[id] = id;
  const int finite = static_cast<int>(
      std::stable_partition(order_.begin(), order_.end(),
                            [&](int id) { return Clean(first(id)); }) -
      order_.begin());
  std::vector<std::pair<int, int>> todo = {{0, finite}};
  while (!todo.empty()) {
    const auto [begin, end] = todo.back();
    todo.pop_back();
    if (end - begin <= block_) continue;
    float lo[kSketchFrames * 2], hi[kSketchFrames * 2];
    std::fill(lo, lo + n0, std::numeric_limits<float>::infinity());
    std::fill(hi, hi + n0, -std::numeric_limits<float>::infinity());
    for (int k = begin; k < end; ++k) {
      const float* c = first(order_[k]);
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
    const int mid = begin + (half + block_ - 1) / block_ * block_;
    std::nth_element(
        order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
        [&](int x, int y) { return first(x)[widest] < first(y)[widest]; });
    todo.emplace_back(begin, mid);
    todo.emplace_back(mid, end);
  }
}

bool SketchBound::StoreInOrder(const std::vector<float>& projected) {
  const int num = num_;
  const size_t pf = projected_floats();
  const size_t blocks = (static_cast<size_t>(num) + block_ - 1) / block_;
  const size_t padded = blocks * block_;
  size_t floats[kLevels], total = 0;
  for (int l = 0; l < kLevels; ++l) {
    floats[l] = (l < kBatchLevels ? padded : num) * level_floats(l);
    total += floats[l];
  }
  constexpr size_t kHuge = size_t{2} << 20;
  const size_t bytes =
      std::max(kHuge, (total * sizeof(float) + kHuge - 1) / kHuge * kHuge);
  void* memory = nullptr;
  if (posix_memalign(&memory, kHuge, bytes) != 0) return false;
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(memory, bytes, MADV_HUGEPAGE);  // advice only: ignore a refusal
#endif
  storage_.reset(static_cast<float*>(memory));
  float* levels[kLevels];
  float* next = storage_.get();
  for (int l = 0; l < kLevels; ++l) {
    levels[l] = next;
    levels_[l] = next;
    next += floats[l];
  }
  for (int l = 0; l < kBatchLevels; ++l) {
    std::fill(levels[l], levels[l] + floats[l], 0.0f);
  }
  for (int pos = 0; pos < num; ++pos) {
    const float* p = projected.data() + order_[pos] * pf;
    for (int l = 0; l < kLevels; ++l) {
      const int n = level_floats(l);
      const float* from = p + level_begin_[l];
      if (l < kBatchLevels) {
        float* to = levels[l] + static_cast<size_t>(pos / block_) * block_ * n +
                    pos % block_;
        for (int j = 0; j < n; ++j)
          to[static_cast<size_t>(j) * block_] = from[j];
      } else {
        std::copy_n(from, n, levels[l] + static_cast<size_t>(pos) * n);
      }
    }
  }
  std::vector<int> by_position(num);
  position_.resize(num);
  for (int pos = 0; pos < num; ++pos) {
    by_position[pos] = frames_[order_[pos]];
    position_[order_[pos]] = pos;
  }
  frames_.swap(by_position);
  return true;
}

void SketchBound::BuildBoxes(const std::vector<float>& projected) {
  const int n0 = level_floats(0);
  const size_t pf = projected_floats();
  const int blocks = (num_ + block_ - 1) / block_;
  boxes_.assign(static_cast<size_t>(blocks) * 2 * n0, 0.0f);
  block_ok_.assign(blocks, 1);
  for (int k = 0; k < blocks; ++k) {
    float* lo = boxes_.data() + static_cast<size_t>(k) * 2 * n0;
    float* hi = lo + n0;
    std::fill(lo, lo + n0, std::numeric_limits<float>::infinity());
    std::fill(hi, hi + n0, -std::numeric_limits<float>::infinity());
    for (int pos = block_first(k); pos < block_last(k); ++pos) {
      const float* c = projected.data() + order_[pos] * pf;
      if (!Clean(c)) block_ok_[k] = 0;
      for (int j = 0; j < n0; ++j) {
        lo[j] = std::min(lo[j], c[j]);
        hi[j] = std::max(hi[j], c[j]);
      }
    }
  }
}

namespace {

// BlockLevelSums's pass over one level of one block: lanes positions, n
// coordinates of `lanes` floats each (rows), one float add per coordinate
// in coordinate order in every lane, as SketchBound::LevelSum does for one.
template <int kLanes>
void LaneSums(const float* q, const float* rows, int n, float* out) {
  float acc[kLanes];
  for (int i = 0; i < kLanes; ++i) acc[i] = 0;
  for (int j = 0; j < n; ++j) {
    const float qj = q[j];
    const float* row = rows + static_cast<size_t>(j) * kLanes;
    for (int i = 0; i < kLanes; ++i) {
      const float d = qj - row[i];
      acc[i] += d * d;
    }
  }
  for (int i = 0; i < kLanes; ++i) out[i] = acc[i];
}

void LaneSums(const float* q, const float* rows, int n, int lanes, float* out) {
  for (int i = 0; i < lanes; ++i) out[i] = 0;
  for (int j = 0; j < n; ++j) {
    const float qj = q[j];
    const float* row = rows + static_cast<size_t>(j) * lanes;
    for (int i = 0; i < lanes; ++i) {
      const float d = qj - row[i];
      out[i] += d * d;
    }
  }
}

}  // namespace

void SketchBound::BlockLevelSums(const float* query_projected, int b,
                                 float* sums) const {
  for (int l = 0; l < kBatchLevels; ++l) {
    const float* q = query_projected + level_begin_[l];
    const float* rows = block_rows(l, b);
    float* out = sums + static_cast<size_t>(l) * block_;
    if (block_ == kDefaultBlock) {
      LaneSums<kDefaultBlock>(q, rows, level_floats(l), out);
    } else {
      LaneSums(q, rows, level_floats(l), block_, out);
    }
  }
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
