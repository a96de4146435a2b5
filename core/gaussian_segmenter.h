// core/gaussian_segmenter.h: Gaussian segmentation of the body centroid
// (paper section 5), corrected as docs/design.md "Gaussian segmentation" says.
//
// Each frame gives a small vector C (normally the 3-D body centroid; eq. 10's
// scalar sum of x + y + z is not used). The open segment keeps, per
// dimension, the running mean mu and standard deviation sigma (with 1/N, i.e.
// the population std; eq. 11 is off by one and eq. 12 lacks 1/N) of its own
// frames, by Welford's update, so each frame costs O(dims).
//
// A new frame joins the open segment when, on every dimension,
//   |C_k - mu_k| < range * max(sigma_k, sigma_floor)        (two-sided eq. 13)
// Otherwise the open segment closes before the frame, and the frame starts
// the next segment. The test is not applied while the open segment has fewer
// than min_frames frames (epsilon of the paper, read as a minimum length);
// segments are never merged afterwards (merging short segments collapses a
// clip into one). sigma_floor keeps a new or flat segment (sigma = 0) from
// cutting at every frame. With max_frames > 0 a segment also closes after
// max_frames frames (bounds latency on the live path).
//
// Every segment but the last of a stream has at least min_frames frames; the
// last one (closed by Finish()) may be shorter.
//
// Input layout, stated once: a frame is `dims` contiguous floats. Lengths are
// in frames: callers convert seconds (the paper's 30 frames is 0.25 s at
// 120 Hz but 1 s at 30 Hz; docs/design.md, "Motion model").
//
// The segmenter grows one frame at a time; SegmentGaussian is the same code
// fed in a loop, so the two agree bit for bit.
//
// Thread safety: a GaussianSegmenter is not thread-safe; use one per stream.
// SegmentGaussian is a pure function.

#ifndef KINEMATCH_CORE_GAUSSIAN_SEGMENTER_H_
#define KINEMATCH_CORE_GAUSSIAN_SEGMENTER_H_

#include <deque>
#include <string>
#include <vector>

namespace kinematch {

struct GaussianSegmenterOptions {
  // Deviations from mu, in units of sigma, that a frame may have and still
  // belong to the open segment (the paper's `range`).
  double range = 2.0;
  // Minimum segment length in frames (the paper's epsilon); the test starts
  // once the open segment has this many frames.
  int min_frames = 8;
  // Lower bound on sigma in the test, input units (1 cm for a centroid in
  // metres). Must be > 0: a flat segment has sigma = 0.
  double sigma_floor = 0.01;
  // 0 = unbounded; otherwise a segment closes after this many frames.
  // REQUIRES (IsValid): 0 or >= min_frames.
  int max_frames = 0;

  bool IsValid(std::string* error) const;
};

struct GaussianSegment {
  int start = 0;              // first frame
  int end = 0;                // one past the last frame
  std::vector<float> mean;    // per dimension, mu over the segment
  std::vector<float> stddev;  // per dimension, sigma (1/N) over the segment
  int length() const { return end - start; }
};

struct GaussianSegmenterStats {
  int frames = 0;
  int segments = 0;
  int cuts_by_test = 0;        // closed because a frame failed the test
  int cuts_by_max_frames = 0;  // closed because max_frames was reached
};

// Incremental segmentation: AddFrame() one frame at a time, drain closed
// segments with PopSegment(); Finish() closes the open segment.
class GaussianSegmenter {
 public:
  // REQUIRES: dims >= 1, options.IsValid().
  GaussianSegmenter(int dims, const GaussianSegmenterOptions& options);
  GaussianSegmenter(const GaussianSegmenter&) = delete;
  GaussianSegmenter& operator=(const GaussianSegmenter&) = delete;

  // REQUIRES: x has dims finite floats.
  void AddFrame(const float* x);
  // Closes the open segment, if it has any frame. AddFrame may continue
  // afterwards (the next frame starts a new segment).
  void Finish();
  // Moves the oldest closed segment into *out (swapping *out's storage into
  // the queue for reuse, so a caller that pops into the same object does not
  // allocate once warm); false when none is ready.
  bool PopSegment(GaussianSegment* out);

  int dims() const { return dims_; }
  int frames_seen() const { return frames_seen_; }
  const GaussianSegmenterStats& stats() const { return stats_; }

 private:
  bool Accepts(const float* x) const;
  void Close();
  void Start(const float* x);
  void Add(const float* x);

  const int dims_;
  const GaussianSegmenterOptions options_;
  int frames_seen_ = 0;
  int open_start_ = 0;
  int count_ = 0;
  std::vector<double> mean_;  // Welford running mean per dimension
  std::vector<double> m2_;    // Welford sum of squared deviations
  // Closed segments not yet popped: ready_[ready_head_, + ready_count_).
  // Slots outside that range keep their vectors' storage for the next
  // Close(), so closing a segment allocates nothing once warm.
  std::vector<GaussianSegment> ready_;
  size_t ready_head_ = 0;
  size_t ready_count_ = 0;
  GaussianSegmenterStats stats_;
};

// Batch form: the segmenter fed frame by frame, then Finish(). `frames` is
// num_frames x dims floats. stats may be nullptr.
std::vector<GaussianSegment> SegmentGaussian(
    const float* frames, int num_frames, int dims,
    const GaussianSegmenterOptions& options, GaussianSegmenterStats* stats);

// Body centroid per frame: the mean joint position (3 floats) of `positions`
// (num_frames x num_joints x 3, as in motion.h), into *out (num_frames x 3).
void BodyCentroids(const float* positions, int num_frames, int num_joints,
                   std::vector<float>* out);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_GAUSSIAN_SEGMENTER_H_
