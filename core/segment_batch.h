// core/segment_batch.h: the batch form of an incremental segmenter
// (GaussianSegmenter, KineticIntervalSegmenter): every frame fed in order,
// the closed pieces drained after each, then Finish() and the last ones.
//
// Thread safety: a function of its arguments; the segmenter is the
// caller's and is used from this thread only.

#ifndef KINEMATCH_CORE_SEGMENT_BATCH_H_
#define KINEMATCH_CORE_SEGMENT_BATCH_H_

#include <cstddef>
#include <utility>
#include <vector>

namespace kinematch {

// Feeds `num_frames` frames of `stride` floats each from `frames` to
// `segmenter` (AddFrame), draining it with `pop` after every frame and
// after Finish(), and returns the pieces in the order they closed. When
// `stats` is not null it gets the segmenter's stats() at the end.
template <typename Segmenter, typename Piece, typename Stats>
std::vector<Piece> SegmentBatch(Segmenter* segmenter,
                                bool (Segmenter::*pop)(Piece*),
                                const float* frames, int num_frames,
                                size_t stride, Stats* stats) {
  std::vector<Piece> out;
  Piece piece;
  for (int f = 0; f < num_frames; ++f) {
    segmenter->AddFrame(frames + static_cast<size_t>(f) * stride);
    while ((segmenter->*pop)(&piece)) out.push_back(std::move(piece));
  }
  segmenter->Finish();
  while ((segmenter->*pop)(&piece)) out.push_back(std::move(piece));
  if (stats != nullptr) *stats = segmenter->stats();
  return out;
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_SEGMENT_BATCH_H_
