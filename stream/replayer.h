// stream/replayer.h: recorded motion files as live frame streams.
//
// FrameSource is the plain stage: it walks a Motion and fills the next
// FrameData (seq, capture time, positions, and the skeleton on the first
// frame and every skeleton_every_seconds so a service that started late or
// dropped the session picks it up again). Replay() drives a FramePublisher
// from a list of motions with real-time pacing (rate 1 = recorded speed,
// 0 = as fast as possible with publisher backpressure), optionally looping.
// Consecutive files of different rigs change the skeleton, which resets the
// session at the service.
//
// Thread safety: a FrameSource is not thread-safe; Replay() uses its own.

#ifndef KINEMATCH_STREAM_REPLAYER_H_
#define KINEMATCH_STREAM_REPLAYER_H_

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "core/motion.h"
#include "core/status.h"
#include "stream/match_publisher.h"

namespace kinematch {

struct ReplayOptions {
  std::string session = "replay";
  double rate = 1.0;  // playback speed; 0 = as fast as possible
  bool loop = false;
  double skeleton_every_seconds = 1.0;  // resend the skeleton (0 = first only)
  // Pause after connecting before the first frame (PUB/SUB slow joiner).
  double start_delay_seconds = 0.5;
  uint64_t first_seq = 1;
  int max_frames = 0;  // 0 = no limit (tests)

  // A session name, and rate, skeleton period and start delay finite and
  // >= 0, max_frames >= 0.
  bool IsValid(std::string* error) const;
};

struct ReplayStats {
  uint64_t frames_sent = 0;
  uint64_t frames_dropped = 0;
  uint64_t files = 0;
};

// Walks one motion frame by frame.
class FrameSource {
 public:
  // motion must outlive the source; it is NOT copied.
  FrameSource(const Motion* motion, std::string session, uint64_t first_seq,
              double skeleton_every_seconds);
  // Fills *out with frame `frame_index()` and advances; false at the end.
  // capture_time_us is left to the caller.
  bool Next(FrameData* out);
  int frame_index() const { return index_; }
  uint64_t next_seq() const { return seq_; }

 private:
  const Motion* motion_;
  std::string session_;
  uint64_t seq_;
  int index_ = 0;
  int skeleton_every_frames_;
  int frames_since_skeleton_ = -1;
};

// Publishes the motions in order (looping if asked) until done or *stop.
Status Replay(const std::vector<Motion>& motions, const ReplayOptions& options,
              FramePublisher* publisher, const std::atomic<bool>* stop,
              ReplayStats* stats);

// Wall-clock microseconds since the Unix epoch (capture_time_us of replay).
uint64_t WallMicros();

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_REPLAYER_H_
