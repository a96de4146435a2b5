// stream/replayer.cc
#include "stream/replayer.h"

#include <chrono>
#include <cmath>
#include <thread>

namespace kinematch {

uint64_t WallMicros() {
  return static_cast<uint64_t>(
      std::chrono::duration_cast<std::chrono::microseconds>(
          std::chrono::system_clock::now().time_since_epoch())
          .count());
}

FrameSource::FrameSource(const Motion* motion, std::string session,
                         uint64_t first_seq, double skeleton_every_seconds)
    : motion_(motion),
      session_(std::move(session)),
      seq_(first_seq),
      skeleton_every_frames_(
          skeleton_every_seconds > 0
              ? std::max(1, static_cast<int>(std::lround(
                                skeleton_every_seconds * motion->fps)))
              : 0) {}

bool FrameSource::Next(FrameData* out) {
  if (index_ >= motion_->num_frames) return false;
  out->session = session_;
  out->seq = seq_++;
  out->fps = static_cast<float>(motion_->fps);
  out->positions = motion_->frame(index_);
  out->num_positions = static_cast<size_t>(motion_->num_joints()) * 3;
  const bool send = frames_since_skeleton_ < 0 ||
                    (skeleton_every_frames_ > 0 &&
                     frames_since_skeleton_ >= skeleton_every_frames_);
  out->skeleton = send ? &motion_->skeleton : nullptr;
  frames_since_skeleton_ = send ? 1 : frames_since_skeleton_ + 1;
  ++index_;
  return true;
}

bool ReplayOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) { return InvalidOption(error, m); };
  auto finite_nonnegative = [](double x) { return std::isfinite(x) && x >= 0; };
  if (session.empty()) return fail("replay session name is empty");
  if (!finite_nonnegative(rate)) {
    return fail("replay rate must be finite and >= 0 (0: as fast as possible)");
  }
  if (!finite_nonnegative(skeleton_every_seconds)) {
    return fail("skeleton period must be finite and >= 0 s");
  }
  if (!finite_nonnegative(start_delay_seconds)) {
    return fail("start delay must be finite and >= 0 s");
  }
  if (max_frames < 0) return fail("max_frames must be >= 0 (0: no limit)");
  return true;
}

Status Replay(const std::vector<Motion>& motions, const ReplayOptions& options,
              FramePublisher* publisher, const std::atomic<bool>* stop,
              ReplayStats* stats) {
  if (std::string e; !options.IsValid(&e)) return Status::InvalidArgument(e);
  if (motions.empty()) return Status::InvalidArgument("nothing to replay");
  for (const Motion& m : motions) {
    if (m.fps <= 0 || m.num_frames <= 0) {
      return Status::InvalidArgument("a motion has no frames or no rate");
    }
  }
  const std::string topic = FrameTopic(options.session);
  WireEncoder encoder;
  FrameData frame;
  uint64_t seq = options.first_seq;
  const auto delay = std::chrono::duration<double>(options.start_delay_seconds);
  std::this_thread::sleep_for(delay);
  auto should_stop = [&] { return stop != nullptr && stop->load(); };
  do {
    for (const Motion& m : motions) {
      FrameSource source(&m, options.session, seq,
                         options.skeleton_every_seconds);
      const auto t0 = std::chrono::steady_clock::now();
      while (!should_stop() && source.Next(&frame)) {
        if (options.rate > 0) {
          const double at = (source.frame_index() - 1) / (m.fps * options.rate);
          std::this_thread::sleep_until(
              t0 +
              std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                  std::chrono::duration<double>(at)));
        }
        frame.capture_time_us = WallMicros();
        const bool ok = publisher->Publish(topic, encoder.EncodeFrame(frame),
                                           /*block=*/options.rate <= 0);
        if (stats) ++(ok ? stats->frames_sent : stats->frames_dropped);
        if (options.max_frames > 0 && stats &&
            stats->frames_sent + stats->frames_dropped >=
                static_cast<uint64_t>(options.max_frames)) {
          return Status::Ok();
        }
      }
      seq = source.next_seq();
      if (stats) ++stats->files;
      if (should_stop()) return Status::Ok();
    }
  } while (options.loop);
  return Status::Ok();
}

}  // namespace kinematch
