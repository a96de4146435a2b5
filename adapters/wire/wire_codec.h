// adapters/wire/wire_codec.h: encode and decode kinematch wire messages.
//
// The schema is adapters/wire/kinematch.fbs (namespace kinematch.wire, file
// identifier "KMW1", root Envelope { payload: Payload { Frame, MatchSet,
// SessionStatus, Recognition } }); docs/wire.md is the prose spec. A ZeroMQ
// message is [topic][payload]: "frame.<session>" carries an Envelope{Frame},
// "match.<session>" an Envelope{MatchSet}, "status.<session>" an
// Envelope{SessionStatus}, "event.<session>" an Envelope{Recognition}.
//
// Encoding goes into a caller-owned WireEncoder whose FlatBufferBuilder is
// reused (Clear()ed) between messages, so steady-state encoding does not
// allocate once the builder has grown to the largest message.
//
// Decoding runs the FlatBuffers Verifier over every buffer before reading
// it; a buffer that fails verification, carries the wrong file identifier or
// the wrong payload type gives Status::Corruption naming the byte count and
// the reason. FrameView points into the caller's buffer (zero copy): it is
// valid while that buffer is.
//
// Thread safety: a WireEncoder is not thread-safe (one per thread); the
// decode functions are pure.

#ifndef KINEMATCH_ADAPTERS_WIRE_WIRE_CODEC_H_
#define KINEMATCH_ADAPTERS_WIRE_WIRE_CODEC_H_

#include <flatbuffers/flatbuffers.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "adapters/wire/kinematch_generated.h"
#include "core/motion.h"
#include "core/status.h"

namespace kinematch {

inline constexpr std::string_view kFrameTopicPrefix = "frame.";
inline constexpr std::string_view kMatchTopicPrefix = "match.";
inline constexpr std::string_view kStatusTopicPrefix = "status.";
inline constexpr std::string_view kEventTopicPrefix = "event.";
inline constexpr std::string_view kStatsTopic = "stats";
// Sessions are at most this many bytes (topics stay short, names printable).
inline constexpr size_t kMaxSessionName = 128;

// "frame.<session>", "match.<session>".
std::string FrameTopic(std::string_view session);
std::string MatchTopic(std::string_view session);
std::string StatusTopic(std::string_view session);
std::string EventTopic(std::string_view session);
// The session named by a "frame.<session>" topic; false (and *session
// untouched) for any other topic or an empty/over-long session.
bool ParseFrameTopic(std::string_view topic, std::string_view* session);

// What a sender puts into one Frame.
struct FrameData {
  std::string_view session;
  uint64_t seq = 0;
  uint64_t capture_time_us = 0;
  float fps = 0;
  // Optional: send on the first frame of a session and when the rig changes.
  // Only names and parents go on the wire. Does NOT take ownership.
  const Skeleton* skeleton = nullptr;
  const float* positions = nullptr;  // num_positions floats (joints x 3)
  size_t num_positions = 0;
};

// A decoded Frame, pointing into the received buffer.
struct FrameView {
  std::string_view session;
  uint64_t seq = 0;
  uint64_t capture_time_us = 0;
  float fps = 0;
  const wire::Skeleton* skeleton = nullptr;  // null when absent
  const float* positions = nullptr;          // num_positions floats
  size_t num_positions = 0;
};

// Copies a wire skeleton into a core Skeleton (names, parents; offsets are
// zero: the wire carries positions, not rest offsets). Corruption when the
// name and parent counts differ or a parent is not in [-1, j).
Status SkeletonFromWire(const wire::Skeleton& in, Skeleton* out);
// True when `in` names the same joints with the same parents as `known`.
bool SameSkeleton(const wire::Skeleton& in, const Skeleton& known);

struct MatchData {
  std::string motion;
  uint32_t start_frame = 0;
  uint32_t end_frame = 0;
  float distance = 0;
  // v1.3: -1 = unknown (what a pre-v1.3 service's MatchSet decodes to).
  float confidence = -1;
  std::string label{};
  float fps = 0;  // source rate of the matched motion; 0 = not sent
};

struct MatchSetData {
  std::string session;
  uint64_t seq = 0;
  uint64_t capture_time_us = 0;
  uint64_t window_first_seq = 0;
  std::vector<MatchData> matches;  // best first
  wire::MatchReason reason = wire::MatchReason::Periodic;
  uint32_t window_frames = 0;
};

// What happened to a session's stream (table SessionStatus).
struct SessionStatusData {
  std::string session;
  wire::SessionState state = wire::SessionState::Accepted;
  std::string reason;  // DropReasonName() or "started", "idle", ...
  std::string detail;
  uint64_t seq = 0;
  uint64_t frames_accepted = 0;
  uint64_t frames_dropped = 0;
  uint32_t suppressed = 0;
};
// "accepted", "dropped", "reset", "expired", "unknown".
const char* SessionStateName(wire::SessionState state);

// A motion recognised in a session's MatchSets (table Recognition, v1.4).
struct RecognitionData {
  std::string session;
  std::string label;
  std::string motion;
  float confidence = -1;
  uint64_t first_seq = 0;
  uint64_t last_seq = 0;
  wire::RecognitionState state = wire::RecognitionState::Started;
};
// "started", "ended".
const char* RecognitionStateName(wire::RecognitionState state);

class WireEncoder {
 public:
  WireEncoder() : fbb_(1024) {}
  WireEncoder(const WireEncoder&) = delete;
  WireEncoder& operator=(const WireEncoder&) = delete;

  // Encodes and returns a view of the finished buffer, valid until the next
  // Encode call on this encoder.
  std::string_view EncodeFrame(const FrameData& frame);
  std::string_view EncodeMatchSet(const MatchSetData& set);
  std::string_view EncodeSessionStatus(const SessionStatusData& status);
  std::string_view EncodeRecognition(const RecognitionData& event);

 private:
  // Wraps `message`, a `type` payload, in an Envelope, finishes the buffer
  // and returns its bytes.
  std::string_view Finish(wire::Payload type,
                          flatbuffers::Offset<void> message);
  flatbuffers::FlatBufferBuilder fbb_;
  std::vector<flatbuffers::Offset<flatbuffers::String>> names_;  // scratch
  std::vector<int16_t> parents_;                                 // scratch
  std::vector<flatbuffers::Offset<wire::Match>> matches_;        // scratch
};

// Verifies the buffer and returns its Envelope (null plus Corruption when it
// does not verify or lacks the "KMW1" identifier). *out, and the views of
// DecodeFrame, point into `data`, or, when `data` is not 8-byte aligned,
// into a per-thread aligned copy that the thread's next call replaces.
Status VerifyEnvelope(const void* data, size_t size,
                      const wire::Envelope** out);
// Verifies and decodes a Frame message. Also Corruption when the payload is
// not a Frame or positions is absent. An empty positions vector is valid: it
// is a status request (num_positions == 0).
Status DecodeFrame(const void* data, size_t size, FrameView* out);
// Verifies and decodes a MatchSet message into owned values (clients).
Status DecodeMatchSet(const void* data, size_t size, MatchSetData* out);
// Verifies and decodes a SessionStatus message into owned values (clients).
Status DecodeSessionStatus(const void* data, size_t size,
                           SessionStatusData* out);
// Verifies and decodes a Recognition message into owned values (clients).
Status DecodeRecognition(const void* data, size_t size, RecognitionData* out);

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_WIRE_WIRE_CODEC_H_
