// stream/service.h: the live matching service behind `kinematch serve`.
//
// Threads:
//   - ingest (one): FrameSubscriber -> SessionManager -> LiveAnalyzer, one
//     frame at a time; schedules match jobs; drops idle sessions; logs stats.
//     It never waits on matching or publishing.
//   - match workers (options.workers): take a session's prepared window, run
//     Database::Search (const, shared index), encode a MatchSet and publish.
// A session has at most one job in flight: a request that arrives while its
// job runs waits (coalesced) and is served on the session's next frame with
// the newer window, so matching work is bounded by the number of sessions
// and a slow search delays only that session's matches, never ingest.
//
// A MatchSet is requested when a kinetic interval closes (reason
// IntervalClosed) and otherwise at match_rate_hz per session (Periodic).
// Latency (frame -> match) is measured on the service clock from the
// arrival of the window's newest frame to the MatchSet's send.
//
// Thread safety: Start/Stop from one thread; Snapshot() from any.

#ifndef KINEMATCH_STREAM_SERVICE_H_
#define KINEMATCH_STREAM_SERVICE_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/database.h"
#include "core/status.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/session_manager.h"

namespace kinematch {

struct ServiceOptions {
  SubscriberOptions frames;
  PublisherOptions matches;
  SessionManagerOptions sessions;   // analyzer.analysis is set from the index
  SearchOptions search;             // top_k etc.
  double match_rate_hz = 4.0;       // periodic MatchSets per session; 0 = off
  double min_window_seconds = 0.5;  // no match on less
  int workers = 1;
  double stats_interval_seconds = 10.0;  // 0 = no periodic stats log
  bool log = true;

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

 private:
  static constexpr int kBuckets = 10001;
  std::vector<uint64_t> buckets_ = std::vector<uint64_t>(kBuckets, 0);
  uint64_t count_ = 0;
  int64_t max_ = 0;
};

struct ServiceStats {
  SessionCounters ingest;
  uint64_t sessions_active = 0;
  uint64_t match_requests = 0;
  uint64_t match_coalesced = 0;  // requests folded into a later window
  uint64_t matches_published = 0;
  uint64_t matches_dropped = 0;  // publisher refused (nodrop + HWM, errors)
  LatencyHistogram latency;      // frame arrival -> MatchSet sent, us
  LatencyHistogram search_time;  // Database::Search, us
};

class Service {
 public:
  // db must outlive the service; it is not copied and must have an index.
  Service(const Database* db, const ServiceOptions& options);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Binds/connects both endpoints and starts the threads.
  Status Start();
  // Drains: stops ingest, lets workers finish queued jobs, closes sockets.
  void Stop();

  // Actual endpoints (ephemeral tcp ports resolved).
  std::string frames_endpoint() const { return subscriber_.endpoint(); }
  std::string matches_endpoint() const { return publisher_.endpoint(); }

  ServiceStats Snapshot() const;
  void LogStats() const;

 private:
  void IngestLoop();
  void WorkerLoop();
  void MaybeRequest(const std::shared_ptr<Session>& s, bool interval_closed,
                    int64_t now_us);

  const Database* db_;
  ServiceOptions options_;
  FrameSubscriber subscriber_;
  MatchPublisher publisher_;
  std::unique_ptr<SessionManager> sessions_;

  std::atomic<bool> stop_ingest_{false};
  std::thread ingest_;
  std::vector<std::thread> workers_;

  std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::deque<std::shared_ptr<Session>> queue_;  // GUARDED_BY(queue_mu_)
  bool stop_workers_ = false;                   // GUARDED_BY(queue_mu_)

  mutable std::mutex stats_mu_;
  ServiceStats stats_;  // GUARDED_BY(stats_mu_)
  int64_t min_window_frames_ = 1;
  int64_t period_us_ = 0;
  bool started_ = false;
};

// Microseconds on a monotonic clock (steady_clock).
int64_t MonotonicMicros();

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_SERVICE_H_
