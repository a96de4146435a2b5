// stream/service.h: the live matching service behind `kinematch serve`.
//
// Threads:
//   - ingest (one): FrameSubscriber -> SessionManager::Accept (decode,
//     validate, session table). An accepted frame of a session that no
//     worker holds (none queued or running) is analysed right here, and
//     when a MatchSet falls due its window is built here too; only then is
//     the session handed to a worker (one wakeup per MatchSet, not per
//     frame). A frame of a session a worker holds waits in that session's
//     inbox, for the worker. Also drops idle sessions and logs stats. An
//     in-process source's frames (Inject(), the WebSocket gateway) take the
//     same steps on their caller's thread, serialised with this one. It
//     never searches or publishes MatchSets (unless workers = -1), so a slow
//     search never delays another session's frames; a frame's analysis is
//     about a microsecond on average (interval closes' fits included; `bench
//     stream` prints it).
//   - workers (options.workers; 0 = DefaultWorkers(): one per core less
//     the ingest thread's, at least two on two cores; -1 = none: ingest
//     searches and publishes too):
//     take a session from the run queue and run its task: the MatchSet
//     ingest prepared (search the window with the LiveMatcher, encode,
//     publish), then the session's inbox, if frames came meanwhile (fed to
//     its analyser; a MatchSet when one is due).
// A session's analysis is owned by ingest or by at most one worker at a time
// (the hand-over is under the run queue's mutex; its frames are analysed in
// order); at most kMaxPendingFrames of its frames wait (beyond, ingest
// waits for the workers, and the frame socket's queue takes the excess); the
// MatchSets of one instant for different sessions (a capture system sends
// every actor's frame at once) are separate tasks spread over all workers.
// Frames that arrive while a session's task runs wait in its inbox and are
// analysed together by its next task, with one MatchSet on the newer window
// (coalesced), so matching work is bounded by the number of sessions and a
// slow search delays only that session. Where a MatchSet's latency goes:
// ServiceStats' arrival_lag, queue_wait, analysis_time, window_time,
// search_time and publish_time (on /metrics).
//
// A MatchSet is requested when a kinetic interval closes (reason
// IntervalClosed) and otherwise at match_rate_hz per session (Periodic).
// Periodic requests fall on a per-session grid of slots whose phase is
// spread over the period by the order sessions start (golden-ratio
// offsets), so sessions started in the same instant do not all search in
// the same instant every period; a slot closer than half a period after
// the session's previous MatchSet is skipped.
// Which window a MatchSet describes is the LiveMatcher's choice
// (stream/live_matcher.h, options.window: by default anchored where the
// session's current motion began); its window_first_seq / window_frames
// are that window's, and --min-confidence applies to its hits after the
// choice (an empty MatchSet: nothing close). After each MatchSet the
// session's Recognizer (core/recognizer.h, options.recognition) may publish
// Recognition events on "event.<session>" (options.events).
// Latency (frame -> match) is measured on the service clock from the
// arrival of the window's newest frame to the MatchSet's send.
//
// Sharding (options.shard, stream/shard.h): frames whose topic names a
// session of another shard are dropped before decoding and counted as
// frames_other_shard (not an error, not in ingest.messages). With
// options.routed_frames the frame socket subscribes to this shard's routed
// prefix only, so other shards' frames are filtered at the router and
// frames_other_shard counts only misrouted ones (a router of another N).
//
// Index swap: SwapIndex() replaces the shared index; each match job takes
// the index current when it starts (a shared_ptr, so a search in flight
// keeps the old one alive), sessions keep their live state. A new index
// must have the same analysis options (features, rates, interval and
// segment settings) as the running one, since live sessions' windows were
// analysed with them.
//
// Stop() drains: frames already received (queued in the frame socket) are
// still ingested, every session whose newest frame has not been matched
// gets a final MatchSet, and queued jobs are published, all within
// options.drain_seconds; then the sockets close.
//
// Thread safety: Start/Stop from one thread; Snapshot(), Sessions(),
// SwapIndex(), index() and ready() from any.

#ifndef KINEMATCH_STREAM_SERVICE_H_
#define KINEMATCH_STREAM_SERVICE_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "core/database.h"
#include "core/recognizer.h"
#include "core/status.h"
#include "core/thread_annotations.h"
#include "stream/frame_subscriber.h"
#include "stream/live_matcher.h"
#include "stream/match_publisher.h"
#include "stream/session_manager.h"
#include "stream/shard.h"

namespace kinematch {

// Accepted frames one session may have waiting for analysis.
inline constexpr size_t kMaxPendingFrames = 1024;

struct ServiceOptions {
  SubscriberOptions frames;
  PublisherOptions matches;
  SessionManagerOptions sessions;   // analyzer.analysis is set from the index
  SearchOptions search;             // top_k etc.
  double match_rate_hz = 4.0;       // periodic MatchSets per session; 0 = off
  double min_window_seconds = 0.5;  // no match on less
  // Interval-close MatchSets of a session wait until it has received
  // phase x interval_spread_seconds of frames (its own frame clock: its
  // fps) after the closing frame (the phase
  // in [0, 1): the session's golden-ratio offset, as for periodic slots),
  // so that sessions whose intervals close in the same instant (lock-step
  // sources started together: intervals end at interval_max_seconds) do
  // not all search in that instant. 0: on the closing frame. The default,
  // 25 ms (3 frames at 120 Hz), keeps the busiest lock-step tick to about a
  // third of the sessions (docs/results-archive.md, "Where the lock-step tail
  // goes");
  // the replay of `eval --protocol performance --perform-inprocess` models it.
  double interval_spread_seconds = 0.025;
  LiveWindowOptions
      window;  // which window a MatchSet describes (live_matcher.h)
  // Recognition events on "event.<session>" from each session's MatchSets
  // (core/recognizer.h); events = false publishes none.
  bool events = true;
  RecognizerOptions recognition;
  // Match threads; 0 = DefaultWorkers(); -1 = none (the ingest thread
  // searches and publishes each MatchSet itself).
  int workers = 0;
  double stats_interval_seconds = 10.0;  // 0 = no periodic stats log
  ShardSpec shard;                       // sessions this service serves
  // Frames come from a router (stream/shard_router.h) as
  // "frame.<shard.index>.<session>": subscribe to that prefix only (frames
  // of other shards never arrive) and restore "frame.<session>".
  bool routed_frames = false;
  double drain_seconds = 1.0;  // Stop(): bound on the drain (0 = none)
  // The drain stops reading once the frame socket stayed empty this long.
  int drain_quiet_ms = 60;
  bool log = true;
  // An in-process subscriber (the WebSocket gateway, tools/cli/ws_gateway.h):
  // called with the topic and wire Envelope of every message the service
  // publishes (MatchSet, SessionStatus, Recognition), right after it went to
  // the match PUB (queued or not), on the thread that published it (a
  // worker, or ingest for SessionStatus); both views are valid during the
  // call only. It must be quick and thread-safe. Empty: none.
  std::function<void(std::string_view topic, std::string_view payload)>
      local_sink;

  bool IsValid(std::string* error) const;
};

// Fixed-bucket latency histogram: 10 us buckets up to 100 ms, then overflow.
class LatencyHistogram {
 public:
  void Add(int64_t us);
  int64_t Percentile(double p) const;  // microseconds, bucket upper edge
  int64_t max() const { return max_; }
  uint64_t count() const { return count_; }
  void Merge(const LatencyHistogram& other);
  static constexpr int kBuckets = 10001;
  // Count of samples <= upper_us (a bucket edge: a multiple of 10 us).
  uint64_t CountAtMost(int64_t upper_us) const;
  uint64_t sum_us() const { return sum_us_; }

 private:
  std::vector<uint64_t> buckets_ = std::vector<uint64_t>(kBuckets, 0);
  uint64_t count_ = 0;
  int64_t max_ = 0;
  uint64_t sum_us_ = 0;
};

struct ServiceStats {
  SessionCounters ingest;
  uint64_t sessions_active = 0;
  uint64_t match_requests = 0;
  uint64_t match_coalesced = 0;  // frames' requests folded into a later
                                 // window (one MatchSet for several)
  uint64_t matches_published = 0;
  uint64_t matches_dropped = 0;  // publisher refused (nodrop + HWM, errors)
  LatencyHistogram latency;      // frame arrival -> MatchSet sent, us
  LatencyHistogram search_time;  // Database::Search, us (all suffixes)
  uint64_t searches =
      0;  // Database::Search calls (anchored, suffixes: several per set)
  // Where a MatchSet's latency goes, per MatchSet published (us):
  // queue_wait: its newest frame's arrival -> a worker starts its task (the
  // other sessions' tasks before it); analysis: the task's frames fed to
  // the analyser; window: BuildWindow; publish: encode and send (events
  // included). latency ~ queue_wait + analysis + window + search + publish.
  LatencyHistogram queue_wait;
  LatencyHistogram analysis_time;
  LatencyHistogram window_time;
  LatencyHistogram publish_time;
  // A MatchSet's newest frame: its capture_time_us to its arrival. Only
  // meaningful when the source stamps capture times on this host's
  // monotonic clock (MonotonicMicros(): `bench stream` does).
  LatencyHistogram arrival_lag;
  uint64_t tasks = 0;             // session tasks run by the workers
  uint64_t frames_analyzed = 0;   // frames those tasks fed to analysers
  uint64_t task_analysis_us = 0;  // their analysis time, summed
  // Frames analysed by ingest itself (their session had no task queued or
  // running) and that analysis time, summed.
  uint64_t ingest_frames_analyzed = 0;
  uint64_t ingest_analysis_us = 0;
  uint64_t events_published = 0;    // Recognition messages sent
  uint64_t frames_other_shard = 0;  // dropped before decoding (sharding)
  uint64_t drained_messages = 0;    // ingested during Stop()'s drain
  uint64_t index_swaps = 0;         // SwapIndex() calls that took effect
  uint64_t index_motions = 0;       // the current index
  uint64_t index_frames = 0;        // feature frames of the current index
};

// One live session, as /sessions lists it (a copy made by the ingest
// thread at most 200 ms ago).
struct SessionInfo {
  std::string name;
  float fps = 0;
  int joints = 0;
  uint64_t last_seq = 0;
  int64_t source_frames = 0;  // frames fed to the analyser
  double idle_seconds = 0;    // since its newest frame
};

// Not copyable or movable: it owns the ingest and worker threads and both
// sockets (docs/design.md, Copying).
class Service {
 public:
  // The service shares ownership of the index (SwapIndex replaces it).
  Service(std::shared_ptr<const Database> db, const ServiceOptions& options);
  // db must outlive the service (not owned; SwapIndex may still replace it).
  Service(const Database* db, const ServiceOptions& options);
  ~Service();

  // Binds/connects both endpoints and starts the threads.
  Status Start();
  // Drains: stops ingest, lets workers finish queued jobs, closes sockets.
  void Stop();

  // Actual endpoints (ephemeral tcp ports resolved).
  std::string frames_endpoint() const { return subscriber_.endpoint(); }
  std::string matches_endpoint() const { return publisher_.endpoint(); }

  ServiceStats Snapshot() const;
  std::vector<SessionInfo> Sessions() const;
  void LogStats() const;

  // Replaces the index for every search that starts from now on. Fails
  // (keeping the current one) when `db` has no index or different analysis
  // options.
  Status SwapIndex(std::shared_ptr<const Database> db);
  std::shared_ptr<const Database> index() const;
  // True between a successful Start() (index loaded, sockets attached) and
  // Stop().
  bool ready() const { return ready_.load(); }
  // A frame from an in-process source (the WebSocket gateway): topic
  // "frame.<session>" and a wire Envelope, decoded, validated, counted,
  // analysed and queued exactly as one from the frame socket (shard ownership
  // included; never routed), on the caller's thread, serialised with the ingest
  // thread, with no socket or thread between. Like ingest it waits while
  // that session's inbox is full (kMaxPendingFrames). False when the
  // service is not running (before Start, or once Stop began). Any thread.
  bool Inject(std::string_view topic, std::string_view payload);
  // Worker threads (options.workers, DefaultWorkers() for 0; -1: none).
  int workers() const { return options_.workers; }

 private:
  struct Worker;  // a worker thread's reusable buffers
  void IngestLoop();
  // Returns true when it handed a session to the workers (a MatchSet is
  // due; a worker may need waking). local: from
  // Inject() (topic never routed). Under ingest_mu_.
  bool HandleMessage(std::string_view topic, std::string_view payload,
                     int64_t now_us, bool local = false);
  // The match PUB, then options_.local_sink.
  bool Publish(std::string_view topic, std::string_view payload);
  // The session's accepted frame: analysed here when no worker holds the
  // session (then, when a MatchSet is due, its window built and the session
  // queued with job_pending), else appended to its inbox. True when it
  // queued the session (a worker may need waking).
  bool Enqueue(const std::shared_ptr<Session>& s, int64_t now_us);
  // Wakes up to `n` workers for newly scheduled sessions.
  void Wake(int n);
  void Drain();
  void RefreshSnapshot(int64_t now_us);
  void CopyIngestStats();
  void WorkerLoop();
  // One task of session `s`: analyse `batch`, then match when due.
  void RunSession(Session* s, bool final_request, Worker* w);
  // Whether a MatchSet is due after the batch; fills s->job when it is.
  bool PrepareMatch(Session* s, int intervals_closed, bool final_request,
                    int64_t recv_us);
  void MatchAndPublish(Session* s, Worker* w);
  // set's window_first_seq / window_frames for s's window from `start`.
  void SetWindow(Session* s, int start, MatchSetData* set);
  // Feeds the MatchSet to the session's Recognizer and publishes the events
  // it causes on "event.<session>"; returns how many were sent.
  uint64_t PublishEvents(Session* s, const MatchSetData& set, float spread,
                         Worker* w);

  mutable Mutex db_mu_;
  std::shared_ptr<const Database> db_ GUARDED_BY(db_mu_);
  ServiceOptions options_;
  FrameSubscriber subscriber_;
  MatchPublisher publisher_;
  std::unique_ptr<SessionManager> sessions_;

  std::atomic<bool> stop_ingest_{false};
  // Serialises the ingest thread's use of sessions_ (and its own members)
  // with Inject()'s callers.
  Mutex ingest_mu_;
  bool injecting_ GUARDED_BY(ingest_mu_) = false;  // Inject() admitted
  std::thread ingest_;
  std::vector<std::thread> workers_;
  // options.workers = -1: the ingest thread's own buffers (it matches).
  std::unique_ptr<Worker> inline_worker_;

  // The run queue; also guards every Session's inbox, scheduled flag and
  // final_request.
  Mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::condition_variable space_cv_;  // an inbox fell below the bound
  std::deque<std::shared_ptr<Session>> queue_ GUARDED_BY(queue_mu_);
  bool stop_workers_ GUARDED_BY(queue_mu_) = false;

  mutable Mutex stats_mu_;
  ServiceStats stats_ GUARDED_BY(stats_mu_);
  std::vector<SessionInfo> session_infos_ GUARDED_BY(stats_mu_);
  uint64_t intervals_closed_ GUARDED_BY(stats_mu_) = 0;
  uint64_t other_shard_ = 0;  // ingest thread
  // Frames analysed on the ingest thread (their sessions were idle), their
  // analysis time and the intervals they closed (ingest thread).
  uint64_t ingest_frames_analyzed_ = 0;
  uint64_t ingest_analysis_us_ = 0;
  uint64_t ingest_intervals_closed_ = 0;
  std::string unrouted_topic_;                // ingest thread (routed_frames)
  std::atomic<uint64_t> sessions_phased_{0};  // periodic phases handed out
  std::atomic<bool> ready_{false};
  int64_t min_window_frames_ = 1;
  int64_t period_us_ = 0;
  bool started_ = false;
};

// Worker threads when ServiceOptions::workers is 0:
// DefaultWorkersFor(std::thread::hardware_concurrency()).
int DefaultWorkers();

// The default for `cores` cores: one per core less one for the ingest
// thread, but at least min(cores, 2) (so 1 on one core or an unknown count
// (0), 2 on two cores, 3 on four) and at most 64. Two on two cores: ingest
// analyses a frame in about a microsecond and waits for the next tick the
// rest of the time, while the MatchSets that fall due in one lock-step tick
// (up to 12 at 32 sessions) would otherwise queue behind one worker
// (docs/results.md "Two workers on two cores"; with the older design, where
// workers analysed every frame, one was faster: docs/results-archive.md
// "Lock step, client process").
int DefaultWorkersFor(int cores);

// Microseconds on a monotonic clock (steady_clock).
int64_t MonotonicMicros();

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_SERVICE_H_
