// adapters/wire/wire_codec.cc
#include "adapters/wire/wire_codec.h"

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace kinematch {

namespace {

Status Bad(size_t size, const std::string& why) {
  return Status::Corruption("wire message (" + std::to_string(size) +
                            " bytes): " + why);
}

// A string field's text; "" when the field is absent.
std::string Str(const flatbuffers::String* s) {
  return s ? s->str() : std::string();
}

// A topic: `prefix` followed by the session name.
std::string Topic(std::string_view prefix, std::string_view session) {
  std::string t(prefix);
  t.append(session.data(), session.size());
  return t;
}

}  // namespace

std::string FrameTopic(std::string_view session) {
  return Topic(kFrameTopicPrefix, session);
}
std::string MatchTopic(std::string_view session) {
  return Topic(kMatchTopicPrefix, session);
}
std::string StatusTopic(std::string_view session) {
  return Topic(kStatusTopicPrefix, session);
}
std::string EventTopic(std::string_view session) {
  return Topic(kEventTopicPrefix, session);
}

const char* SessionStateName(wire::SessionState state) {
  switch (state) {
    case wire::SessionState::Accepted:
      return "accepted";
    case wire::SessionState::Dropped:
      return "dropped";
    case wire::SessionState::Reset:
      return "reset";
    case wire::SessionState::Expired:
      return "expired";
    case wire::SessionState::Unknown:
      return "unknown";
  }
  return "?";
}

bool ParseFrameTopic(std::string_view topic, std::string_view* session) {
  if (topic.size() <= kFrameTopicPrefix.size() ||
      topic.substr(0, kFrameTopicPrefix.size()) != kFrameTopicPrefix) {
    return false;
  }
  std::string_view s = topic.substr(kFrameTopicPrefix.size());
  if (s.size() > kMaxSessionName) return false;
  *session = s;
  return true;
}

Status SkeletonFromWire(const wire::Skeleton& in, Skeleton* out) {
  const auto* names = in.joint_names();
  const auto* parents = in.parents();
  const size_t n = names ? names->size() : 0;
  const size_t np = parents ? parents->size() : 0;
  if (n == 0) return Status::Corruption("skeleton has no joints");
  if (n != np) {
    return Status::Corruption("skeleton has " + std::to_string(n) +
                              " names but " + std::to_string(np) + " parents");
  }
  out->names.resize(n);
  out->parents.resize(n);
  out->offsets.assign(n, Eigen::Vector3f::Zero());
  for (size_t j = 0; j < n; ++j) {
    const flatbuffers::String* name = names->Get(static_cast<uint32_t>(j));
    out->names[j] = Str(name);
    const int p = parents->Get(static_cast<uint32_t>(j));
    if (p < -1 || p >= static_cast<int>(j) || (j == 0) != (p == -1)) {
      return Status::Corruption("skeleton joint " + std::to_string(j) +
                                " has parent " + std::to_string(p));
    }
    out->parents[j] = p;
  }
  return Status::Ok();
}

bool SameSkeleton(const wire::Skeleton& in, const Skeleton& known) {
  const auto* names = in.joint_names();
  const auto* parents = in.parents();
  const size_t n = known.names.size();
  if (!names || !parents || names->size() != n || parents->size() != n) {
    return false;
  }
  for (size_t j = 0; j < n; ++j) {
    const flatbuffers::String* name = names->Get(static_cast<uint32_t>(j));
    if (!name || name->string_view() != known.names[j]) return false;
    if (parents->Get(static_cast<uint32_t>(j)) != known.parents[j]) {
      return false;
    }
  }
  return true;
}

std::string_view WireEncoder::Finish(wire::Payload type,
                                     flatbuffers::Offset<void> message) {
  wire::FinishEnvelopeBuffer(fbb_, wire::CreateEnvelope(fbb_, type, message));
  return std::string_view(
      reinterpret_cast<const char*>(fbb_.GetBufferPointer()), fbb_.GetSize());
}

std::string_view WireEncoder::EncodeFrame(const FrameData& frame) {
  fbb_.Clear();
  flatbuffers::Offset<wire::Skeleton> skel;
  if (frame.skeleton != nullptr) {
    const Skeleton& s = *frame.skeleton;
    names_.clear();
    parents_.clear();
    for (int j = 0; j < s.num_joints(); ++j) {
      names_.push_back(fbb_.CreateString(s.names[j]));
      parents_.push_back(static_cast<int16_t>(s.parents[j]));
    }
    auto n = fbb_.CreateVector(names_);
    auto p = fbb_.CreateVector(parents_);
    skel = wire::CreateSkeleton(fbb_, n, p);
  }
  auto session = fbb_.CreateString(frame.session.data(), frame.session.size());
  auto positions = fbb_.CreateVector(frame.positions, frame.num_positions);
  wire::FrameBuilder b(fbb_);
  b.add_session(session);
  b.add_seq(frame.seq);
  b.add_capture_time_us(frame.capture_time_us);
  b.add_fps(frame.fps);
  if (frame.skeleton != nullptr) b.add_skeleton(skel);
  b.add_positions(positions);
  return Finish(wire::Payload::Frame, b.Finish().Union());
}

std::string_view WireEncoder::EncodeMatchSet(const MatchSetData& set) {
  fbb_.Clear();
  matches_.clear();
  for (const MatchData& m : set.matches) {
    auto name = fbb_.CreateString(m.motion);
    auto label = fbb_.CreateString(m.label);
    matches_.push_back(wire::CreateMatch(fbb_, name, m.start_frame, m.end_frame,
                                         m.distance, m.confidence, label,
                                         m.fps));
  }
  auto matches = fbb_.CreateVector(matches_);
  auto session = fbb_.CreateString(set.session);
  wire::MatchSetBuilder b(fbb_);
  b.add_session(session);
  b.add_seq(set.seq);
  b.add_capture_time_us(set.capture_time_us);
  b.add_window_first_seq(set.window_first_seq);
  b.add_matches(matches);
  b.add_reason(set.reason);
  b.add_window_frames(set.window_frames);
  return Finish(wire::Payload::MatchSet, b.Finish().Union());
}

std::string_view WireEncoder::EncodeSessionStatus(
    const SessionStatusData& status) {
  fbb_.Clear();
  auto session = fbb_.CreateString(status.session);
  auto reason = fbb_.CreateString(status.reason);
  auto detail = fbb_.CreateString(status.detail);
  wire::SessionStatusBuilder b(fbb_);
  b.add_session(session);
  b.add_state(status.state);
  b.add_reason(reason);
  b.add_detail(detail);
  b.add_seq(status.seq);
  b.add_frames_accepted(status.frames_accepted);
  b.add_frames_dropped(status.frames_dropped);
  b.add_suppressed(status.suppressed);
  return Finish(wire::Payload::SessionStatus, b.Finish().Union());
}

std::string_view WireEncoder::EncodeRecognition(const RecognitionData& event) {
  fbb_.Clear();
  auto session = fbb_.CreateString(event.session);
  auto label = fbb_.CreateString(event.label);
  auto motion = fbb_.CreateString(event.motion);
  wire::RecognitionBuilder b(fbb_);
  b.add_session(session);
  b.add_label(label);
  b.add_motion(motion);
  b.add_confidence(event.confidence);
  b.add_first_seq(event.first_seq);
  b.add_last_seq(event.last_seq);
  b.add_state(event.state);
  return Finish(wire::Payload::Recognition, b.Finish().Union());
}

const char* RecognitionStateName(wire::RecognitionState state) {
  return state == wire::RecognitionState::Ended ? "ended" : "started";
}

Status VerifyEnvelope(const void* data, size_t size,
                      const wire::Envelope** out) {
  *out = nullptr;
  if (data == nullptr || size < 8) return Bad(size, "too short");
  // FlatBuffers reads scalars in place, and its verifier checks alignment
  // relative to the buffer start only; ZeroMQ's zero-copy receive hands out
  // message data at any address. A buffer off 8-byte alignment is verified
  // and read from a per-thread aligned copy (UBSan flagged the reads).
  if (reinterpret_cast<uintptr_t>(data) % 8 != 0) {
    thread_local std::vector<uint64_t> aligned;
    aligned.resize((size + 7) / 8);
    std::memcpy(aligned.data(), data, size);
    data = aligned.data();
  }
  const auto* bytes = static_cast<const uint8_t*>(data);
  if (!wire::EnvelopeBufferHasIdentifier(bytes)) {
    return Bad(size, "file identifier is not KMW1");
  }
  flatbuffers::Verifier verifier(bytes, size);
  if (!wire::VerifyEnvelopeBuffer(verifier)) {
    return Bad(size, "FlatBuffers verification failed");
  }
  *out = wire::GetEnvelope(bytes);
  return Status::Ok();
}

namespace {

// The verified envelope's payload as a T, else an error: the envelope's, or
// "payload is not a <what>".
template <typename T>
Status VerifyPayload(const void* data, size_t size, const char* what,
                     const T** out) {
  const wire::Envelope* env = nullptr;
  if (Status st = VerifyEnvelope(data, size, &env); !st.ok()) return st;
  *out = env->payload_as<T>();
  if (*out == nullptr) {
    return Bad(size, std::string("payload is not a ") + what);
  }
  return Status::Ok();
}

}  // namespace

Status DecodeFrame(const void* data, size_t size, FrameView* out) {
  const wire::Frame* f = nullptr;
  if (Status st = VerifyPayload(data, size, "Frame", &f); !st.ok()) {
    return st;
  }
  if (f->positions() == nullptr) return Bad(size, "Frame has no positions");
  out->session =
      f->session() ? f->session()->string_view() : std::string_view();
  out->seq = f->seq();
  out->capture_time_us = f->capture_time_us();
  out->fps = f->fps();
  out->skeleton = f->skeleton();
  out->positions = f->positions()->data();
  out->num_positions = f->positions()->size();
  return Status::Ok();
}

namespace {

// A verified message's fields into its decoded struct, one overload per
// message that DecodeAs decodes.
void CopyFields(const wire::MatchSet& m, MatchSetData* out) {
  out->session = Str(m.session());
  out->seq = m.seq();
  out->capture_time_us = m.capture_time_us();
  out->window_first_seq = m.window_first_seq();
  out->reason = m.reason();
  out->window_frames = m.window_frames();
  out->matches.clear();
  if (m.matches() != nullptr) {
    for (const wire::Match* x : *m.matches()) {
      if (x == nullptr) continue;
      MatchData d;
      d.motion = Str(x->motion());
      d.start_frame = x->start_frame();
      d.end_frame = x->end_frame();
      d.distance = x->distance();
      d.confidence = x->confidence();
      d.label = Str(x->label());
      d.fps = x->fps();
      out->matches.push_back(std::move(d));
    }
  }
}

void CopyFields(const wire::SessionStatus& s, SessionStatusData* out) {
  out->session = Str(s.session());
  out->state = s.state();
  out->reason = Str(s.reason());
  out->detail = Str(s.detail());
  out->seq = s.seq();
  out->frames_accepted = s.frames_accepted();
  out->frames_dropped = s.frames_dropped();
  out->suppressed = s.suppressed();
}

void CopyFields(const wire::Recognition& r, RecognitionData* out) {
  out->session = Str(r.session());
  out->label = Str(r.label());
  out->motion = Str(r.motion());
  out->confidence = r.confidence();
  out->first_seq = r.first_seq();
  out->last_seq = r.last_seq();
  out->state = r.state();
}

// The envelope's payload verified as a T (VerifyPayload; its errors), then
// its fields copied into *out (CopyFields).
template <typename T, typename Out>
Status DecodeAs(const void* data, size_t size, const char* what, Out* out) {
  const T* payload = nullptr;
  if (Status st = VerifyPayload(data, size, what, &payload); !st.ok()) {
    return st;
  }
  CopyFields(*payload, out);
  return Status::Ok();
}

}  // namespace

Status DecodeMatchSet(const void* data, size_t size, MatchSetData* out) {
  return DecodeAs<wire::MatchSet>(data, size, "MatchSet", out);
}

Status DecodeSessionStatus(const void* data, size_t size,
                           SessionStatusData* out) {
  return DecodeAs<wire::SessionStatus>(data, size, "SessionStatus", out);
}

Status DecodeRecognition(const void* data, size_t size, RecognitionData* out) {
  return DecodeAs<wire::Recognition>(data, size, "Recognition", out);
}

}  // namespace kinematch
