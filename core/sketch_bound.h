// core/sketch_bound.h: an exact lower bound of the sketch route's linear
// clip distance (SketchDistance, core/clip_sketch.h) from a few numbers per
// sketch row, so that the route computes the full distance only for the
// clips that can still be among the ones it keeps (GEMINI, Faloutsos et al.
// 1994: a contractive projection bounds the distance from below).
//
// What: every sketch row (dims floats) projected on the first `rank`
// principal axes of the database's sketch rows (an orthonormal basis P, rank
// x dims). For any rows a, b: ||P (a - b)||^2 <= ||a - b||^2, so the mean
// over the kSketchFrames rows of the projected squared distances is at most
// SketchDistance. The projection is computed in double and stored in float;
// LinearBound subtracts what that rounding and the float sums of both the
// bound and SketchDistance can make of it (a small absolute term from the
// largest projected coordinate, a relative one from the floats summed), so
// the bound it returns is <= SketchDistance as computed, whatever the data.
// Why, and what it saves at 10 M frames: docs/design.md, "The 10 M live
// tail".
//
// A sketch with a non-finite value projects to non-finite coordinates
// (NaN and inf propagate through the sums); LinearBound is then NaN and a
// caller computes the full distance (which may be NaN itself).
//
// Thread safety: immutable once built; LinearBound and Project may be
// called from many threads at once.

#ifndef KINEMATCH_CORE_SKETCH_BOUND_H_
#define KINEMATCH_CORE_SKETCH_BOUND_H_

#include <limits>
#include <memory>
#include <vector>

#include "core/clip_sketch.h"
#include "core/distance.h"

#include <Eigen/Core>

namespace kinematch {

class SketchBound {
 public:
  // Axes kept per sketch row by default (a kSketchFrames x 8 float
  // projection per motion: 256 bytes).
  static constexpr int kDefaultRank = 8;
  // Axes in the head array that a scan reads first (kSketchFrames x 2
  // floats: one 64-byte cache line per motion).
  static constexpr int kHeadRank = 2;

  // The bound over `num` sketches of kSketchFrames x dims floats each, in
  // motion order: the principal axes of (up to 16,384 evenly spaced, finite)
  // sketch rows, then every row projected. rank is clamped to [1, dims].
  // Null when num == 0, dims <= 0 or no row is finite.
  static std::unique_ptr<SketchBound> Build(const float* sketches, int num,
                                            int dims,
                                            int rank = kDefaultRank);

  int rank() const { return rank_; }
  int dims() const { return dims_; }
  int num() const { return num_; }
  // Floats per projected sketch (kSketchFrames x rank).
  int projected_floats() const { return kSketchFrames * rank_; }

  // Projects a sketch (kSketchFrames x dims floats, a query's) into out
  // (projected_floats() floats, axis by axis: the kSketchFrames rows'
  // coordinates on axis 0, then on axis 1, ...) and returns the largest
  // |coordinate| (NaN or inf where the sketch holds a non-finite value).
  float Project(const float* sketch, float* out) const;

  // The squared L2 distance between the query's projection and motion id's
  // (projected_floats() floats), the raw quantity the bound is made of.
  float ProjectedDistance(const float* query_projected, int id) const {
    return SquaredL2(query_projected, head(id), head_floats()) +
           SquaredL2(query_projected + head_floats(), tail(id),
                     projected_floats() - head_floats());
  }
  // Whether ProjectedDistance(query_projected, id) is finite and above
  // `threshold` (RawThreshold), reading the tail only where the first
  // kHeadRank axes' share is not already above it (any prefix of the axes
  // is a projection too, so the head alone is a bound: a scan reads one
  // cache line for most clips).
  bool Exceeds(const float* query_projected, int id, double threshold) const {
    using Head = Eigen::Map<const Eigen::Matrix<float, kSketchFrames * kHeadRank, 1>>;
    const float h =
        head_rank_ == kHeadRank
            ? (Head(query_projected) - Head(head(id))).squaredNorm()
            : SquaredL2(query_projected, head(id), head_floats());
    if (h > threshold && h < std::numeric_limits<float>::infinity()) {
      return true;
    }
    const float t = h + SquaredL2(query_projected + head_floats(), tail(id),
                                  projected_floats() - head_floats());
    return t > threshold && t < std::numeric_limits<float>::infinity();
  }
  // A lower bound of SketchDistance(query, db sketch id, dims) as computed
  // in float, from the query's projection (Project; query_max its return
  // value): >= 0, or NaN where either projection is not finite.
  float LinearBound(const float* query_projected, float query_max,
                    int id) const;
  // The scan's form of the same bound: where ProjectedDistance(query, id)
  // > RawThreshold(distance, query_max), LinearBound(query, query_max, id)
  // > distance, so SketchDistance(query, id) > distance: the clip can be
  // skipped against a distance bound without the bound's arithmetic per
  // clip. +inf for distance +inf (nothing skipped).
  double RawThreshold(float distance, float query_max) const;

 private:
  SketchBound() = default;

  int num_ = 0, dims_ = 0, rank_ = 0;
  std::vector<double> mean_;    // dims: the rows' mean, subtracted first
  std::vector<double> axes_;    // rank x dims, orthonormal rows
  int head_floats() const { return kSketchFrames * head_rank_; }
  const float* head(int id) const {
    return head_.data() + static_cast<size_t>(id) * head_floats();
  }
  const float* tail(int id) const {
    return tail_.data() +
           static_cast<size_t>(id) * (projected_floats() - head_floats());
  }

  int head_rank_ = 0;        // min(kHeadRank, rank_)
  std::vector<float> head_;  // num x kSketchFrames x head_rank_
  std::vector<float> tail_;  // num x kSketchFrames x (rank_ - head_rank_)
  float max_abs_ = 0;  // the largest |projected coordinate| of the database
  // LinearBound's slack: the factors on the raw sum and on the root's
  // square, and the absolute error per unit of |coordinate| on the root.
  double raw_factor_ = 1, square_factor_ = 1, root_error_ = 0;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_SKETCH_BOUND_H_
