// core/gaussian_segmenter.cc: see gaussian_segmenter.h.

#include "core/gaussian_segmenter.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <utility>

#include "core/segment_batch.h"
#include "core/status.h"

namespace kinematch {

bool GaussianSegmenterOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) { return InvalidOption(error, m); };
  if (!(range > 0) || !std::isfinite(range)) {
    return fail("range must be finite and > 0");
  }
  if (min_frames < 1) return fail("min_frames must be >= 1");
  if (!(sigma_floor > 0) || !std::isfinite(sigma_floor)) {
    return fail("sigma_floor must be finite and > 0");
  }
  if (max_frames < 0) return fail("max_frames must be >= 0 (0 = unbounded)");
  if (max_frames > 0 && max_frames < min_frames) {
    return fail("max_frames must be 0 or >= min_frames");
  }
  return true;
}

GaussianSegmenter::GaussianSegmenter(int dims,
                                     const GaussianSegmenterOptions& options)
    : dims_(dims), options_(options), mean_(dims, 0.0), m2_(dims, 0.0) {
  // A bad dims or options would make every later test meaningless.
  assert(dims >= 1);
  assert(options.IsValid(nullptr));
}

bool GaussianSegmenter::Accepts(const float* x) const {
  const double n = count_;
  for (int k = 0; k < dims_; ++k) {
    const double sigma = std::sqrt(m2_[k] / n);
    const double limit = options_.range * std::max(sigma, options_.sigma_floor);
    if (!(std::fabs(x[k] - mean_[k]) < limit)) return false;
  }
  return true;
}

void GaussianSegmenter::Start(const float* x) {
  open_start_ = frames_seen_;
  count_ = 1;
  for (int k = 0; k < dims_; ++k) {
    mean_[k] = x[k];
    m2_[k] = 0;
  }
}

void GaussianSegmenter::Add(const float* x) {
  ++count_;
  const double n = count_;
  for (int k = 0; k < dims_; ++k) {
    const double delta = x[k] - mean_[k];
    mean_[k] += delta / n;
    m2_[k] += delta * (x[k] - mean_[k]);
  }
}

void GaussianSegmenter::Close() {
  if (count_ == 0) return;
  if (ready_count_ == 0) ready_head_ = 0;
  if (ready_head_ + ready_count_ == ready_.size()) {
    if (ready_head_ > 0) {
      // Move the pending run to the front; the free slots (with storage)
      // rotate to the back.
      std::rotate(ready_.begin(), ready_.begin() + ready_head_, ready_.end());
      ready_head_ = 0;
    } else {
      ready_.emplace_back();
    }
  }
  GaussianSegment& segment = ready_[ready_head_ + ready_count_];
  ++ready_count_;
  segment.start = open_start_;
  segment.end = open_start_ + count_;
  segment.mean.resize(dims_);
  segment.stddev.resize(dims_);
  for (int k = 0; k < dims_; ++k) {
    segment.mean[k] = static_cast<float>(mean_[k]);
    segment.stddev[k] = static_cast<float>(std::sqrt(m2_[k] / count_));
  }
  ++stats_.segments;
  count_ = 0;
}

void GaussianSegmenter::AddFrame(const float* x) {
  if (count_ == 0) {
    Start(x);
  } else if (options_.max_frames > 0 && count_ >= options_.max_frames) {
    Close();
    ++stats_.cuts_by_max_frames;
    Start(x);
  } else if (count_ < options_.min_frames || Accepts(x)) {
    Add(x);
  } else {
    Close();
    ++stats_.cuts_by_test;
    Start(x);
  }
  ++frames_seen_;
  ++stats_.frames;
}

void GaussianSegmenter::Finish() { Close(); }

bool GaussianSegmenter::PopSegment(GaussianSegment* out) {
  if (ready_count_ == 0) return false;
  std::swap(*out, ready_[ready_head_]);
  ++ready_head_;
  --ready_count_;
  return true;
}

std::vector<GaussianSegment> SegmentGaussian(
    const float* frames, int num_frames, int dims,
    const GaussianSegmenterOptions& options, GaussianSegmenterStats* stats) {
  GaussianSegmenter segmenter(dims, options);
  return SegmentBatch(&segmenter, &GaussianSegmenter::PopSegment, frames,
                      num_frames, static_cast<size_t>(dims), stats);
}

void BodyCentroids(const float* positions, int num_frames, int num_joints,
                   std::vector<float>* out) {
  out->assign(static_cast<size_t>(num_frames) * 3, 0.0f);
  if (num_joints <= 0) return;
  for (int f = 0; f < num_frames; ++f) {
    const float* p = positions + static_cast<size_t>(f) * num_joints * 3;
    double sum[3] = {0, 0, 0};
    for (int j = 0; j < num_joints; ++j) {
      for (int k = 0; k < 3; ++k) sum[k] += p[3 * j + k];
    }
    for (int k = 0; k < 3; ++k) {
      (*out)[3 * static_cast<size_t>(f) + k] =
          static_cast<float>(sum[k] / num_joints);
    }
  }
}

}  // namespace kinematch
