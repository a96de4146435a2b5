// stream/session_manager.h: live sessions, keyed by name, and validation of
// every incoming frame.
//
// A plain object (no socket): OnMessage() takes one received [topic][payload]
// and either feeds the frame to its session's LiveAnalyzer or drops it with a
// reason. Each session has its own skeleton, joint map (adapters/joint_map.h
// MapToBody, as offline), frame rate and analyser. A frame carrying a
// different skeleton (or rate) than its session's starts that session afresh
// (other sessions carry on); sessions quiet for idle_timeout are dropped by
// DropIdle().
//
// Bad input never stops the service: each class below is counted, logged at
// most once per second per class (with the number suppressed), and dropped.
// Client-supplied text (topics, session and joint names) is logged escaped
// and cut (core/escape.h), so it cannot forge log lines or drive a terminal;
// so is a SessionStatus detail (kMaxStatusDetailBytes of it).
//
// Bounds, so that one session never costs the others more than its share
// (docs/wire.md "Limits"):
//   - fps in [kMinSourceFps, kMaxSourceFps] = [1, 1000] Hz (else bad_fps): the
//     resampler's work per frame is at most 1000 feature frames;
//   - at most kMaxSkeletonJoints = 1000 joints (else too_many_joints);
//   - the bytes a session holds (skeleton, seq ring, analysis window) at most
//     max_session_bytes (else session_too_large);
//   - every coordinate within +-kMaxPositionMetres = 1e4 m (else
//     position_out_of_range; NaN/inf stay non_finite);
//   - a seq jump of more than kMaxSeqJump frames is a restart of the stream:
//     the session starts afresh (counted in sessions_reset and seq_jumps, not
//     in seq_gap_frames);
//   - when max_sessions are live, a new session evicts the least recently
//     active one (counted in sessions_evicted), so sessions kept alive by a
//     trickle of frames cannot lock legitimate new ones out.
//
// Status events (wire table SessionStatus, published by the service on
// "status.<session>"): the manager queues one when a session starts, resets
// or expires, when a session name first drops a frame for a reason (then at
// most once per reason per status_interval_seconds per session name, the
// rest counted in `suppressed`), and in reply to a status request: a frame
// whose positions vector is empty (nothing else in it is used; it is
// neither accepted nor dropped). Drops are attributed to the topic's session
// name, so a client whose rig never maps still hears why; the reply to a
// request names the last drop when the session does not exist. What is
// remembered per name is bounded (see max_tracked_names) and forgotten after
// a while (max(60 s, 6 x idle_timeout)). TakeStatus() hands the queue over.
//
// Thread safety: not thread-safe; the ingest thread owns the manager. A
// Session's analysis fields may be used by one other thread at a time (see
// Session and stream/service.h).

#ifndef KINEMATCH_STREAM_SESSION_MANAGER_H_
#define KINEMATCH_STREAM_SESSION_MANAGER_H_

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/wire/wire_codec.h"
#include "core/database.h"
#include "core/live_analyzer.h"
#include "core/motion.h"
#include "core/recognizer.h"
#include "core/status.h"
#include "stream/live_matcher.h"

namespace kinematch {

enum class DropReason : int {
  kUndecodable = 0,     // FlatBuffers verification failed / wrong identifier
  kMalformedMessage,    // not exactly [topic][payload]
  kUnknownTopic,        // not "frame.<session>"
  kSessionMismatch,     // Frame.session differs from the topic's session
  kNoSkeleton,          // first frame of a session without a skeleton
  kBadSkeleton,         // skeleton names/parents inconsistent
  kUnmappableSkeleton,  // MapToBody failed (unsupported rig)
  kBadFps,              // fps not finite and > 0
  kWrongPositionCount,  // positions != 3 x joints
  kNonFinite,           // NaN or infinity in positions
  kSeqBackwards,        // seq <= the session's last seq
  kTooManySessions,     // max_sessions reached (max_sessions <= 0 only)
  kTooManyJoints,       // skeleton over kMaxSkeletonJoints
  kSessionTooLarge,     // session would hold over max_session_bytes
  kPositionOutOfRange,  // a finite coordinate beyond kMaxPositionMetres
  kCount
};
const char* DropReasonName(DropReason reason);

struct SessionManagerOptions {
  LiveAnalyzerOptions analyzer;
  double idle_timeout_seconds = 10.0;
  int max_sessions = 1024;
  // Bytes one session may hold (its skeleton, seq ring and analysis window).
  int64_t max_session_bytes = int64_t{1} << 20;
  bool log = true;     // rate-limited spdlog warnings for drops
  bool status = true;  // queue status events (TakeStatus)
  double status_interval_seconds = 1.0;  // per name and drop reason
  int max_tracked_names = 4096;  // names whose drops/expiry are remembered
  // A user's joint map (`serve --joint-map`), tried before the built-in
  // rigs for every session's skeleton; null = built-in rigs only.
  std::shared_ptr<const JointMap> joint_map;

  // The analyzer's options, idle timeout finite and > 0, max_sessions >= 1,
  // max_session_bytes > 0, status interval finite and >= 0,
  // max_tracked_names >= 0.
  bool IsValid(std::string* error) const;
  // Each new session's Recognizer (the service sets it from its options).
  RecognizerOptions recognition;
};

// A match request's window and what its MatchSet echoes; written and read
// by whoever analyses the session (stream/service.h: the worker running
// the session's task).
struct MatchJob {
  AnalyzedMotion window;
  uint64_t seq = 0;              // newest frame
  uint64_t capture_time_us = 0;  // of the newest frame
  int64_t newest_recv_us = 0;    // service clock when the newest arrived
  bool interval_closed = false;
  // The task's stage times (ServiceStats' breakdown): when it started, its
  // analysis and its BuildWindow, us.
  int64_t task_start_us = 0;
  int64_t analysis_us = 0;
  int64_t window_us = 0;
};

// One accepted frame waiting to be analysed (the service's per-session
// inbox): the canonical body frame and what its MatchSet would echo.
struct PendingFrame {
  uint64_t seq = 0;
  uint64_t capture_time_us = 0;
  int64_t recv_us = 0;  // service clock at arrival
  std::array<float, kBodyJointCount * 3> body{};
};

// A live session. Two owners, so that its analysis can run off the thread
// that validates frames:
//   - admission (SessionManager, the ingest thread): name, rig, fps, seq
//     bookkeeping, counters, `body` (the last accepted frame);
//   - analysis (whoever calls Analyze(): OnMessage's caller, or the service
//     worker running the session's task): the analyser, the seq ring and
//     the match fields below.
// The service's `inbox` and `scheduled` are guarded by its queue mutex.
struct Session {
  // --- admission ---
  std::string name;
  Skeleton skeleton;
  std::vector<int> mapping;  // body joint -> skeleton joint
  float fps = 0;
  uint64_t last_seq = 0;
  uint64_t last_capture_time_us = 0;
  int64_t last_seen_us = 0;
  uint64_t frames_accepted = 0;  // carried across resets
  int64_t frames_admitted = 0;   // accepted into this Session object
  std::vector<float> body;       // the last accepted frame, kBodyJointCount x 3
  // --- analysis ---
  std::unique_ptr<LiveAnalyzer> analyzer;
  std::vector<uint64_t> seq_ring;  // source frame index -> seq
  uint64_t analyzed_seq = 0;       // newest frame fed to the analyser
  uint64_t analyzed_capture_time_us = 0;
  int64_t analyzed_recv_us = 0;
  int64_t last_request_us = 0;    // last match request (service)
  int64_t next_periodic_us = -1;  // next periodic slot (service; -1: unset)
  bool want_interval = false;     // an interval closed, not yet matched
  double phase = 0;               // golden-ratio phase in [0, 1) (service)
  double interval_due_frame = 0;  // interval_spread: the source frame count
                                  // at which a close may match
  // A due close found the window shorter than --min-window: it is
  // spread again from the frame where the window first is long enough.
  bool interval_short = false;
  uint64_t matched_seq = 0;  // newest frame a MatchSet was built on
  MatchJob job;
  Recognizer recognizer;        // its MatchSets' top hits -> recognition events
  LiveMatchState window_state;  // where its current motion began
  // --- the service's queue (guarded by its mutex) ---
  std::vector<PendingFrame> inbox;
  bool scheduled = false;      // in the run queue or being run by a worker
  bool final_request = false;  // Stop(): match the newest frame once
  bool job_pending = false;    // `job` is prepared: its task matches first

  // Feeds one canonical body frame with its seq to the analyser (the seq
  // ring follows); returns the intervals that closed on it.
  int Analyze(const float* body_frame, uint64_t seq);
  // Seq of source frame `index` (clamped to what the ring still holds).
  uint64_t SeqOf(int64_t index) const;
};

struct SessionCounters {
  uint64_t messages = 0;
  uint64_t frames_accepted = 0;
  std::array<uint64_t, static_cast<int>(DropReason::kCount)> drops{};
  uint64_t seq_gap_frames = 0;  // frames missing between accepted seqs
  uint64_t sessions_created = 0;
  uint64_t sessions_reset = 0;  // skeleton or rate changed
  uint64_t sessions_expired = 0;
  uint64_t sessions_evicted = 0;  // least recently active, table full
  uint64_t seq_jumps = 0;         // seq jumps > kMaxSeqJump (also a reset)
  uint64_t intervals_closed = 0;
  uint64_t status_requests = 0;  // frames with empty positions
  uint64_t dropped_total() const;
};

struct IngestResult {
  Session* session = nullptr;  // null when dropped
  int intervals_closed = 0;
  DropReason reason = DropReason::kCount;
};

// A seq advancing by more than this is a restarted stream, not a gap.
inline constexpr uint64_t kMaxSeqJump = uint64_t{1} << 20;
// Bytes of a SessionStatus detail (escaped: core/escape.h).
inline constexpr size_t kMaxStatusDetailBytes = 1024;

// Bytes a session with this skeleton and rate holds (estimate used for
// max_session_bytes; the analysis window is sized by the options).
int64_t EstimateSessionBytes(const Skeleton& skeleton, double fps,
                             const LiveAnalyzerOptions& analyzer);

// Not copyable or movable: it owns every session. Nothing it holds forbids a
// copy, so it deletes one (docs/design.md, Copying).
class SessionManager {
 public:
  explicit SessionManager(const SessionManagerOptions& options);
  SessionManager(const SessionManager&) = delete;
  SessionManager& operator=(const SessionManager&) = delete;

  // One received message, validated and analysed: Accept() then, when
  // accepted, Session::Analyze() (intervals counted). now_us: the service's
  // clock.
  IngestResult OnMessage(std::string_view topic, const void* data, size_t size,
                         int64_t now_us);
  // Validation and the session table only: on acceptance the session's
  // `body` holds the canonical frame and its seq fields are updated; the
  // frame is not analysed (the caller runs Session::Analyze, possibly on
  // another thread, and counts the intervals with CountIntervals).
  IngestResult Accept(std::string_view topic, const void* data, size_t size,
                      int64_t now_us);
  void CountIntervals(int n) { counters_.intervals_closed += n; }
  // Counts (and logs) a message the subscriber could not split.
  void CountMalformed();
  // Drops sessions not seen for idle_timeout; returns how many.
  int DropIdle(int64_t now_us);

  size_t num_sessions() const { return sessions_.size(); }
  // Shared so an in-flight match job keeps a dropped/reset session alive.
  std::shared_ptr<Session> Find(const std::string& name) const;
  const std::unordered_map<std::string, std::shared_ptr<Session>>& sessions()
      const {
    return sessions_;
  }
  const SessionCounters& counters() const { return counters_; }

  // Moves the queued status events into *out (cleared first), oldest first.
  void TakeStatus(std::vector<SessionStatusData>* out);

 private:
  // session: the topic's session name ("" when unknown); seq: the frame's.
  IngestResult Drop(DropReason reason, const Status& why,
                    std::string_view session = {}, uint64_t seq = 0);
  // What is remembered of a session name for status events.
  struct NameHistory {
    std::array<int64_t, static_cast<int>(DropReason::kCount)> last_status_us;
    std::array<uint32_t, static_cast<int>(DropReason::kCount)> suppressed{};
    uint64_t dropped = 0;
    DropReason last_drop = DropReason::kCount;
    std::string last_detail;
    bool expired = false;
    int64_t last_us = 0;
    NameHistory() { last_status_us.fill(-1); }
  };
  // Null when the name is not tracked (the table is full).
  NameHistory* History(std::string_view session);
  void QueueStatus(std::string_view session, wire::SessionState state,
                   std::string reason, std::string detail, uint64_t seq,
                   uint32_t suppressed = 0);
  void ReplyToRequest(std::string_view session);
  // Evicts the least recently active session; false when there is none.
  bool EvictLeastRecent();
  Status NewSession(const std::string& name, const Skeleton& skeleton,
                    float fps, std::shared_ptr<Session>* out);
  // Accept()'s steps, in order; each returns false with *dropped set when
  // the frame is dropped.
  struct Incoming;
  bool Decode(const void* data, size_t size, Incoming* in,
              IngestResult* dropped);
  bool CheckRig(Incoming* in, IngestResult* dropped);
  bool CheckPositions(const Incoming& in, IngestResult* dropped);
  // A new session, a reset (rig, rate, seq jump) or the next seq.
  bool StartOrContinue(Incoming* in, IngestResult* dropped);
  bool StartSession(Incoming* in, IngestResult* dropped);
  void LogReset(const Incoming& in);
  IngestResult Admit(const Incoming& in, int64_t now_us);
  // The session being accepted, as logs and errors show it (escaped, cut);
  // built only when needed, not on the accepted path.
  std::string Shown() const;

  const SessionManagerOptions options_;
  std::unordered_map<std::string, std::shared_ptr<Session>> sessions_;
  SessionCounters counters_;
  std::string key_;    // scratch: session name
  Skeleton skeleton_;  // scratch: decoded skeleton
  struct LogLimit {
    int64_t last_us = -1;
    uint64_t suppressed = 0;
  };
  std::array<LogLimit, static_cast<int>(DropReason::kCount)> log_limits_{};
  // Session starts and evictions: a flood of new sessions evicts one per
  // frame, so these lines are rate-limited too (once per second).
  LogLimit lifecycle_log_;
  // True (and the suppressed count reported) when a lifecycle line may be
  // logged now.
  bool LifecycleLogAllowed(std::string* suppressed);
  int64_t now_us_ = 0;
  std::unordered_map<std::string, NameHistory> history_;
  std::string history_key_;  // scratch
  std::vector<SessionStatusData> status_;
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_SESSION_MANAGER_H_
