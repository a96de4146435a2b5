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
  float* levels[kLevels];
  if (!b->ProjectAll(sketches, levels)) return nullptr;
  // The boxes. Per coordinate, float subtraction is monotone, so the
  // query's gap to a box is at most its |difference| to every motion in it;
  // a float sum of n squares is within (n + 4) kU of the exact one, so a
  // box sum above threshold x (1 + g) / (1 - g) (g = (2 n + 8) kU, a
  // margin) is above every motion's own sum, which then exceeds threshold.
  b->block_ = std::max(1, block);
  b->CellOrder(sketches);
  b->MoveToOrder(levels);
  if (!b->CopySketchesToOrder(sketches)) return nullptr;
  b->BuildBoxes();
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

std::unique_ptr<float[], SketchBound::FreeDeleter> SketchBound::AllocateHuge(
    size_t floats) {
  constexpr size_t kHuge = size_t{2} << 20;
  const size_t bytes =
      std::max(kHuge, (floats * sizeof(float) + kHuge - 1) / kHuge * kHuge);
  void* memory = nullptr;
  if (posix_memalign(&memory, kHuge, bytes) != 0) return nullptr;
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(memory, bytes, MADV_HUGEPAGE);  // advice only: ignore a refusal
#endif
  return std::unique_ptr<float[], FreeDeleter>(static_cast<float*>(memory));
}

bool SketchBound::CopySketchesToOrder(const float* sketches) {
  const size_t sf = static_cast<size_t>(kSketchFrames) * dims_;
  sketch_rows_ = AllocateHuge(static_cast<size_t>(num_) * sf);
  if (sketch_rows_ == nullptr) return false;
  for (int pos = 0; pos < num_; ++pos) {
    std::copy_n(sketches + static_cast<size_t>(order_[pos]) * sf, sf,
                sketch_rows_.get() + static_cast<size_t>(pos) * sf);
  }
  return true;
}

bool SketchBound::ProjectAll(const float* sketches, float** levels) {
  const int num = num_;
  const int pf = projected_floats();
  level_begin_[0] = 0;
  for (int l = 1; l < kLevels; ++l) {
    level_begin_[l] = kSketchFrames * std::min(kLevelEnds[l - 1], rank_);
  }
  level_begin_[kLevels] = pf;
  storage_ = AllocateHuge(static_cast<size_t>(num) * pf);
  if (storage_ == nullptr) return false;
  for (int l = 0; l < kLevels; ++l) {
    levels[l] = storage_.get() + static_cast<size_t>(num) * level_begin_[l];
    levels_[l] = levels[l];
  }
  std::vector<float> p(pf);
  float max_abs = 0;
  for (int id = 0; id < num; ++id) {
    const float m = Project(
        sketches + static_cast<size_t>(id) * kSketchFrames * dims_, p.data());
    if (std::isfinite(m)) max_abs = std::max(max_abs, m);
    for (int l = 0; l < kLevels; ++l) {
      const int n = level_floats(l);
      std::copy(p.begin() + level_begin_[l], p.begin() + level_begin_[l] + n,
                levels[l] + static_cast<size_t>(id) * n);
    }
  }
  max_abs_ = max_abs;
  return true;
}

bool SketchBound::Clean(int pos) const {
  const float* c = level(0, pos);
  for (int j = 0; j < level_floats(0); ++j) {
    if (!(std::fabs(c[j]) <= kBoxLimit)) return false;
  }
  return true;
}

std::vector<int> SketchBound::KMeansCells(const std::vector<int>& clean,
                                          int cells) const {
  const int m = static_cast<int>(clean.size());
  const int pf = projected_floats();
  // k-means on the projections (the sketches' own distances where every
  // axis is kept; only the grouping depends on it, not what the route
  // skips): centres from evenly spaced sample motions, a few rounds over
  // the sample, then every clean motion to its nearest centre.
  auto gather = [&](const int* ids, int count, Eigen::MatrixXf* x) {
    x->resize(pf, count);
    for (int k = 0; k < count; ++k) {
      float* col = x->data() + static_cast<size_t>(k) * pf;
      for (int l = 0; l < kLevels; ++l) {
        std::copy_n(level(l, ids[k]), level_floats(l), col + level_begin_[l]);
      }
    }
  };
  std::vector<int> sample;
  const int64_t step =
      std::max<int64_t>(1, (m + kCellSample - 1) / kCellSample);
  for (int64_t k = 0; k < m; k += step) sample.push_back(clean[k]);
  const int ns = static_cast<int>(sample.size());
  Eigen::MatrixXf centre(pf, cells);
  Eigen::MatrixXf xs;
  gather(sample.data(), ns, &xs);
  for (int c = 0; c < cells; ++c) {
    centre.col(c) = xs.col(static_cast<int64_t>(c) * ns / cells);
  }
  std::vector<int> nearest(ns);
  auto assign = [&](const Eigen::MatrixXf& x, int* out) {
    const Eigen::VectorXf cn = centre.colwise().squaredNorm().transpose();
    const Eigen::MatrixXf dot = centre.transpose() * x;  // cells x count
    for (int k = 0; k < x.cols(); ++k) {
      int best = 0;
      float best_d = cn[0] - 2 * dot(0, k);
      for (int c = 1; c < cells; ++c) {
        const float dc = cn[c] - 2 * dot(c, k);
        if (dc < best_d) best_d = dc, best = c;
      }
      out[k] = best;
    }
  };
  constexpr int kRounds = 5;
  for (int round = 0; round < kRounds && cells > 1; ++round) {
    assign(xs, nearest.data());
    Eigen::MatrixXf sum = Eigen::MatrixXf::Zero(pf, cells);
    std::vector<int> count(cells, 0);
    for (int k = 0; k < ns; ++k) {
      sum.col(nearest[k]) += xs.col(k);
      ++count[nearest[k]];
    }
    for (int c = 0; c < cells; ++c) {
      if (count[c] > 0) centre.col(c) = sum.col(c) / count[c];
    }
  }
  // Every clean motion, in chunks.
  constexpr int kChunk = 4096;
  std::vector<int> cell_of(m, 0);
  Eigen::MatrixXf x;
  for (int k = 0; k < m && cells > 1; k += kChunk) {
    const int count = std::min(kChunk, m - k);
    gather(clean.data() + k, count, &x);
    assign(x, cell_of.data() + k);
  }
  return cell_of;
}

void SketchBound::CellOrder(const float* sketches) {
  const int num = num_;
  const int sf = kSketchFrames * dims_;
  // Before MoveToOrder, position == motion id.
  std::vector<int> clean, dirty;
  for (int id = 0; id < num; ++id) {
    if (Finite(sketches + static_cast<size_t>(id) * sf, sf) && Clean(id)) {
      clean.push_back(id);
    } else {
      dirty.push_back(id);
    }
  }
  const int m = static_cast<int>(clean.size());
  const int cells = m == 0 ? 0
                           : std::clamp(static_cast<int>(std::lround(
                                            std::sqrt(static_cast<double>(m)))),
                                        1, kMaxCells);
  {
    const std::vector<int> cell_of = KMeansCells(clean, cells);
    // The centres in the sketches' own space, in double: the mean of each
    // cell's sketches; each motion's distance to its centre.
    centres_.assign(static_cast<size_t>(cells) * sf, 0.0);
    std::vector<int> members(cells, 0);
    for (int k = 0; k < m; ++k) {
      const float* x = sketches + static_cast<size_t>(clean[k]) * sf;
      double* c = centres_.data() + static_cast<size_t>(cell_of[k]) * sf;
      for (int j = 0; j < sf; ++j) c[j] += x[j];
      ++members[cell_of[k]];
    }
    for (int c = 0; c < cells; ++c) {
      double* mean = centres_.data() + static_cast<size_t>(c) * sf;
      for (int j = 0; j < sf && members[c] > 0; ++j) mean[j] /= members[c];
    }
    std::vector<double> dist(num, 0.0);
    std::vector<std::pair<int, int>> by_cell(m);  // (cell, motion)
    for (int k = 0; k < m; ++k) {
      const int id = clean[k];
      const float* x = sketches + static_cast<size_t>(id) * sf;
      const double* c = centres_.data() + static_cast<size_t>(cell_of[k]) * sf;
      double sum2 = 0;
      for (int j = 0; j < sf; ++j) {
        const double t = x[j] - c[j];
        sum2 += t * t;
      }
      dist[id] = std::sqrt(sum2);
      by_cell[k] = {cell_of[k], id};
    }
    std::sort(by_cell.begin(), by_cell.end(),
              [&](const std::pair<int, int>& a, const std::pair<int, int>& b) {
                if (a.first != b.first) return a.first < b.first;
                if (dist[a.second] != dist[b.second]) {
                  return dist[a.second] < dist[b.second];
                }
                return a.second < b.second;
              });
    order_.clear();
    cell_begin_.assign(cells + 1, 0);
    cell_radius_.assign(cells, -std::numeric_limits<double>::infinity());
    for (const auto& [c, id] : by_cell) {
      order_.push_back(id);
      ++cell_begin_[c + 1];
      cell_radius_[c] = std::max(cell_radius_[c], dist[id]);
    }
    for (int c = 0; c < cells; ++c) cell_begin_[c + 1] += cell_begin_[c];
    order_.insert(order_.end(), dirty.begin(), dirty.end());
    centre_distance_.assign(num, 0.0);
    for (int pos = 0; pos < m; ++pos) centre_distance_[pos] = dist[order_[pos]];
  }
  clean_frames_.clear();
  for (int id : clean) {
    if (frames_[id] >= 1) clean_frames_.push_back(frames_[id]);
  }
  std::sort(clean_frames_.begin(), clean_frames_.end());
}

double SketchBound::CentreDistance(const float* query_sketch, int c) const {
  const int sf = kSketchFrames * dims_;
  const double* centre = centres_.data() + static_cast<size_t>(c) * sf;
  double sum2 = 0;
  for (int j = 0; j < sf; ++j) {
    const double t = query_sketch[j] - centre[j];
    sum2 += t * t;
  }
  return std::sqrt(sum2);
}

// SketchDistance as computed is at least the exact squared norm times
// square_factor_ (see LinearBound), so a computed distance <= d has an
// exact norm <= sqrt(d / square_factor_); the factor is a margin for this
// arithmetic.
double SketchBound::NormRadius(float distance) const {
  if (!(distance < std::numeric_limits<float>::infinity())) {
    return std::numeric_limits<double>::infinity();
  }
  return std::sqrt(std::max(0.0f, distance) / square_factor_) *
         (1.0 + kRingSlack);
}

std::pair<int, int> SketchBound::RingBand(int c, double q,
                                          double radius) const {
  const double widen = 4 * kRingSlack * (q + radius);
  const double lo = q - radius - widen, hi = q + radius + widen;
  const double* begin = centre_distance_.data() + cell_first(c);
  const double* end = centre_distance_.data() + cell_last(c);
  const double* first = std::lower_bound(begin, end, lo);
  const double* last = std::upper_bound(first, end, hi);
  return {static_cast<int>(first - centre_distance_.data()),
          static_cast<int>(last - centre_distance_.data())};
}

void SketchBound::MoveToOrder(float* const* levels) {
  const int num = num_;
  // The rows (written in motion order) and frames moved to the cell order.
  std::vector<float> moved;
  for (int l = 0; l < kLevels; ++l) {
    const int n = level_floats(l);
    float* row = levels[l];
    moved.assign(row, row + static_cast<size_t>(num) * n);
    for (int pos = 0; pos < num; ++pos) {
      std::copy_n(moved.data() + static_cast<size_t>(order_[pos]) * n, n,
                  row + static_cast<size_t>(pos) * n);
    }
  }
  std::vector<int> by_position(num);
  position_.resize(num);
  for (int pos = 0; pos < num; ++pos) {
    by_position[pos] = frames_[order_[pos]];
    position_[order_[pos]] = pos;
  }
  frames_.swap(by_position);
}

void SketchBound::BuildBoxes() {
  const int n0 = level_floats(0);
  const int blocks = (num_ + block_ - 1) / block_;
  boxes_.assign(static_cast<size_t>(blocks) * 2 * n0, 0.0f);
  block_ok_.assign(blocks, 1);
  for (int k = 0; k < blocks; ++k) {
    float* lo = boxes_.data() + static_cast<size_t>(k) * 2 * n0;
    float* hi = lo + n0;
    std::fill(lo, lo + n0, std::numeric_limits<float>::infinity());
    std::fill(hi, hi + n0, -std::numeric_limits<float>::infinity());
    for (int pos = block_first(k); pos < block_last(k); ++pos) {
      if (!Clean(pos)) block_ok_[k] = 0;
      const float* c = level(0, pos);
      for (int j = 0; j < n0; ++j) {
        lo[j] = std::min(lo[j], c[j]);
        hi[j] = std::max(hi[j], c[j]);
      }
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
