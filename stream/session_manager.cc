// stream/session_manager.cc
#include "stream/session_manager.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "adapters/joint_map.h"
#include "adapters/wire/wire_codec.h"

namespace kinematch {

const char* DropReasonName(DropReason reason) {
  switch (reason) {
    case DropReason::kUndecodable:
      return "undecodable";
    case DropReason::kMalformedMessage:
      return "malformed_message";
    case DropReason::kUnknownTopic:
      return "unknown_topic";
    case DropReason::kSessionMismatch:
      return "session_mismatch";
    case DropReason::kNoSkeleton:
      return "no_skeleton";
    case DropReason::kBadSkeleton:
      return "bad_skeleton";
    case DropReason::kUnmappableSkeleton:
      return "unmappable_skeleton";
    case DropReason::kBadFps:
      return "bad_fps";
    case DropReason::kWrongPositionCount:
      return "wrong_position_count";
    case DropReason::kNonFinite:
      return "non_finite";
    case DropReason::kSeqBackwards:
      return "seq_backwards";
    case DropReason::kTooManySessions:
      return "too_many_sessions";
    case DropReason::kCount:
      break;
  }
  return "?";
}

uint64_t SessionCounters::dropped_total() const {
  uint64_t n = 0;
  for (uint64_t d : drops) n += d;
  return n;
}

uint64_t Session::SeqOf(int64_t index) const {
  const int64_t cap = static_cast<int64_t>(seq_ring.size());
  const int64_t newest = analyzer ? analyzer->source_frames() - 1 : 0;
  if (index > newest) index = newest;
  if (index < newest - cap + 1) index = newest - cap + 1;
  if (index < 0) index = 0;
  return seq_ring[static_cast<size_t>(index % cap)];
}

SessionManager::SessionManager(const SessionManagerOptions& options)
    : options_(options) {}

std::shared_ptr<Session> SessionManager::Find(const std::string& name) const {
  auto it = sessions_.find(name);
  return it == sessions_.end() ? nullptr : it->second;
}

IngestResult SessionManager::Drop(DropReason reason, const Status& why) {
  const int r = static_cast<int>(reason);
  ++counters_.drops[r];
  if (options_.log) {
    LogLimit& l = log_limits_[r];
    if (l.last_us < 0 || now_us_ - l.last_us >= 1000000) {
      spdlog::warn(
          "dropped frame ({}): {}{}", DropReasonName(reason), why.message(),
          l.suppressed
              ? fmt::format(" [+{} more since last report]", l.suppressed)
              : std::string());
      l.last_us = now_us_;
      l.suppressed = 0;
    } else {
      ++l.suppressed;
    }
  }
  IngestResult res;
  res.reason = reason;
  return res;
}

void SessionManager::CountMalformed() {
  ++counters_.messages;
  Drop(DropReason::kMalformedMessage,
       Status::Corruption("message is not [topic][payload]"));
}

Status SessionManager::NewSession(const std::string& name,
                                  const Skeleton& skeleton, float fps,
                                  std::shared_ptr<Session>* out) {
  StatusOr<std::vector<int>> mapping = MapToBody(skeleton);
  if (!mapping.ok()) return mapping.status();
  auto s = std::make_shared<Session>();
  s->name = name;
  s->skeleton = skeleton;
  s->mapping = std::move(mapping.value());
  s->fps = fps;
  s->analyzer = std::make_unique<LiveAnalyzer>(options_.analyzer, fps);
  const double w = options_.analyzer.window_seconds > 0
                       ? options_.analyzer.window_seconds
                       : 60.0;
  s->seq_ring.assign(static_cast<size_t>(std::ceil(w * fps * 2.5)) + 64, 0);
  s->body.assign(kBodyJointCount * 3, 0.0f);
  *out = std::move(s);
  return Status::Ok();
}

IngestResult SessionManager::OnMessage(std::string_view topic, const void* data,
                                       size_t size, int64_t now_us) {
  now_us_ = now_us;
  ++counters_.messages;
  std::string_view session_name;
  if (!ParseFrameTopic(topic, &session_name)) {
    return Drop(
        DropReason::kUnknownTopic,
        Status::InvalidArgument(
            "topic '" +
            std::string(topic.substr(0, std::min<size_t>(topic.size(), 64))) +
            "' is not frame.<session>"));
  }
  FrameView frame;
  Status st = DecodeFrame(data, size, &frame);
  if (!st.ok()) return Drop(DropReason::kUndecodable, st);
  if (!frame.session.empty() && frame.session != session_name) {
    return Drop(DropReason::kSessionMismatch,
                Status::InvalidArgument("Frame.session differs from topic " +
                                        std::string(topic)));
  }
  key_.assign(session_name.data(), session_name.size());
  auto it = sessions_.find(key_);
  Session* s = it == sessions_.end() ? nullptr : it->second.get();

  // A skeleton (or rate) other than the session's starts the session afresh.
  const bool fps_changed =
      s != nullptr && frame.fps != s->fps && frame.fps != 0;
  const bool new_rig =
      frame.skeleton != nullptr &&
      (s == nullptr || !SameSkeleton(*frame.skeleton, s->skeleton));
  if (s == nullptr && frame.skeleton == nullptr) {
    return Drop(DropReason::kNoSkeleton,
                Status::InvalidArgument("session '" + key_ +
                                        "': frame before any skeleton"));
  }
  const Skeleton* rig =
      s != nullptr ? &s->skeleton : nullptr;  // set below when new
  if (new_rig) {
    st = SkeletonFromWire(*frame.skeleton, &skeleton_);
    if (!st.ok()) return Drop(DropReason::kBadSkeleton, st.WithPrefix(key_));
    rig = &skeleton_;
  }
  if (new_rig || fps_changed || s == nullptr) {
    // >= 1 Hz: the resampler emits up to 30/fps feature frames per frame.
    if (!(std::isfinite(frame.fps) && frame.fps >= 1 && frame.fps <= 10000)) {
      return Drop(DropReason::kBadFps,
                  Status::InvalidArgument("session '" + key_ + "': fps " +
                                          std::to_string(frame.fps) +
                                          " (must be 1-10000)"));
    }
  }
  const size_t expected = static_cast<size_t>(rig->num_joints()) * 3;
  if (frame.num_positions != expected) {
    return Drop(
        DropReason::kWrongPositionCount,
        Status::InvalidArgument(
            "session '" + key_ + "': " + std::to_string(frame.num_positions) +
            " positions, expected " + std::to_string(expected)));
  }
  for (size_t i = 0; i < frame.num_positions; ++i) {
    if (!std::isfinite(frame.positions[i])) {
      return Drop(DropReason::kNonFinite,
                  Status::InvalidArgument("session '" + key_ +
                                          "': non-finite position at float " +
                                          std::to_string(i)));
    }
  }
  if (new_rig || fps_changed || s == nullptr) {
    if (s == nullptr &&
        sessions_.size() >= static_cast<size_t>(options_.max_sessions)) {
      return Drop(
          DropReason::kTooManySessions,
          Status::InvalidArgument("session '" + key_ + "': limit of " +
                                  std::to_string(options_.max_sessions)));
    }
    std::shared_ptr<Session> fresh;
    st = NewSession(key_, *rig, frame.fps, &fresh);
    if (!st.ok()) {
      return Drop(DropReason::kUnmappableSkeleton, st.WithPrefix(key_));
    }
    if (s != nullptr) {
      ++counters_.sessions_reset;
      if (options_.log) {
        spdlog::info("session '{}' reset ({} changed)", key_,
                     new_rig ? "skeleton" : "fps");
      }
    } else {
      ++counters_.sessions_created;
      if (options_.log) {
        spdlog::info("session '{}' started: {} joints at {} Hz", key_,
                     fresh->skeleton.num_joints(), fresh->fps);
      }
    }
    s = fresh.get();
    sessions_[key_] = std::move(fresh);
  } else {
    if (frame.seq <= s->last_seq) {
      return Drop(
          DropReason::kSeqBackwards,
          Status::InvalidArgument("session '" + key_ + "': seq " +
                                  std::to_string(frame.seq) + " after " +
                                  std::to_string(s->last_seq)));
    }
    counters_.seq_gap_frames += frame.seq - s->last_seq - 1;
  }

  // Accepted: map onto the canonical body and feed the analyser.
  for (int b = 0; b < kBodyJointCount; ++b) {
    const float* p = frame.positions + 3 * s->mapping[b];
    s->body[3 * b] = p[0];
    s->body[3 * b + 1] = p[1];
    s->body[3 * b + 2] = p[2];
  }
  const int64_t index = s->analyzer->source_frames();
  s->seq_ring[static_cast<size_t>(
      index % static_cast<int64_t>(s->seq_ring.size()))] = frame.seq;
  IngestResult res;
  res.intervals_closed = s->analyzer->AddFrame(s->body.data());
  res.session = s;
  s->last_seq = frame.seq;
  s->last_capture_time_us = frame.capture_time_us;
  s->last_seen_us = now_us;
  ++counters_.frames_accepted;
  counters_.intervals_closed += res.intervals_closed;
  return res;
}

int SessionManager::DropIdle(int64_t now_us) {
  const int64_t limit =
      static_cast<int64_t>(options_.idle_timeout_seconds * 1e6);
  int dropped = 0;
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    if (now_us - it->second->last_seen_us > limit) {
      if (options_.log) {
        spdlog::info("session '{}' idle for {:.1f} s: dropped", it->first,
                     (now_us - it->second->last_seen_us) / 1e6);
      }
      it = sessions_.erase(it);
      ++dropped;
    } else {
      ++it;
    }
  }
  counters_.sessions_expired += dropped;
  return dropped;
}

}  // namespace kinematch
