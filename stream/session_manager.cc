// stream/session_manager.cc
#include "stream/session_manager.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <limits>

#include "adapters/joint_map.h"
#include "adapters/wire/wire_codec.h"
#include "core/escape.h"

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
    case DropReason::kTooManyJoints:
      return "too_many_joints";
    case DropReason::kSessionTooLarge:
      return "session_too_large";
    case DropReason::kPositionOutOfRange:
      return "position_out_of_range";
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

namespace {

// Window length the seq ring and the analyser are sized for, seconds.
double WindowSeconds(const LiveAnalyzerOptions& analyzer) {
  return analyzer.window_seconds > 0 ? analyzer.window_seconds : 60.0;
}

size_t SeqRingSize(const LiveAnalyzerOptions& analyzer, double fps) {
  return static_cast<size_t>(std::ceil(WindowSeconds(analyzer) * fps * 2.5)) +
         64;
}

}  // namespace

int64_t EstimateSessionBytes(const Skeleton& skeleton, double fps,
                             const LiveAnalyzerOptions& analyzer) {
  // In double: a wild window length must not overflow an integer.
  double bytes = sizeof(Session) + sizeof(LiveAnalyzer);
  for (const std::string& name : skeleton.names) {
    bytes += static_cast<double>(sizeof(std::string) + name.capacity() + 1);
  }
  bytes += static_cast<double>(skeleton.parents.size() * sizeof(int) +
                               skeleton.offsets.size() * sizeof(float) * 3);
  // The seq ring (SeqRingSize) and about two windows of feature and track
  // frames in the analyser.
  const double window = WindowSeconds(analyzer);
  bytes += (std::ceil(window * fps * 2.5) + 64) * sizeof(uint64_t);
  const NormalizeOptions& n = analyzer.analysis.normalize;
  const double frames = 2 * window * n.fps + 64;
  bytes += frames * (n.dims() + 3 * n.num_joints()) * sizeof(float);
  if (!(bytes < 4e18)) return std::numeric_limits<int64_t>::max();
  return static_cast<int64_t>(bytes);
}

bool SessionManagerOptions::IsValid(std::string* error) const {
  std::string message;
  if (!analyzer.IsValid(&message)) {
    if (error) *error = "analyzer: " + message;
    return false;
  }
  auto fail = [error](const char* m) { return InvalidOption(error, m); };
  if (!(idle_timeout_seconds > 0) || !std::isfinite(idle_timeout_seconds)) {
    return fail("idle timeout must be finite and > 0");
  }
  if (max_sessions < 1) return fail("max sessions must be >= 1");
  if (max_session_bytes <= 0) return fail("max session bytes must be > 0");
  if (!(status_interval_seconds >= 0) ||
      !std::isfinite(status_interval_seconds)) {
    return fail("status interval must be finite and >= 0");
  }
  if (max_tracked_names < 0) return fail("max tracked names must be >= 0");
  return true;
}

SessionManager::SessionManager(const SessionManagerOptions& options)
    : options_(options) {
  // A bad option (a zero idle timeout, no session allowed) would make every
  // later decision meaningless; ServiceOptions::IsValid checks them first.
  assert([&] {
    std::string error;
    return options.IsValid(&error);
  }());
}

std::shared_ptr<Session> SessionManager::Find(const std::string& name) const {
  auto it = sessions_.find(name);
  return it == sessions_.end() ? nullptr : it->second;
}

IngestResult SessionManager::Drop(DropReason reason, const Status& why,
                                  std::string_view session, uint64_t seq) {
  const int r = static_cast<int>(reason);
  ++counters_.drops[r];
  if (options_.log) {
    LogLimit& l = log_limits_[r];
    if (l.last_us < 0 || now_us_ - l.last_us >= 1000000) {
      // Escaped as a whole: the message may quote client text.
      spdlog::warn("dropped frame ({}): {}{}", DropReasonName(reason),
                   EscapeText(why.message(), 1024),
                   l.suppressed ? fmt::format(" [+{} more since last report]",
                                              l.suppressed)
                                : std::string());
      l.last_us = now_us_;
      l.suppressed = 0;
    } else {
      ++l.suppressed;
    }
  }
  if (NameHistory* h = History(session); h != nullptr) {
    ++h->dropped;
    const bool first_of_reason = h->last_drop != reason;
    h->last_drop = reason;
    if (first_of_reason) h->last_detail = why.message();
    const int64_t interval =
        static_cast<int64_t>(options_.status_interval_seconds * 1e6);
    if (h->last_status_us[r] < 0 ||
        now_us_ - h->last_status_us[r] >= interval) {
      if (!first_of_reason) h->last_detail = why.message();
      const uint32_t suppressed = h->suppressed[r];
      h->last_status_us[r] = now_us_;
      h->suppressed[r] = 0;
      QueueStatus(session, wire::SessionState::Dropped, DropReasonName(reason),
                  h->last_detail, seq, suppressed);
    } else {
      ++h->suppressed[r];
    }
  }
  IngestResult res;
  res.reason = reason;
  return res;
}

SessionManager::NameHistory* SessionManager::History(std::string_view session) {
  if (!options_.status || session.empty()) return nullptr;
  history_key_.assign(session.data(), session.size());
  auto it = history_.find(history_key_);
  if (it == history_.end()) {
    if (history_.size() >=
        static_cast<size_t>(std::max(1, options_.max_tracked_names))) {
      return nullptr;  // full: counted and logged, no status
    }
    it = history_.emplace(history_key_, NameHistory()).first;
  }
  it->second.last_us = now_us_;
  return &it->second;
}

void SessionManager::QueueStatus(std::string_view session,
                                 wire::SessionState state, std::string reason,
                                 std::string detail, uint64_t seq,
                                 uint32_t suppressed) {
  if (!options_.status) return;
  SessionStatusData& d = status_.emplace_back();
  d.session.assign(session.data(), session.size());
  d.state = state;
  d.reason = std::move(reason);
  // The detail quotes what a client sent (joint names of a rig that does
  // not map): escaped as the log is, for every terminal and page it reaches.
  d.detail = EscapeText(detail, kMaxStatusDetailBytes);
  d.seq = seq;
  d.suppressed = suppressed;
  auto s = sessions_.find(d.session);
  if (s != sessions_.end()) d.frames_accepted = s->second->frames_accepted;
  auto h = history_.find(d.session);
  if (h != history_.end()) d.frames_dropped = h->second.dropped;
}

void SessionManager::TakeStatus(std::vector<SessionStatusData>* out) {
  out->clear();
  out->swap(status_);
}

void SessionManager::ReplyToRequest(std::string_view session) {
  ++counters_.status_requests;
  const std::string name(session);
  auto it = sessions_.find(name);
  auto h = history_.find(name);
  const NameHistory* hist = h == history_.end() ? nullptr : &h->second;
  if (it != sessions_.end()) {
    const Session& s = *it->second;
    std::string detail =
        fmt::format("live: {} joints at {} Hz, last seq {}",
                    s.skeleton.num_joints(), s.fps, s.last_seq);
    if (hist != nullptr && hist->last_drop != DropReason::kCount) {
      detail += fmt::format("; last drop {}: {}",
                            DropReasonName(hist->last_drop), hist->last_detail);
    }
    QueueStatus(session, wire::SessionState::Accepted, "requested",
                std::move(detail), s.last_seq);
  } else if (hist != nullptr && hist->expired) {
    QueueStatus(session, wire::SessionState::Expired, "idle",
                "the session expired (idle timeout); send a skeleton to start "
                "again",
                0);
  } else if (hist != nullptr && hist->last_drop != DropReason::kCount) {
    QueueStatus(session, wire::SessionState::Dropped,
                DropReasonName(hist->last_drop), hist->last_detail, 0);
  } else {
    QueueStatus(session, wire::SessionState::Unknown, "unknown_session",
                "no such session: send a frame with a skeleton to start one",
                0);
  }
}

void SessionManager::CountMalformed() {
  ++counters_.messages;
  Drop(DropReason::kMalformedMessage,
       Status::Corruption("message is not [topic][payload]"));
}

Status SessionManager::NewSession(const std::string& name,
                                  const Skeleton& skeleton, float fps,
                                  std::shared_ptr<Session>* out) {
  StatusOr<std::vector<int>> mapping =
      MapToBody(skeleton, options_.joint_map.get());
  if (!mapping.ok()) return mapping.status();
  auto s = std::make_shared<Session>();
  s->name = name;
  s->skeleton = skeleton;
  s->mapping = std::move(mapping.value());
  s->fps = fps;
  s->analyzer = std::make_unique<LiveAnalyzer>(options_.analyzer, fps);
  RecognizerOptions recognition = options_.recognition;
  recognition.source_fps = fps;  // seq counts the session's frames
  s->recognizer = Recognizer(recognition);
  s->seq_ring.assign(SeqRingSize(options_.analyzer, fps), 0);
  s->body.assign(kBodyJointCount * 3, 0.0f);
  *out = std::move(s);
  return Status::Ok();
}

// A frame on its way through Accept()'s checks.
struct SessionManager::Incoming {
  std::string_view topic;
  std::string_view name;  // the topic's session
  FrameView frame;
  Session* s = nullptr;           // the live session of that name, if any
  const Skeleton* rig = nullptr;  // the session's, or the frame's new one
  bool new_rig = false;           // a skeleton other than the session's
  bool fps_changed = false;       // a rate other than the session's
  bool seq_jump = false;          // a restarted stream (kMaxSeqJump)
  // Whether the session starts (afresh) on this frame.
  bool starts() const { return new_rig || fps_changed || s == nullptr; }
};

std::string SessionManager::Shown() const { return QuoteText(key_); }

IngestResult SessionManager::OnMessage(std::string_view topic, const void* data,
                                       size_t size, int64_t now_us) {
  IngestResult res = Accept(topic, data, size, now_us);
  if (res.session != nullptr) {
    res.intervals_closed =
        res.session->Analyze(res.session->body.data(), res.session->last_seq);
    counters_.intervals_closed += res.intervals_closed;
  }
  return res;
}

IngestResult SessionManager::Accept(std::string_view topic, const void* data,
                                    size_t size, int64_t now_us) {
  now_us_ = now_us;
  ++counters_.messages;
  Incoming in;
  in.topic = topic;
  IngestResult dropped;
  if (!Decode(data, size, &in, &dropped)) return dropped;
  if (in.frame.num_positions == 0) {  // a status request
    ReplyToRequest(in.name);
    return IngestResult();
  }
  if (!CheckRig(&in, &dropped) || !CheckPositions(in, &dropped)) {
    return dropped;
  }
  if (!StartOrContinue(&in, &dropped)) return dropped;
  return Admit(in, now_us);
}

bool SessionManager::Decode(const void* data, size_t size, Incoming* in,
                            IngestResult* dropped) {
  if (!ParseFrameTopic(in->topic, &in->name)) {
    *dropped = Drop(DropReason::kUnknownTopic,
                    Status::InvalidArgument("topic " + QuoteText(in->topic) +
                                            " is not frame.<session>"));
    return false;
  }
  Status st = DecodeFrame(data, size, &in->frame);
  if (!st.ok()) {
    *dropped = Drop(DropReason::kUndecodable, st, in->name);
    return false;
  }
  if (in->frame.num_positions == 0) return true;  // a status request
  key_.assign(in->name.data(), in->name.size());
  const FrameView& frame = in->frame;
  if (!frame.session.empty() && frame.session != in->name) {
    *dropped = Drop(
        DropReason::kSessionMismatch,
        Status::InvalidArgument("Frame.session " + QuoteText(frame.session) +
                                " differs from topic " + QuoteText(in->topic)),
        in->name, frame.seq);
    return false;
  }
  auto it = sessions_.find(key_);
  in->s = it == sessions_.end() ? nullptr : it->second.get();
  return true;
}

bool SessionManager::CheckRig(Incoming* in, IngestResult* dropped) {
  const FrameView& frame = in->frame;
  Session* s = in->s;
  // A skeleton (or rate) other than the session's starts the session afresh.
  in->fps_changed = s != nullptr && frame.fps != s->fps && frame.fps != 0;
  in->new_rig = frame.skeleton != nullptr &&
                (s == nullptr || !SameSkeleton(*frame.skeleton, s->skeleton));
  if (s == nullptr && frame.skeleton == nullptr) {
    *dropped = Drop(DropReason::kNoSkeleton,
                    Status::InvalidArgument("session " + Shown() +
                                            ": frame before any skeleton"),
                    in->name, frame.seq);
    return false;
  }
  in->rig = s != nullptr ? &s->skeleton : nullptr;  // set below when new
  if (in->new_rig) {
    const auto* names = frame.skeleton->joint_names();
    const size_t joints = names != nullptr ? names->size() : 0;
    if (joints > static_cast<size_t>(kMaxSkeletonJoints)) {
      *dropped =
          Drop(DropReason::kTooManyJoints,
               Status::InvalidArgument("session " + Shown() + ": skeleton of " +
                                       std::to_string(joints) +
                                       " joints is over the limit of " +
                                       std::to_string(kMaxSkeletonJoints)));
      return false;
    }
    Status st = SkeletonFromWire(*frame.skeleton, &skeleton_);
    if (!st.ok()) {
      *dropped = Drop(DropReason::kBadSkeleton, st.WithPrefix(Shown()),
                      in->name, frame.seq);
      return false;
    }
    in->rig = &skeleton_;
  }
  if (in->starts() && !SourceFpsInRange(frame.fps)) {
    char buffer[96];
    std::snprintf(buffer, sizeof(buffer), "fps %g is outside [%g, %g] Hz",
                  static_cast<double>(frame.fps), kMinSourceFps, kMaxSourceFps);
    *dropped =
        Drop(DropReason::kBadFps,
             Status::InvalidArgument("session " + Shown() + ": " + buffer),
             in->name, frame.seq);
    return false;
  }
  return true;
}

bool SessionManager::CheckPositions(const Incoming& in, IngestResult* dropped) {
  const FrameView& frame = in.frame;
  const size_t expected = static_cast<size_t>(in.rig->num_joints()) * 3;
  if (frame.num_positions != expected) {
    *dropped = Drop(
        DropReason::kWrongPositionCount,
        Status::InvalidArgument(
            "session " + Shown() + ": " + std::to_string(frame.num_positions) +
            " positions, expected " + std::to_string(expected)),
        in.name, frame.seq);
    return false;
  }
  const int64_t bad = FindBadPosition(frame.positions, frame.num_positions);
  if (bad < 0) return true;
  const float v = frame.positions[bad];
  if (!std::isfinite(v)) {
    *dropped = Drop(DropReason::kNonFinite,
                    Status::InvalidArgument("session " + Shown() +
                                            ": non-finite position at float " +
                                            std::to_string(bad)),
                    in.name, frame.seq);
    return false;
  }
  char buffer[128];
  std::snprintf(buffer, sizeof(buffer),
                ": position %g m at float %lld is beyond +-%g m",
                static_cast<double>(v), static_cast<long long>(bad),
                static_cast<double>(kMaxPositionMetres));
  *dropped = Drop(DropReason::kPositionOutOfRange,
                  Status::InvalidArgument("session " + Shown() + buffer));
  return false;
}

bool SessionManager::StartOrContinue(Incoming* in, IngestResult* dropped) {
  const FrameView& frame = in->frame;
  Session* s = in->s;
  // A seq far ahead of the last is a restarted stream: start afresh rather
  // than count a gap of 2^63 frames (or splice the window across it).
  in->seq_jump = s != nullptr && !in->new_rig && !in->fps_changed &&
                 frame.seq > s->last_seq &&
                 frame.seq - s->last_seq > kMaxSeqJump;
  if (in->starts() || in->seq_jump) return StartSession(in, dropped);
  if (frame.seq <= s->last_seq) {
    *dropped =
        Drop(DropReason::kSeqBackwards,
             Status::InvalidArgument("session " + Shown() + ": seq " +
                                     std::to_string(frame.seq) + " after " +
                                     std::to_string(s->last_seq)),
             in->name, frame.seq);
    return false;
  }
  counters_.seq_gap_frames += frame.seq - s->last_seq - 1;
  return true;
}

bool SessionManager::StartSession(Incoming* in, IngestResult* dropped) {
  const FrameView& frame = in->frame;
  Session* s = in->s;
  const float session_fps = in->seq_jump ? s->fps : frame.fps;
  const int64_t bytes =
      EstimateSessionBytes(*in->rig, session_fps, options_.analyzer);
  if (bytes > options_.max_session_bytes) {
    *dropped = Drop(DropReason::kSessionTooLarge,
                    Status::InvalidArgument(
                        "session " + Shown() + ": would hold " +
                        std::to_string(bytes) + " bytes, over the limit of " +
                        std::to_string(options_.max_session_bytes)),
                    in->name, frame.seq);
    return false;
  }
  if (s == nullptr && sessions_.size() >= static_cast<size_t>(std::max(
                                              0, options_.max_sessions))) {
    // Full: the least recently active session makes room (so that
    // sessions kept alive by a trickle cannot lock new ones out).
    if (options_.max_sessions <= 0 || !EvictLeastRecent()) {
      *dropped =
          Drop(DropReason::kTooManySessions,
               Status::InvalidArgument("session " + Shown() + ": limit of " +
                                       std::to_string(options_.max_sessions)),
               in->name, frame.seq);
      return false;
    }
  }
  std::shared_ptr<Session> fresh;
  Status st = NewSession(key_, *in->rig, session_fps, &fresh);
  if (!st.ok()) {
    *dropped = Drop(DropReason::kUnmappableSkeleton, st.WithPrefix(Shown()),
                    in->name, frame.seq);
    return false;
  }
  if (s != nullptr) fresh->frames_accepted = s->frames_accepted;
  const std::string detail = fmt::format(
      "{} joints at {} Hz", fresh->skeleton.num_joints(), fresh->fps);
  if (s != nullptr) {
    LogReset(*in);
  } else {
    if (NameHistory* h = History(key_); h != nullptr) h->expired = false;
    ++counters_.sessions_created;
    std::string suppressed;
    if (options_.log && LifecycleLogAllowed(&suppressed)) {
      spdlog::info("session {} started: {} joints at {} Hz{}", Shown(),
                   fresh->skeleton.num_joints(), fresh->fps, suppressed);
    }
  }
  if (s != nullptr) {
    QueueStatus(key_, wire::SessionState::Reset,
                in->new_rig       ? "skeleton_changed"
                : in->fps_changed ? "fps_changed"
                                  : "seq_jump",
                "started afresh: " + detail, frame.seq);
  }
  in->s = fresh.get();
  const bool started = sessions_.find(key_) == sessions_.end();
  sessions_[key_] = std::move(fresh);
  if (started) {
    QueueStatus(key_, wire::SessionState::Accepted, "started", detail,
                frame.seq);
  }
  return true;
}

void SessionManager::LogReset(const Incoming& in) {
  ++counters_.sessions_reset;
  if (in.seq_jump) ++counters_.seq_jumps;
  if (!options_.log) return;
  if (in.seq_jump) {
    spdlog::info("session {} reset (seq jumped from {} to {})", Shown(),
                 in.s->last_seq, in.frame.seq);
  } else {
    spdlog::info("session {} reset ({} changed)", Shown(),
                 in.new_rig ? "skeleton" : "fps");
  }
}

IngestResult SessionManager::Admit(const Incoming& in, int64_t now_us) {
  // Accepted: map onto the canonical body (analysed by the caller).
  Session* s = in.s;
  const FrameView& frame = in.frame;
  for (int b = 0; b < kBodyJointCount; ++b) {
    const float* p = frame.positions + 3 * s->mapping[b];
    s->body[3 * b] = p[0];
    s->body[3 * b + 1] = p[1];
    s->body[3 * b + 2] = p[2];
  }
  IngestResult res;
  res.session = s;
  s->last_seq = frame.seq;
  s->last_capture_time_us = frame.capture_time_us;
  s->last_seen_us = now_us;
  ++s->frames_admitted;
  ++s->frames_accepted;
  ++counters_.frames_accepted;
  return res;
}

int Session::Analyze(const float* body_frame, uint64_t seq) {
  const int64_t index = analyzer->source_frames();
  seq_ring[static_cast<size_t>(index % static_cast<int64_t>(seq_ring.size()))] =
      seq;
  return analyzer->AddFrame(body_frame);
}

bool SessionManager::LifecycleLogAllowed(std::string* suppressed) {
  LogLimit& l = lifecycle_log_;
  if (l.last_us >= 0 && now_us_ - l.last_us < 1000000) {
    ++l.suppressed;
    return false;
  }
  if (l.suppressed > 0) {
    *suppressed = fmt::format(
        " [+{} session starts/evictions since last report]", l.suppressed);
  }
  l.last_us = now_us_;
  l.suppressed = 0;
  return true;
}

bool SessionManager::EvictLeastRecent() {
  auto oldest = sessions_.end();
  for (auto it = sessions_.begin(); it != sessions_.end(); ++it) {
    if (oldest == sessions_.end() ||
        it->second->last_seen_us < oldest->second->last_seen_us) {
      oldest = it;
    }
  }
  if (oldest == sessions_.end()) return false;
  std::string suppressed;
  if (options_.log && LifecycleLogAllowed(&suppressed)) {
    spdlog::info(
        "session {} evicted (idle {:.1f} s, least recently active of {}; the "
        "table is full){}",
        QuoteText(oldest->first),
        (now_us_ - oldest->second->last_seen_us) / 1e6, sessions_.size(),
        suppressed);
  }
  const std::string name = oldest->first;
  const uint64_t last_seq = oldest->second->last_seq;
  const double idle_s = (now_us_ - oldest->second->last_seen_us) / 1e6;
  sessions_.erase(oldest);
  ++counters_.sessions_evicted;
  // Its client hears why (it comes back with its next skeleton).
  QueueStatus(name, wire::SessionState::Expired, "evicted",
              fmt::format("least recently active ({:.1f} s idle) of a full "
                          "session table",
                          idle_s),
              last_seq);
  return true;
}

int SessionManager::DropIdle(int64_t now_us) {
  now_us_ = now_us;
  const int64_t limit =
      static_cast<int64_t>(options_.idle_timeout_seconds * 1e6);
  int dropped = 0;
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    if (now_us - it->second->last_seen_us > limit) {
      const double idle_s = (now_us - it->second->last_seen_us) / 1e6;
      if (options_.log) {
        spdlog::info("session {} idle for {:.1f} s: dropped",
                     QuoteText(it->first), idle_s);
      }
      const std::string name = it->first;
      const uint64_t last_seq = it->second->last_seq;
      QueueStatus(name, wire::SessionState::Expired, "idle",
                  fmt::format("no frame for {:.1f} s (idle timeout {} s)",
                              idle_s, options_.idle_timeout_seconds),
                  last_seq);
      if (NameHistory* h = History(name); h != nullptr) h->expired = true;
      it = sessions_.erase(it);
      ++dropped;
    } else {
      ++it;
    }
  }
  counters_.sessions_expired += dropped;
  // Forget names not heard of for a while (bounded memory).
  const int64_t forget_us = std::max<int64_t>(60000000, 6 * limit);
  for (auto it = history_.begin(); it != history_.end();) {
    if (now_us - it->second.last_us > forget_us &&
        sessions_.find(it->first) == sessions_.end()) {
      it = history_.erase(it);
    } else {
      ++it;
    }
  }
  return dropped;
}

}  // namespace kinematch
