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
// The motions are also grouped in k-means cells of their projections, each
// motion with its distance to its cell's centre, so that a scan reads only
// the motions of a cell that the triangle inequality cannot rule out (the
// ring route: RingBand, CellSkips); the projected rows are stored in that
// cell order, cut into blocks of block_size() positions with the box of
// their first-level coordinates (BlockExceeds) for the scans that cannot
// take the rings (exclusions, hubs).
// Why, and what it saves at 10 M frames: docs/design.md, "The 10 M live
// tail" and "Rings around k-means cells".
//
// A sketch with a non-finite value projects to non-finite coordinates
// (NaN and inf propagate through the sums); LinearBound is then NaN and a
// caller computes the full distance (which may be NaN itself).
//
// Thread safety: immutable once built; LinearBound and Project may be
// called from many threads at once.

#ifndef KINEMATCH_CORE_SKETCH_BOUND_H_
#define KINEMATCH_CORE_SKETCH_BOUND_H_

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "core/clip_sketch.h"
#include "core/distance.h"

namespace kinematch {

class SketchBound {
 public:
  // Axes kept per sketch row by default, at most: every axis of a sketch of
  // up to 24 dimensions, so that the bound is the distance less rounding and
  // only the clips at the keep-th best's distance are scored in full (with
  // fewer, a query far from every clip left 16 % of the library to score
  // in full, at random places: slower than the plain scan).
  static constexpr int kDefaultRank = 24;
  // The axes are stored in kLevels arrays, [0, 2), [2, 4), [4, 8) and
  // [8, rank), so that a scan reads the first 64 bytes of every motion and
  // the next ones only of those the axes before did not rule out
  // (docs/design.md, "The 10 M live tail").
  static constexpr int kLevels = 4;
  static constexpr int kLevelEnds[kLevels - 1] = {2, 4, 8};
  // Motions per block by default: the motions of a block share one box of
  // their first level's coordinates, so that a scan can rule out a whole
  // block with one test (BlockExceeds).
  static constexpr int kDefaultBlock = 32;

  // The bound over `num` sketches of kSketchFrames x dims floats each, in
  // motion order: the principal axes of (up to 16,384 evenly spaced, finite)
  // sketch rows, then every row projected. rank is clamped to [1, dims].
  // `frames` (num ints, or null: all 0) is kept for the scan (frames(id)),
  // so that it need not read the motions' extents. Null when num == 0,
  // dims <= 0 or no row is finite.
  // block (clamped to >= 1) is the motions per block (BlockExceeds).
  static std::unique_ptr<SketchBound> Build(const float* sketches, int num,
                                            int dims, int rank = kDefaultRank,
                                            const int* frames = nullptr,
                                            int block = kDefaultBlock);

  int rank() const { return rank_; }
  int dims() const { return dims_; }
  int num() const { return num_; }
  int frames(int id) const { return frames_[position_[id]]; }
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
    float sum = 0;
    for (int l = 0; l < kLevels; ++l) {
      sum += SquaredL2(query_projected + level_begin_[l],
                       level(l, position_[id]), level_floats(l));
    }
    return sum;
  }
  // Whether ProjectedDistance(query_projected, id) is finite and above
  // `threshold` (RawThreshold), reading a level only where the levels
  // before it did not already sum above it (the first axes alone are a
  // projection too, so their share is a bound by itself).
  bool Exceeds(const float* query_projected, int id, double threshold) const {
    return ExceedsAt(query_projected, position_[id], threshold);
  }
  // The scan's forms, by position in the cell order (the projected rows
  // are stored in it, so that a block is read in one run): position pos
  // holds motion motion_at(pos), of frames_at(pos) frames; block b holds
  // positions [block_first(b), block_last(b)).
  int motion_at(int pos) const { return order_[pos]; }
  int position(int id) const { return position_[id]; }
  int frames_at(int pos) const { return frames_[pos]; }
  // Motion motion_at(pos)'s sketch (kSketchFrames x dims floats): a copy,
  // float for float, of the one Build was given, stored in position order,
  // so that the clips a ring band scores in full are read from one run of
  // memory rather than from wherever their motions lie (docs/design.md,
  // "The cold 10 M search").
  const float* sketch_at(int pos) const {
    return sketch_rows_.get() +
           static_cast<size_t>(pos) * kSketchFrames * dims_;
  }
  int block_first(int b) const { return b * block_; }
  int block_last(int b) const { return std::min(num_, (b + 1) * block_); }
  bool ExceedsAt(const float* query_projected, int pos,
                 double threshold) const {
    constexpr float kInf = std::numeric_limits<float>::infinity();
    float sum = 0;
    for (int l = 0; l < kLevels; ++l) {
      const int n = level_floats(l);
      const float* q = query_projected + level_begin_[l];
      const float* p = level(l, pos);
      // The first levels' sizes at full rank, inlined.
      using Line16 = Eigen::Map<const Eigen::Matrix<float, 16, 1>>;
      using Line32 = Eigen::Map<const Eigen::Matrix<float, 32, 1>>;
      sum += n == 16   ? (Line16(q) - Line16(p)).squaredNorm()
             : n == 32 ? (Line32(q) - Line32(p)).squaredNorm()
                       : SquaredL2(q, p, n);
      if (sum > threshold && sum < kInf) return true;
    }
    return false;
  }
  // Blocks: the motions in the cell order (CellOrder; near motions share
  // a cell), cut into runs of block_size(): block b
  // holds motions [block_begin(b), block_end(b)), each motion in exactly
  // one block.
  int block_size() const { return block_; }
  int num_blocks() const { return static_cast<int>(block_ok_.size()); }
  const int* block_begin(int b) const {
    return order_.data() + static_cast<size_t>(b) * block_;
  }
  const int* block_end(int b) const {
    return order_.data() +
           std::min(order_.size(), static_cast<size_t>(b + 1) * block_);
  }
  // Whether Exceeds(query_projected, id, threshold) holds for every motion
  // id of block b, from the squared distance of the query's first level to
  // the block's box (the per-coordinate minimum and maximum of its motions'
  // first levels), charged with the rounding that can make it exceed a
  // motion's own sum. False where a motion of the block has a first-level
  // coordinate that is not finite or beyond kBoxLimit, or where the query's
  // largest |coordinate| (query_max) is not within kBoxLimit.
  bool BlockExceeds(const float* query_projected, float query_max, int b,
                    double threshold) const {
    return BoxDistance(query_projected, query_max, b) > BoxThreshold(threshold);
  }
  // BlockExceeds in two steps, for a scan that orders the blocks by their
  // box distance: BoxDistance (0 where BlockExceeds is always false, else
  // the float sum of the query's squared gaps to the box) > BoxThreshold.
  float BoxDistance(const float* query_projected, float query_max,
                    int b) const {
    if (!block_ok_[b] || !(query_max <= kBoxLimit)) return 0.0f;
    const int n = level_floats(0);
    const float* lo = boxes_.data() + static_cast<size_t>(b) * 2 * n;
    const float* hi = lo + n;
    float sum = 0;
    for (int j = 0; j < n; ++j) {
      const float q = query_projected[j];
      const float g = q < lo[j] ? lo[j] - q : (q > hi[j] ? q - hi[j] : 0.0f);
      sum += g * g;
    }
    return sum;
  }
  double BoxThreshold(double threshold) const {
    return threshold * box_factor_;
  }
  // The largest |coordinate| a box (and a query using it) may hold: the
  // first level's sums of squares stay finite below it.
  static constexpr float kBoxLimit = 1e17f;

  // Cells (the ring route, docs/design.md "Rings around k-means cells"):
  // the motions whose sketch is finite and whose first level lies within
  // kBoxLimit ("clean") are split into num_cells() cells by k-means on
  // their projections; each cell has a centre (the mean of its motions'
  // sketches, in double, in the sketches' own space) and each clean motion
  // its distance to its cell's centre (the L2 norm over its kSketchFrames x
  // dims floats, in double). The positions are in cell order, and within a
  // cell in order of that distance, so that the motions of a cell whose
  // distance to the centre lies in an interval are one run of positions.
  // The other motions ("dirty") hold positions [clean_end(), num()).
  // Triangle inequality: ||q - x|| >= | ||q - c|| - ||x - c|| |, so a
  // motion far from the query's ring around its cell's centre is far from
  // the query: RingSkips.
  int num_cells() const { return static_cast<int>(cell_begin_.size()) - 1; }
  int cell_first(int c) const { return cell_begin_[c]; }
  int cell_last(int c) const { return cell_begin_[c + 1]; }
  int clean_end() const { return cell_begin_.back(); }
  // The largest centre distance of cell c's motions (-inf when empty).
  double cell_radius(int c) const { return cell_radius_[c]; }
  // Position pos's distance to its cell's centre (clean positions only).
  double centre_distance_at(int pos) const { return centre_distance_[pos]; }
  // ||query - centre of cell c|| in double, query_sketch kSketchFrames x
  // dims floats (finite: the caller checks).
  double CentreDistance(const float* query_sketch, int c) const;
  // The largest exact L2 norm ||q - x|| (over the sketches' floats) of a
  // motion whose SketchDistance(q, x) as computed in float is <= distance:
  // a motion whose lower bound on ||q - x|| exceeds it scores above
  // distance. +inf for distance +inf.
  double NormRadius(float distance) const;
  // The rounding slack, relative to ||q - c|| + ||x - c||, that RingSkips
  // charges: far above what the double sums can err by.
  static constexpr double kRingSlack = 1e-9;
  // Whether a motion at centre distance x of a cell at distance q from the
  // query is provably farther from the query than `radius` (NormRadius).
  static bool RingSkips(double q, double x, double radius) {
    return std::abs(q - x) - kRingSlack * (q + x) > radius;
  }
  // Whether every motion of cell c RingSkips (q its CentreDistance).
  bool CellSkips(int c, double q, double radius) const {
    return cell_first(c) == cell_last(c) ||
           q - cell_radius_[c] - kRingSlack * (q + cell_radius_[c]) > radius;
  }
  // Positions [first, last) of cell c whose centre distance lies in
  // [q - radius, q + radius] widened by 4 kRingSlack (q + radius): every
  // motion of the cell outside it RingSkips.
  std::pair<int, int> RingBand(int c, double q, double radius) const;
  // The count of clean motions of frames >= 1 for which matches(frames)
  // holds, where matches is true for a prefix of ascending frame counts
  // (SearchOptions::MatchesAsClip at a fixed query length).
  template <typename Pred>
  int CountCleanFrames(Pred matches) const {
    return static_cast<int>(std::partition_point(clean_frames_.begin(),
                                                 clean_frames_.end(), matches) -
                            clean_frames_.begin());
  }

  // Asks for position pos's first level ahead of its read (a scan calls it
  // a few positions ahead).
  void PrefetchAt(int pos) const {
    if (pos < num_) __builtin_prefetch(level(0, pos));
  }
  // A lower bound of SketchDistance(query, db sketch id, dims) as computed
  // in float, from the query's projection (Project; query_max its return
  // value): >= 0, or NaN where either projection is not finite.
  float LinearBound(const float* query_projected, float query_max,
                    int id) const;
  // The scan's form of the same bound: where ProjectedDistance(query, id)
  // (or the share of its first levels) > RawThreshold(distance, query_max),
  // LinearBound(query, query_max, id) > distance, so SketchDistance(query,
  // id) > distance: the clip can be skipped against a distance bound
  // without the bound's arithmetic per clip. +inf for distance +inf
  // (nothing skipped).
  double RawThreshold(float distance, float query_max) const;

 private:
  SketchBound() = default;

  // Build's steps, in order. FitAxes: mean_ and axes_ (rank_ of them) from
  // a sample of the finite sketch rows; false when none is finite.
  bool FitAxes(const float* sketches, int64_t rows);
  // One 2 MiB-aligned allocation for the levels (advised MADV_HUGEPAGE),
  // each motion's projection written in motion order; false when the
  // allocation fails.
  bool ProjectAll(const float* sketches, float** levels);
  // sketch_rows_: the sketches copied into position order (after
  // MoveToOrder); false when the allocation fails.
  bool CopySketchesToOrder(const float* sketches);
  // order_: the clean motions (finite sketch, first level within
  // kBoxLimit) first, by cell (k-means on their projections, at most
  // kMaxCells cells) and within a cell by distance to its centre; the
  // others last. Sets the cells' members, centres, radii and distances.
  void CellOrder(const float* sketches);
  // CellOrder's grouping: each of the clean motions' cell (of `cells`), by
  // k-means on their projections (centres from evenly spaced sample
  // motions, a few rounds over the sample, then every clean motion to its
  // nearest centre). Before MoveToOrder (position == motion id).
  std::vector<int> KMeansCells(const std::vector<int>& clean, int cells) const;
  // Cells at most, and motions sampled to fit their centres.
  static constexpr int kMaxCells = 512;
  static constexpr int kCellSample = 8192;
  // The levels and frames_ moved from motion order to order_'s (and
  // position_, its inverse), then boxes_ and block_ok_ per block.
  void MoveToOrder(float* const* levels);
  void BuildBoxes();
  // Whether position pos's first level lies within kBoxLimit.
  bool Clean(int pos) const;

  int level_floats(int l) const {
    return level_begin_[l + 1] - level_begin_[l];
  }
  // Level l of position pos.
  const float* level(int l, int pos) const {
    return levels_[l] + static_cast<size_t>(pos) * level_floats(l);
  }

  int num_ = 0, dims_ = 0, rank_ = 0;
  std::vector<double> mean_;  // dims: the rows' mean, subtracted first
  std::vector<double> axes_;  // rank x dims, orthonormal rows
  std::vector<int> frames_;   // num, by position
  // Level l holds projected floats [level_begin_[l], level_begin_[l + 1])
  // of every motion (num x level_floats(l)); a level may be empty.
  int level_begin_[kLevels + 1] = {};
  // The levels, one after the other in one allocation (2 MiB-aligned and
  // advised MADV_HUGEPAGE where the system has it: every scan reads level
  // 0 whole, and this VM's page walks are dear, docs/design.md).
  struct FreeDeleter {
    void operator()(float* p) const;
  };
  std::unique_ptr<float[], FreeDeleter> storage_;
  // sketch_at's rows (num x kSketchFrames x dims floats), by position.
  std::unique_ptr<float[], FreeDeleter> sketch_rows_;
  // A 2 MiB-aligned allocation of at least `floats` floats, advised
  // MADV_HUGEPAGE where the system has it; null when it fails.
  static std::unique_ptr<float[], FreeDeleter> AllocateHuge(size_t floats);
  const float* levels_[kLevels] = {};
  float max_abs_ = 0;  // the largest |projected coordinate| of the database
  // LinearBound's slack: the factors on the raw sum and on the root's
  // square, and the absolute error per unit of |coordinate| on the root.
  double raw_factor_ = 1, square_factor_ = 1, root_error_ = 0;
  // The boxes: per block, the first level's minimum (level_floats(0)
  // floats), then its maximum; and the factor BlockExceeds charges on the
  // threshold (a box's float sum against a motion's, both rounded).
  int block_ = kDefaultBlock;
  std::vector<int> order_;     // num: the motion at each position
  std::vector<int> position_;  // num: the position of each motion
  std::vector<float> boxes_;
  std::vector<char> block_ok_;
  double box_factor_ = 1;
  // The cells: cell c holds positions [cell_begin_[c], cell_begin_[c + 1]);
  // its centre (kSketchFrames x dims doubles) and radius; each clean
  // position's centre distance; the clean motions' frames (>= 1), sorted.
  std::vector<int> cell_begin_ = {0};
  std::vector<double> centres_;
  std::vector<double> cell_radius_;
  std::vector<double> centre_distance_;
  std::vector<int> clean_frames_;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_SKETCH_BOUND_H_
