// stream/service.cc
#include "stream/service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <thread>
#include <unordered_map>

#include "adapters/wire/wire_codec.h"

namespace kinematch {

// A worker's buffers, reused task after task: once warm, a task allocates
// nothing but what the analyser and the search allocate themselves.
struct Service::Worker {
  Worker(const LiveWindowOptions& window, int min_window_frames)
      : matcher(window, min_window_frames) {}
  WireEncoder encoder;
  MatchSetData set;
  // The window choice and its searches, with their scratch: once warm, a
  // search allocates nothing (tests/core/allocation_test.cc); it resizes
  // itself after an index swap.
  LiveMatcher matcher;
  std::vector<Recognition> events;  // the recogniser's, per MatchSet
  // The motions per label of the index last searched (counted anew when a
  // swap changes it): the recogniser's agreement is out of them.
  std::weak_ptr<const Database> counted;
  std::unordered_map<std::string, int> label_counts;
  RecognitionData event;
  std::vector<Hit> hits;
  std::string topic;
  std::vector<PendingFrame> batch;  // swapped with a session's inbox
};

int DefaultWorkersFor(int cores) {
  // One core for the ingest thread, but never fewer than two workers where
  // there are two cores: ingest is idle most of a lock-step tick, and the
  // tick's MatchSets queue behind one worker.
  return std::clamp(cores - 1, std::clamp(cores, 1, 2), 64);
}

int DefaultWorkers() {
  return DefaultWorkersFor(
      static_cast<int>(std::thread::hardware_concurrency()));
}

int64_t MonotonicMicros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

bool ServiceOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (frames.endpoint.empty()) return fail("frames endpoint is empty");
  if (matches.endpoint.empty()) return fail("matches endpoint is empty");
  if (workers < -1 || workers > 64) {
    return fail(
        "workers must be in [-1, 64] (0: one per core, less ingest's; -1: "
        "none, ingest matches)");
  }
  if (!(interval_spread_seconds >= 0) || interval_spread_seconds > 10) {
    return fail("interval spread must be in [0, 10] s");
  }
  if (!(match_rate_hz >= 0) || !std::isfinite(match_rate_hz)) {
    return fail("match rate must be >= 0");
  }
  if (!(min_window_seconds >= 0)) return fail("min window must be >= 0");
  if (!(sessions.idle_timeout_seconds > 0)) {
    return fail("idle timeout must be > 0");
  }
  if (drain_quiet_ms < 0 || drain_quiet_ms > 60000) {
    return fail("drain quiet time must be in [0, 60000] ms");
  }
  if (!(drain_seconds >= 0) || drain_seconds > 60) {
    return fail("drain must be in [0, 60] s");
  }
  if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count) {
    return fail("shard must be I/N with 0 <= I < N");
  }
  if (!sessions.IsValid(error)) return false;
  if (!window.IsValid(error)) return false;
  if (!recognition.IsValid(error)) return false;
  if (!search.IsValid(error)) return false;
  return true;
}

void LatencyHistogram::Add(int64_t us) {
  if (us < 0) us = 0;
  const int64_t b = std::min<int64_t>(us / 10, kBuckets - 1);
  ++buckets_[static_cast<size_t>(b)];
  ++count_;
  max_ = std::max(max_, us);
  sum_us_ += static_cast<uint64_t>(us);
}

uint64_t LatencyHistogram::CountAtMost(int64_t upper_us) const {
  if (upper_us < 10) return 0;
  const int64_t last = std::min<int64_t>(upper_us / 10 - 1, kBuckets - 2);
  uint64_t n = 0;
  for (int64_t b = 0; b <= last; ++b) n += buckets_[static_cast<size_t>(b)];
  return n;
}

int64_t LatencyHistogram::Percentile(double p) const {
  if (count_ == 0) return 0;
  const uint64_t rank = static_cast<uint64_t>(std::ceil(p / 100.0 * count_));
  uint64_t seen = 0;
  for (int b = 0; b < kBuckets; ++b) {
    seen += buckets_[b];
    if (seen >= std::max<uint64_t>(rank, 1)) {
      return b == kBuckets - 1 ? max_ : std::min<int64_t>((b + 1) * 10, max_);
    }
  }
  return max_;
}

void LatencyHistogram::Merge(const LatencyHistogram& o) {
  for (int b = 0; b < kBuckets; ++b) buckets_[b] += o.buckets_[b];
  count_ += o.count_;
  max_ = std::max(max_, o.max_);
  sum_us_ += o.sum_us_;
}

namespace {

// Whether a live session analysed with `a` can be searched in an index
// built with `b` (everything but the tree's shape must agree).
bool SameAnalysis(const DatabaseOptions& a, const DatabaseOptions& b,
                  std::string* why) {
  auto differ = [&](const char* what) {
    *why = std::string(what) + " differs";
    return false;
  };
  if (a.normalize.feature_set != b.normalize.feature_set)
    return differ("feature set");
  if (a.normalize.fps != b.normalize.fps) return differ("feature rate");
  if (a.normalize.root_weight != b.normalize.root_weight)
    return differ("root weight");
  if (a.ki.tau != b.ki.tau || a.ki.min_frames != b.ki.min_frames ||
      a.ki.max_frames != b.ki.max_frames ||
      a.ki.refine_with_lm != b.ki.refine_with_lm ||
      a.ki.fit_arcs != b.ki.fit_arcs ||
      a.ki.knot_tolerance != b.ki.knot_tolerance ||
      a.interval_max_seconds != b.interval_max_seconds) {
    return differ("kinetic interval setting");
  }
  if (a.segmenter.range != b.segmenter.range ||
      a.segment_min_seconds != b.segment_min_seconds ||
      a.segmenter.sigma_floor != b.segmenter.sigma_floor) {
    return differ("segmentation setting");
  }
  if (a.index_unit != b.index_unit) return differ("index unit");
  return true;
}

}  // namespace

Service::Service(const Database* db, const ServiceOptions& options)
    : Service(std::shared_ptr<const Database>(db, [](const Database*) {}),
              options) {}

Service::Service(std::shared_ptr<const Database> db,
                 const ServiceOptions& options)
    : db_(std::move(db)), options_(options) {
  options_.sessions.analyzer.analysis = db_->options();
  options_.sessions.log = options_.log;
  options_.sessions.recognition = options_.recognition;
  if (options_.workers == 0) options_.workers = DefaultWorkers();
  sessions_ = std::make_unique<SessionManager>(options_.sessions);
  min_window_frames_ = std::max<int64_t>(
      1,
      std::lround(options_.min_window_seconds * db_->options().normalize.fps));
  period_us_ = options_.match_rate_hz > 0
                   ? static_cast<int64_t>(1e6 / options_.match_rate_hz)
                   : 0;
  stats_.index_motions = static_cast<uint64_t>(db_->num_motions());
  stats_.index_frames = static_cast<uint64_t>(db_->total_frames());
}

std::shared_ptr<const Database> Service::index() const {
  MutexLock lock(&db_mu_);
  return db_;
}

Status Service::SwapIndex(std::shared_ptr<const Database> db) {
  if (db == nullptr) return Status::InvalidArgument("no index");
  if (!db->has_index() && options_.search.method == SearchMethod::kTwoLevel) {
    return Status::InvalidArgument("the new database has no index");
  }
  std::string why;
  if (!SameAnalysis(index()->options(), db->options(), &why)) {
    return Status::InvalidArgument(
        "the new index's " + why +
        " from the running index's (live sessions were analysed with it); "
        "restart serve to change it");
  }
  const uint64_t motions = static_cast<uint64_t>(db->num_motions());
  const uint64_t frames = static_cast<uint64_t>(db->total_frames());
  {
    MutexLock lock(&db_mu_);
    db_ = std::move(db);  // the old one lives on in searches holding it
  }
  MutexLock lock(&stats_mu_);
  ++stats_.index_swaps;
  stats_.index_motions = motions;
  stats_.index_frames = frames;
  return Status::Ok();
}

Service::~Service() { Stop(); }

Status Service::Start() {
  std::string error;
  if (!options_.IsValid(&error)) return Status::InvalidArgument(error);
  const std::shared_ptr<const Database> db = index();
  if (!db->has_index() && options_.search.method == SearchMethod::kTwoLevel) {
    return Status::InvalidArgument("the database has no index");
  }
  SubscriberOptions frames = options_.frames;
  if (options_.routed_frames) {
    frames.topics = {RoutedFramePrefix(options_.shard.index)};
  }
  Status st = subscriber_.Open(frames);
  if (!st.ok()) return st;
  st = publisher_.Open(options_.matches);
  if (!st.ok()) return st;
  started_ = true;
  if (options_.workers < 0) {
    inline_worker_ = std::make_unique<Worker>(
        options_.window, static_cast<int>(min_window_frames_));
    inline_worker_->matcher.Prepare(*index());
  }
  for (int i = 0; i < options_.workers; ++i) {
    workers_.emplace_back([this] { WorkerLoop(); });
  }
  ingest_ = std::thread([this] { IngestLoop(); });
  {
    MutexLock lock(&ingest_mu_);
    injecting_ = true;
  }
  ready_.store(true);
  if (options_.log) {
    spdlog::info(
        "serving: frames on {}, matches on {}, {} motions, {} workers{}",
        subscriber_.endpoint(), publisher_.endpoint(), db->num_motions(),
        options_.workers,
        options_.shard.sharded() ? ", shard " + options_.shard.ToString() : "");
  }
  return Status::Ok();
}

void Service::Stop() {
  if (!started_) return;
  started_ = false;
  ready_.store(false);
  stop_ingest_.store(true);  // the ingest thread drains, then exits
  if (ingest_.joinable()) ingest_.join();
  {
    MutexLock lock(&queue_mu_);
    stop_workers_ = true;  // workers finish what is queued, then exit
  }
  queue_cv_.notify_all();
  for (std::thread& t : workers_) t.join();
  workers_.clear();
  subscriber_.Close();
  publisher_.Close();
  if (options_.log) {
    spdlog::info("stopped");
    LogStats();
  }
}

bool Service::Enqueue(const std::shared_ptr<Session>& s, int64_t now) {
  {
    MutexLock lock(&queue_mu_);
    if (s->scheduled) {
      // A worker owns its analysis: the frame waits in its inbox.
      // Bounded: a session whose worker lags holds at most
      // kMaxPendingFrames; beyond, ingest waits (the frame socket's queue
      // takes the excess, then its high-water mark, as when ingest itself
      // was the bottleneck).
      while (s->inbox.size() >= kMaxPendingFrames && !stop_workers_) {
        queue_cv_.notify_all();  // the session is queued; make sure it runs
        lock.WaitFor(&space_cv_, std::chrono::milliseconds(10));
      }
      PendingFrame& f = s->inbox.emplace_back();
      f.seq = s->last_seq;
      f.capture_time_us = s->last_capture_time_us;
      f.recv_us = now;
      std::copy(s->body.begin(), s->body.end(), f.body.begin());
      return false;
    }
  }
  // Not scheduled: no worker touches the session's analysis until this
  // thread schedules it (under queue_mu_), so the frame is analysed here,
  // with no hand-off; only a MatchSet that falls due goes to a worker.
  const int64_t start = MonotonicMicros();
  const int closed = s->Analyze(s->body.data(), s->last_seq);
  s->analyzed_seq = s->last_seq;
  s->analyzed_capture_time_us = s->last_capture_time_us;
  s->analyzed_recv_us = now;
  const int64_t analyzed = MonotonicMicros();
  ++ingest_frames_analyzed_;
  ingest_analysis_us_ += static_cast<uint64_t>(analyzed - start);
  ingest_intervals_closed_ += static_cast<uint64_t>(closed);
  if (!PrepareMatch(s.get(), closed, /*final_request=*/false, now)) {
    return false;
  }
  s->job.analysis_us = analyzed - start;
  s->job.window_us = MonotonicMicros() - analyzed;
  if (inline_worker_ != nullptr) {
    // No workers: this thread matches and publishes too.
    s->job.task_start_us = MonotonicMicros();
    MatchAndPublish(s.get(), inline_worker_.get());
    return false;
  }
  MutexLock lock(&queue_mu_);
  s->job_pending = true;
  s->scheduled = true;
  queue_.push_back(s);
  return true;
}

void Service::Wake(int n) {
  if (n <= 0) return;
  if (n >= options_.workers) {
    queue_cv_.notify_all();
  } else {
    for (int i = 0; i < n; ++i) queue_cv_.notify_one();
  }
}

bool Service::Publish(std::string_view topic, std::string_view payload) {
  const bool ok = publisher_.Publish(topic, payload);
  if (options_.local_sink) options_.local_sink(topic, payload);
  return ok;
}

bool Service::Inject(std::string_view topic, std::string_view payload) {
  bool wake = false;
  {
    MutexLock lock(&ingest_mu_);
    if (!injecting_) return false;
    wake = HandleMessage(topic, payload, MonotonicMicros(), /*local=*/true);
  }
  if (wake) Wake(1);
  return true;
}

bool Service::HandleMessage(std::string_view topic, std::string_view payload,
                            int64_t now, bool local) {
  if (options_.routed_frames && !local) {
    // "frame.<I>.<session>" -> "frame.<session>"; anything else (a
    // subscription of another prefix cannot bring it) is another shard's.
    if (!UnrouteFrameTopic(topic, options_.shard.index, &unrouted_topic_)) {
      ++other_shard_;
      return false;
    }
    topic = unrouted_topic_;
  }
  if (options_.shard.sharded()) {
    // Another shard's session: dropped before decoding.
    std::string_view name;
    if (ParseFrameTopic(topic, &name) && !options_.shard.Owns(name)) {
      ++other_shard_;
      return false;
    }
  }
  IngestResult res =
      sessions_->Accept(topic, payload.data(), payload.size(), now);
  if (res.session != nullptr) {
    // The manager's map holds the shared owner (the queue shares it).
    const auto& map = sessions_->sessions();
    auto it = map.find(res.session->name);
    if (it != map.end()) return Enqueue(it->second, now);
  }
  return false;
}

void Service::RefreshSnapshot(int64_t now) {
  std::vector<SessionInfo> infos;
  infos.reserve(sessions_->num_sessions());
  for (const auto& kv : sessions_->sessions()) {
    const Session& s = *kv.second;
    SessionInfo i;
    i.name = s.name;
    i.fps = s.fps;
    i.joints = s.skeleton.num_joints();
    i.last_seq = s.last_seq;
    i.source_frames = s.frames_admitted;  // the analyser may lag a little
    i.idle_seconds = static_cast<double>(now - s.last_seen_us) / 1e6;
    infos.push_back(std::move(i));
  }
  std::sort(infos.begin(), infos.end(),
            [](const SessionInfo& a, const SessionInfo& b) {
              return a.name < b.name;
            });
  MutexLock lock(&stats_mu_);
  session_infos_ = std::move(infos);
}

void Service::IngestLoop() {
  int64_t last_idle_check = MonotonicMicros();
  int64_t last_stats = last_idle_check;
  const int64_t stats_us =
      static_cast<int64_t>(options_.stats_interval_seconds * 1e6);
  // Session status events go out on "status.<session>" from this thread.
  WireEncoder status_encoder;
  std::vector<SessionStatusData> statuses;
  auto publish_status = [&] {
    sessions_->TakeStatus(&statuses);
    for (const SessionStatusData& d : statuses) {
      Publish(StatusTopic(d.session), status_encoder.EncodeSessionStatus(d));
    }
  };
  // A burst (frames of one instant arrive back to back): received without
  // waiting, the workers woken once per burst (or as soon as all of them
  // are needed) rather than once per frame; the housekeeping runs between
  // bursts (at least every kBurst messages).
  constexpr int kBurst = 64;
  int burst = 0, to_wake = 0;
  while (!stop_ingest_.load()) {
    std::string_view topic, payload;
    FrameSubscriber::Result r =
        subscriber_.Receive(&topic, &payload, /*wait=*/burst == 0);
    const int64_t now = MonotonicMicros();
    if (r == FrameSubscriber::Result::kClosed) break;
    const bool quiet = r == FrameSubscriber::Result::kTimeout;
    if (r == FrameSubscriber::Result::kMalformed) {
      MutexLock lock(&ingest_mu_);
      sessions_->CountMalformed();
    } else if (r == FrameSubscriber::Result::kMessage) {
      MutexLock lock(&ingest_mu_);
      to_wake += HandleMessage(topic, payload, now) ? 1 : 0;
    }
    if (!quiet) ++burst;
    if (quiet || burst >= kBurst || to_wake >= options_.workers) {
      Wake(to_wake);
      to_wake = 0;
    }
    if (!quiet && burst < kBurst) continue;
    burst = 0;
    {
      MutexLock lock(&ingest_mu_);
      if (now - last_idle_check >= 200000) {
        last_idle_check = now;
        sessions_->DropIdle(now);
        RefreshSnapshot(now);
      }
      publish_status();
      CopyIngestStats();
    }
    if (stats_us > 0 && now - last_stats >= stats_us && options_.log) {
      last_stats = now;
      LogStats();
    }
  }
  Wake(to_wake);
  {
    MutexLock lock(&ingest_mu_);
    injecting_ = false;  // from here the ingest thread alone uses sessions_
  }
  Drain();
}

void Service::Drain() {
  if (!(options_.drain_seconds > 0)) return;
  const int64_t deadline =
      MonotonicMicros() + static_cast<int64_t>(options_.drain_seconds * 1e6);
  // 1. What the frame socket already holds: receive until it stays empty
  // for drain_quiet_ms (or the deadline).
  uint64_t drained = 0;
  int64_t last_message = MonotonicMicros();
  const int64_t quiet_us = int64_t{options_.drain_quiet_ms} * 1000;
  while (MonotonicMicros() < deadline) {
    std::string_view topic, payload;
    FrameSubscriber::Result r = subscriber_.Receive(&topic, &payload);
    const int64_t now = MonotonicMicros();
    if (r == FrameSubscriber::Result::kClosed) break;
    if (r == FrameSubscriber::Result::kTimeout) {
      if (now - last_message >= quiet_us) break;
      continue;
    }
    last_message = now;
    ++drained;
    if (r == FrameSubscriber::Result::kMalformed) {
      sessions_->CountMalformed();
    } else if (HandleMessage(topic, payload, now)) {
      Wake(1);
    }
  }
  // 2. A final MatchSet for every session whose newest frame has not been
  // matched yet: each gets one more task (after its pending frames), and
  // the drain waits for every task to finish, up to the deadline.
  if (inline_worker_ != nullptr) {
    // No workers (every frame was analysed here): this thread runs them.
    Worker* w = inline_worker_.get();
    w->batch.clear();
    for (const auto& kv : sessions_->sessions()) {
      if (MonotonicMicros() >= deadline) break;
      RunSession(kv.second.get(), /*final_request=*/true, w);
    }
    CopyIngestStats();
    MutexLock lock(&stats_mu_);
    stats_.drained_messages = drained;
    return;
  }
  {
    MutexLock lock(&queue_mu_);
    for (const auto& kv : sessions_->sessions()) {
      Session* s = kv.second.get();
      s->final_request = true;
      if (!s->scheduled) {
        s->scheduled = true;
        queue_.push_back(kv.second);
      }
    }
  }
  queue_cv_.notify_all();
  for (;;) {
    bool pending = false;
    {
      MutexLock lock(&queue_mu_);
      for (const auto& kv : sessions_->sessions()) {
        pending = pending || kv.second->scheduled;
      }
    }
    if (!pending || MonotonicMicros() >= deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  CopyIngestStats();
  MutexLock lock(&stats_mu_);
  stats_.drained_messages = drained;
}

void Service::CopyIngestStats() {
  MutexLock lock(&stats_mu_);
  stats_.ingest = sessions_->counters();
  // Intervals close where frames are analysed: on the workers.
  stats_.ingest.intervals_closed = intervals_closed_ + ingest_intervals_closed_;
  stats_.ingest_frames_analyzed = ingest_frames_analyzed_;
  stats_.ingest_analysis_us = ingest_analysis_us_;
  stats_.sessions_active = sessions_->num_sessions();
  stats_.frames_other_shard = other_shard_;
}

void Service::WorkerLoop() {
  Worker w(options_.window, static_cast<int>(min_window_frames_));
  // Before the first job: the scratch's first touch is not a MatchSet's.
  w.matcher.Prepare(*index());
  for (;;) {
    std::shared_ptr<Session> s;
    bool final_request = false, job_pending = false;
    {
      MutexLock lock(&queue_mu_);
      while (!stop_workers_ && queue_.empty()) lock.Wait(&queue_cv_);
      if (queue_.empty()) return;  // stop_workers_ and drained
      s = std::move(queue_.front());
      queue_.pop_front();
      w.batch.clear();
      w.batch.swap(s->inbox);  // both keep their capacity
      if (w.batch.size() >= kMaxPendingFrames) space_cv_.notify_all();
      final_request = s->final_request;
      s->final_request = false;
      job_pending = s->job_pending;
      s->job_pending = false;
    }
    if (job_pending) {
      // The MatchSet ingest prepared, on the analyser as ingest left it
      // (the frames in the batch are newer: analysed after it).
      s->job.task_start_us = MonotonicMicros();
      MatchAndPublish(s.get(), &w);
    }
    if (!w.batch.empty() || final_request) {
      RunSession(s.get(), final_request, &w);
    }
    bool again = false;
    {
      MutexLock lock(&queue_mu_);
      if (s->inbox.empty() && !s->final_request) {
        s->scheduled = false;
      } else {
        queue_.push_back(std::move(s));  // behind the sessions waiting
        again = true;
      }
    }
    if (again) queue_cv_.notify_one();
  }
}

void Service::RunSession(Session* s, bool final_request, Worker* w) {
  const int64_t start = MonotonicMicros();
  int closed = 0;
  for (const PendingFrame& f : w->batch) {
    closed += s->Analyze(f.body.data(), f.seq);
  }
  if (!w->batch.empty()) {
    const PendingFrame& newest = w->batch.back();
    s->analyzed_seq = newest.seq;
    s->analyzed_capture_time_us = newest.capture_time_us;
    s->analyzed_recv_us = newest.recv_us;
  }
  const int64_t analyzed = MonotonicMicros();
  {
    MutexLock lock(&stats_mu_);
    intervals_closed_ += static_cast<uint64_t>(closed);
    ++stats_.tasks;
    stats_.frames_analyzed += w->batch.size();
    stats_.task_analysis_us += static_cast<uint64_t>(analyzed - start);
  }
  if (PrepareMatch(s, closed, final_request, s->analyzed_recv_us)) {
    s->job.task_start_us = start;
    s->job.analysis_us = analyzed - start;
    s->job.window_us = MonotonicMicros() - analyzed;
    MatchAndPublish(s, w);
  }
}

bool Service::PrepareMatch(Session* s, int closed, bool final_request,
                           int64_t now) {
  if ((period_us_ > 0 || options_.interval_spread_seconds > 0) &&
      s->next_periodic_us < 0) {
    // This session's phase: golden-ratio offsets spread any number of
    // sessions evenly over the period.
    const uint64_t k = sessions_phased_.fetch_add(1);
    s->phase = std::fmod(static_cast<double>(k) * 0.6180339887, 1.0);
    s->next_periodic_us =
        period_us_ > 0 ? now + static_cast<int64_t>(s->phase * period_us_)
                       : std::numeric_limits<int64_t>::max();
  }
  // On the session's own frame clock, so that the frames a MatchSet
  // describes do not depend on arrival jitter (the replay of `eval
  // --protocol performance --perform-inprocess` does the same).
  const double frame = static_cast<double>(s->analyzer->source_frames());
  const double spread_frames =
      s->phase * options_.interval_spread_seconds * s->fps;
  if (closed > 0) {
    if (!s->want_interval) s->interval_due_frame = frame + spread_frames;
    s->want_interval = true;
  }
  // An interval close waits for its spread (0: none) unless the drain asks.
  const bool interval_due =
      s->want_interval && (frame >= s->interval_due_frame || final_request);
  const bool periodic_due = period_us_ > 0 && now >= s->next_periodic_us;
  const bool final_due = final_request && s->analyzed_seq != s->matched_seq;
  if (periodic_due) {
    // The next slot of this session's grid after now.
    s->next_periodic_us +=
        ((now - s->next_periodic_us) / period_us_ + 1) * period_us_;
  }
  if (!interval_due && !periodic_due && !final_due) return false;
  MatchJob& job = s->job;
  if (!s->analyzer->BuildWindow(&job.window,
                                static_cast<int>(min_window_frames_))) {
    // Too little yet: an interval close tries again on the next frame.
    if (final_request) {
      s->want_interval = false;  // nothing to match on
    } else if (interval_due) {
      s->interval_short = true;
    }
    return false;
  }
  if (s->interval_short && !final_request && !periodic_due) {
    // The window has just reached --min-window with a close pending from
    // before it did. Sessions that started in the same instant all get here
    // on the same frame (lock step: the first close comes at
    // interval_max_seconds, before the minimum window), so the close waits
    // for its spread again, counted from this frame.
    s->interval_short = false;
    s->interval_due_frame = frame + spread_frames;
    if (frame < s->interval_due_frame) return false;
  }
  s->interval_short = false;
  if (closed > 1) {
    MutexLock lock(&stats_mu_);
    stats_.match_coalesced += static_cast<uint64_t>(closed - 1);
  }
  job.seq = s->analyzed_seq;
  job.capture_time_us = s->analyzed_capture_time_us;
  // A live MatchSet's latency runs from its newest frame's arrival; the
  // drain's final one (no new frame) from the request.
  job.newest_recv_us =
      final_due && !periodic_due && !s->want_interval && closed == 0
          ? MonotonicMicros()
          : now;
  job.interval_closed = s->want_interval;
  s->want_interval = false;
  s->last_request_us = now;
  s->matched_seq = s->analyzed_seq;
  // The next periodic slot at least half a period after this MatchSet.
  if (period_us_ > 0 && s->next_periodic_us < now + period_us_ / 2) {
    s->next_periodic_us += period_us_;
  }
  return true;
}

void Service::SetWindow(Session* s, int start, MatchSetData* set) {
  const LiveAnalyzer& a = *s->analyzer;
  const int64_t first_src = a.SourceFrame(start);
  set->window_first_seq = s->SeqOf(first_src);
  set->window_frames = static_cast<uint32_t>(
      std::max<int64_t>(0, a.source_frames() - first_src));
}

void Service::MatchAndPublish(Session* s, Worker* w) {
  MatchJob& job = s->job;
  // The index current now; a swap meanwhile leaves this search on the old.
  const std::shared_ptr<const Database> db = index();
  const int64_t t0 = MonotonicMicros();
  const LiveMatcher::Matched m =
      w->matcher.Match(*s->analyzer, *db, options_.search, &s->window_state,
                       &job.window, &w->hits);
  MatchSetData& set = w->set;
  SetWindow(s, m.start, &set);
  const int64_t t1 = MonotonicMicros();
  set.session = s->name;
  set.seq = job.seq;
  set.capture_time_us = job.capture_time_us;
  set.reason = job.interval_closed ? wire::MatchReason::IntervalClosed
                                   : wire::MatchReason::Periodic;
  set.matches.resize(w->hits.size());
  for (size_t i = 0; i < w->hits.size(); ++i) {
    const Hit& h = w->hits[i];
    set.matches[i].motion = db->info(h.motion).name;
    set.matches[i].start_frame =
        static_cast<uint32_t>(std::max(0, h.start_frame));
    set.matches[i].end_frame = static_cast<uint32_t>(std::max(0, h.end_frame));
    set.matches[i].distance = h.distance;
    set.matches[i].confidence = h.confidence;
    set.matches[i].label = db->info(h.motion).label;
    set.matches[i].fps = static_cast<float>(db->info(h.motion).source_fps);
  }
  std::string_view bytes = w->encoder.EncodeMatchSet(set);
  w->topic.assign(kMatchTopicPrefix.data(), kMatchTopicPrefix.size());
  w->topic += set.session;
  const bool ok = Publish(w->topic, bytes);
  const int64_t t2 = MonotonicMicros();
  if (options_.events && w->counted.lock() != db) {
    w->label_counts = LabelCounts(*db);
    w->counted = db;
  }
  const uint64_t events =
      options_.events ? PublishEvents(s, set, m.spread, w) : 0;
  const int64_t t3 = MonotonicMicros();
  MutexLock lock(&stats_mu_);
  stats_.events_published += events;
  ++stats_.match_requests;
  if (ok) {
    ++stats_.matches_published;
    stats_.latency.Add(t2 - job.newest_recv_us);
    stats_.queue_wait.Add(job.task_start_us - job.newest_recv_us);
    stats_.analysis_time.Add(job.analysis_us);
    stats_.window_time.Add(job.window_us);
    stats_.publish_time.Add(t3 - t1);
    stats_.arrival_lag.Add(job.newest_recv_us -
                           static_cast<int64_t>(job.capture_time_us));
  } else {
    ++stats_.matches_dropped;
  }
  stats_.search_time.Add(t1 - t0);
  stats_.searches += m.searches;
}

uint64_t Service::PublishEvents(Session* s, const MatchSetData& set,
                                float spread, Worker* w) {
  w->events.clear();
  if (set.matches.empty()) {
    s->recognizer.Observe({}, {}, kConfidenceUnknown, spread, set.seq,
                          set.window_first_seq, &w->events);
  } else {
    const MatchData& top = set.matches[0];
    const auto count = w->label_counts.find(top.label);
    const Recognizer::Agreement agreement = Recognizer::AgreementOf(
        set.matches,
        [](const MatchData& m) -> const std::string& { return m.label; },
        count == w->label_counts.end() ? 0 : count->second);
    s->recognizer.Observe(top.label, top.motion, top.confidence, agreement,
                          spread, set.seq, set.window_first_seq, &w->events);
  }
  if (w->events.empty()) return 0;
  uint64_t sent = 0;
  RecognitionData& d = w->event;
  d.session = s->name;
  w->topic.assign(kEventTopicPrefix.data(), kEventTopicPrefix.size());
  w->topic += s->name;
  for (const Recognition& e : w->events) {
    d.label = e.label;
    d.motion = e.motion;
    d.confidence = e.confidence;
    d.first_seq = e.first_seq;
    d.last_seq = e.last_seq;
    d.state = e.started ? wire::RecognitionState::Started
                        : wire::RecognitionState::Ended;
    if (Publish(w->topic, w->encoder.EncodeRecognition(d))) ++sent;
  }
  return sent;
}

ServiceStats Service::Snapshot() const {
  MutexLock lock(&stats_mu_);
  return stats_;
}

std::vector<SessionInfo> Service::Sessions() const {
  MutexLock lock(&stats_mu_);
  return session_infos_;
}

void Service::LogStats() const {
  ServiceStats s = Snapshot();
  std::string drops;
  for (int r = 0; r < static_cast<int>(DropReason::kCount); ++r) {
    if (s.ingest.drops[r] == 0) continue;
    drops += fmt::format(" {}={}", DropReasonName(static_cast<DropReason>(r)),
                         s.ingest.drops[r]);
  }
  spdlog::info(
      "stats: messages={} accepted={} dropped={}{}{} seq_gap_frames={} "
      "sessions={} (created={} reset={} expired={}) intervals={} "
      "match_requests={} searches={} coalesced={} published={} "
      "publish_drops={} "
      "other_shard={} drained={} index_swaps={} "
      "latency_us p50={} p99={} max={} search_us p50={} p99={}",
      s.ingest.messages, s.ingest.frames_accepted, s.ingest.dropped_total(),
      drops.empty() ? "" : " [", drops.empty() ? "" : drops + " ]",
      s.ingest.seq_gap_frames, s.sessions_active, s.ingest.sessions_created,
      s.ingest.sessions_reset, s.ingest.sessions_expired,
      s.ingest.intervals_closed, s.match_requests, s.searches,
      s.match_coalesced, s.matches_published, s.matches_dropped,
      s.frames_other_shard, s.drained_messages, s.index_swaps,
      s.latency.Percentile(50), s.latency.Percentile(99), s.latency.max(),
      s.search_time.Percentile(50), s.search_time.Percentile(99));
}

}  // namespace kinematch
