// tools/bench/stream.cc: `kinematch bench stream`, frame -> match latency and
// drops of the live service over loopback.
// --json OUT.jsonl appends one flat JSON object per result row.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "adapters/crc32c.h"
#include "adapters/index_file.h"
#include "adapters/mapped_file.h"
#include "adapters/wire/wire_codec.h"
#include "core/escape.h"
#include "core/thread_annotations.h"
#include "stream/curve.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/proxy.h"
#include "stream/service.h"
#include "tools/bench/bench.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/processes.h"
#include "tools/cli/prometheus.h"
#include "tools/cli/search_flags.h"

// Last: <resolv.h>, which httplib.h includes, defines the macro _res, a
// parameter name in Eigen's headers.
// clang-format off
#include <httplib.h>
// clang-format on

namespace kinematch::tools {

namespace {

// --- stream -----------------------------------------------------------------

// The session name of the floor's probe frames (not measured).
constexpr std::string_view kFloorProbe = "bench-floor-probe";

// One `bench stream` run.
struct StreamSetup {
  int sessions = 1;
  double hz = 120;
  double seconds = 10;
  // Lock step: every session's frame i leaves at tick i, back to back, all
  // stamped with the tick's capture time (one capture system sending every
  // actor). Otherwise staggered: session s's frames leave s/N of a period
  // after the tick, each stamped as it is sent.
  bool lockstep = false;
  int shards = 1;  // in process: > 1 runs services behind two proxies
  // External: services run elsewhere (tools/scripts/bench_shards.sh); this
  // process only sends frames and times MatchSets.
  std::string frames_to, matches_from;
  bool curve = false;  // one in-process shard, CURVE on both endpoints
  // Client process: the service is a `kinematch serve` child process run
  // from serve_exe (this binary, or a baseline's) with serve_args; this
  // process is only the client.
  bool client_process = false;
  // The floor (client process only): a `kinematch proxy` child from
  // serve_exe hands every frame straight back; latency is capture -> the
  // frame received back.
  bool floor = false;
  std::string serve_exe, index_path;
  std::vector<std::string> serve_args;
  // --check-sessions: session s's seqs start at (s + 1) * kCheckSeqStride
  // + 1, so that every MatchSet and SessionStatus shows whose frames it
  // describes (SessionCheck); after the frames, up to check_wait_seconds
  // for each session's expiry status (its count of frames accepted).
  bool check_sessions = false;
  double check_wait_seconds = 15;
};

struct StreamResult {
  bool ok = false;
  uint64_t frames_sent = 0;
  uint64_t frames_accepted = 0;
  uint64_t frames_dropped = 0;  // sent but never analysed
  uint64_t matches = 0;
  uint64_t wire_bytes = 0;  // topic + payload of every frame sent
  double cpu_seconds = 0;   // this process and a serve child while frames
                            // were sent (0 for external services)
  double send_seconds = 0;
  LatencyHistogram client;  // capture -> MatchSet received (client clock)
  // The service's own figures (0 for the floor and external services):
  // in process from its stats, from a serve child through /metrics.
  uint64_t coalesced = 0;
  double service_p99_ms = 0;  // frame arrival -> MatchSet sent
  double search_p99_ms = 0;   // Database::Search
  // The service's latency by stage (service.h ServiceStats), when it
  // reports them: one line, or "".
  std::string stages;
  // Lock step: how many ticks carried n MatchSets (n -> ticks).
  std::map<int, int> burst_sizes;
  // --check-sessions only: frames each session published, and the check's
  // counts (SessionCheck::Report).
  std::vector<uint64_t> sent_per_session;
  bool checked = false;
  uint64_t check_matchsets = 0, check_statuses = 0, check_foreign = 0;
  uint64_t check_mixed = 0, check_lost = 0, check_resets = 0;
  int check_finals = 0;  // sessions whose final expiry status came
  std::vector<std::string> check_examples;  // the first few mix-ups
};

// --- the session-identity check (--check-sessions) --------------------------

// Session s ("bench<s>") sends seqs (s + 1) * kCheckSeqStride + 1, + 2, ...:
// disjoint ranges, none below kCheckSeqStride (where other clients' seqs,
// a replay's or a joiner's, live).
constexpr uint64_t kCheckSeqStride = 1000000000;

uint64_t CheckSeqBase(int session) {
  return static_cast<uint64_t>(session + 1) * kCheckSeqStride;
}

// The session index of "bench<digits>", or -1.
int BenchSessionIndex(std::string_view name, int sessions) {
  constexpr std::string_view kPrefix = "bench";
  if (name.size() <= kPrefix.size() || name.size() > kPrefix.size() + 6 ||
      name.substr(0, kPrefix.size()) != kPrefix) {
    return -1;
  }
  int s = 0;
  for (char c : name.substr(kPrefix.size())) {
    if (c < '0' || c > '9') return -1;
    s = s * 10 + (c - '0');
  }
  if (name.size() > kPrefix.size() + 1 && name[kPrefix.size()] == '0') {
    return -1;  // "bench01" is nobody's
  }
  return s < sessions ? s : -1;
}

// Checks that every MatchSet and SessionStatus the client receives
// describes the frames of the session it names: its topic names the same
// session as its payload; its seq, and a MatchSet's window (window_first_seq
// .. + window_frames - 1), lie inside that session's range of seqs; and no
// message naming another client's session carries a seq of this run's.
// Also keeps, per session, its expiry statuses (frames_accepted at the
// end): frames lost = sent - accepted.
// Thread safety: Observe* from one thread (the receiver); the rest from
// any thread (a mutex).
class SessionCheck {
 public:
  SessionCheck(int sessions, uint64_t ticks)
      : sessions_(sessions),
        ticks_(ticks),
        accepted_(sessions, 0),
        last_expired_seq_(sessions, 0) {}

  // A MatchSet received on `topic`; true when it is one of this run's
  // sessions' (its latency counts).
  bool ObserveMatchSet(std::string_view topic, const MatchSetData& set) {
    MutexLock lock(&mu_);
    const int s = Owner(topic, kMatchTopicPrefix, set.session, set.seq,
                        set.window_first_seq);
    if (s < 0) return false;
    ++matchsets_;
    const uint64_t last =
        set.window_first_seq + std::max<uint32_t>(set.window_frames, 1) - 1;
    if (!InRange(s, set.seq) || !InRange(s, set.window_first_seq) ||
        !InRange(s, last) || set.window_first_seq > set.seq) {
      Mixed("MatchSet of " + set.session + ": seq " + std::to_string(set.seq) +
            ", window " + std::to_string(set.window_first_seq) + " + " +
            std::to_string(set.window_frames) + " frames, outside its seqs " +
            Range(s));
    }
    return true;
  }

  void ObserveStatus(std::string_view topic, const SessionStatusData& st) {
    MutexLock lock(&mu_);
    const int s = Owner(topic, kStatusTopicPrefix, st.session, st.seq, 0);
    if (s < 0) return;
    ++statuses_;
    if (st.seq != 0 && !InRange(s, st.seq)) {
      Mixed("SessionStatus of " + st.session + ": seq " +
            std::to_string(st.seq) + " outside its seqs " + Range(s));
      return;
    }
    if (st.state == wire::SessionState::Reset) ++resets_;
    if (st.state == wire::SessionState::Expired) {
      // An expiry mid-run starts the count afresh: the sum of every
      // expiry's count is what the session accepted.
      accepted_[s] += st.frames_accepted;
      last_expired_seq_[s] = st.seq;
    }
  }

  // How many sessions have expired after their last frame (seq base + sent).
  int Finals(const std::vector<uint64_t>& sent) const {
    MutexLock lock(&mu_);
    int n = 0;
    for (int s = 0; s < sessions_; ++s) {
      if (sent[s] > 0 && last_expired_seq_[s] == CheckSeqBase(s) + sent[s]) {
        ++n;
      }
    }
    return n;
  }

  void Report(StreamResult* r) const {
    MutexLock lock(&mu_);
    r->checked = true;
    r->check_matchsets = matchsets_;
    r->check_statuses = statuses_;
    r->check_foreign = foreign_;
    r->check_mixed = mixed_;
    r->check_resets = resets_;
    r->check_examples = examples_;
    uint64_t accepted = 0;
    for (int s = 0; s < sessions_; ++s) {
      accepted += std::min(accepted_[s], r->sent_per_session[s]);
    }
    r->frames_accepted = accepted;
    r->check_lost = r->frames_sent - std::min(r->frames_sent, accepted);
  }

 private:
  // The run's session a message belongs to, or -1 (another client's: then
  // it must carry none of this run's seqs, else it is a mix-up).
  int Owner(std::string_view topic, std::string_view prefix,
            const std::string& session, uint64_t seq, uint64_t first_seq)
      REQUIRES(mu_) {
    const bool topic_ok = topic.size() >= prefix.size() &&
                          topic.substr(0, prefix.size()) == prefix &&
                          topic.substr(prefix.size()) == session;
    const int s = BenchSessionIndex(session, sessions_);
    if (!topic_ok) {
      Mixed("topic " + std::string(topic) + " carries a message of " + session);
    }
    if (s < 0) {
      ++foreign_;
      if (seq >= kCheckSeqStride || first_seq >= kCheckSeqStride) {
        Mixed("a message of " + session + " (not this run's) carries seq " +
              std::to_string(seq) + ", window from " +
              std::to_string(first_seq));
      }
    }
    return s;
  }
  bool InRange(int s, uint64_t seq) const {
    return seq > CheckSeqBase(s) && seq <= CheckSeqBase(s) + ticks_;
  }
  std::string Range(int s) const {
    return std::to_string(CheckSeqBase(s) + 1) + ".." +
           std::to_string(CheckSeqBase(s) + ticks_);
  }
  void Mixed(std::string what) REQUIRES(mu_) {
    ++mixed_;
    if (examples_.size() < 5) examples_.push_back(std::move(what));
  }

  const int sessions_;
  const uint64_t ticks_;
  mutable Mutex mu_;
  uint64_t matchsets_ GUARDED_BY(mu_) = 0;
  uint64_t statuses_ GUARDED_BY(mu_) = 0;
  uint64_t foreign_ GUARDED_BY(mu_) = 0;
  uint64_t mixed_ GUARDED_BY(mu_) = 0;
  uint64_t resets_ GUARDED_BY(mu_) = 0;
  std::vector<uint64_t> accepted_ GUARDED_BY(mu_);
  std::vector<uint64_t> last_expired_seq_ GUARDED_BY(mu_);
  std::vector<std::string> examples_ GUARDED_BY(mu_);
};

double ProcessCpuSeconds() {
  struct rusage u;
  ::getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec +
         (u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e6;
}

// CPU seconds of another process (utime + stime in /proc/PID/stat); 0 when
// unreadable.
double ChildCpuSeconds(pid_t pid) {
  std::FILE* f =
      std::fopen(("/proc/" + std::to_string(pid) + "/stat").c_str(), "r");
  if (f == nullptr) return 0;
  char buf[1024];
  const size_t n = std::fread(buf, 1, sizeof(buf) - 1, f);
  std::fclose(f);
  buf[n] = '\0';
  const char* p = std::strrchr(buf, ')');  // after "pid (comm)"
  if (p == nullptr) return 0;
  unsigned long long utime = 0, stime = 0;
  // Fields 3..15: state ppid pgrp session tty tpgid flags minflt cminflt
  // majflt cmajflt utime stime.
  if (std::sscanf(p + 2,
                  "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu",
                  &utime, &stime) != 2) {
    return 0;
  }
  return static_cast<double>(utime + stime) / ::sysconf(_SC_CLK_TCK);
}

// The services of a run inside this process: one, or `shards` behind a
// frames proxy and a matches proxy (stream/proxy.h), as `kinematch proxy`
// + `serve --shard` run them. With curve (one shard only) both service
// endpoints are CURVE servers admitting one client key (fresh keys per run),
// which *client gets.
class InProcessServices {
 public:
  bool Start(const Database* db, const ServiceOptions& base, int shards,
             bool curve, CurveOptions* client) {
    ServiceOptions o = base;
    o.frames.endpoint = "tcp://127.0.0.1:*";
    o.matches.endpoint = "tcp://127.0.0.1:*";
    o.log = false;
    if (curve) {
      std::string server_pub, server_sec, client_pub, client_sec;
      Status st = GenerateCurveKeyPair(&server_pub, &server_sec);
      if (st.ok()) st = GenerateCurveKeyPair(&client_pub, &client_sec);
      if (!st.ok()) return Fail(st);
      o.frames.curve.server_secret = server_sec;
      o.frames.curve.authorized = {client_pub};
      o.matches.curve = o.frames.curve;
      client->server_public = server_pub;
      client->client_secret = client_sec;
    }
    if (shards > 1) {
      ProxyOptions po;
      po.frontend = po.backend = "tcp://127.0.0.1:*";
      if (Status st = frames_proxy_.Start(po); !st.ok()) return Fail(st);
      if (Status st = matches_proxy_.Start(po); !st.ok()) return Fail(st);
      o.frames.endpoint = frames_proxy_.backend_endpoint();
      o.frames.connect = true;
      o.matches.endpoint = matches_proxy_.frontend_endpoint();
      o.matches.connect = true;
    }
    for (int i = 0; i < shards; ++i) {
      o.shard = {i, shards};
      services_.push_back(std::make_unique<Service>(db, o));
      if (Status st = services_.back()->Start(); !st.ok()) return Fail(st);
    }
    frames_ = shards > 1 ? frames_proxy_.frontend_endpoint()
                         : services_[0]->frames_endpoint();
    matches_ = shards > 1 ? matches_proxy_.backend_endpoint()
                          : services_[0]->matches_endpoint();
    return true;
  }
  const std::string& frames_endpoint() const { return frames_; }
  const std::string& matches_endpoint() const { return matches_; }

  // Waits (up to 2 s) until the last service has seen `sent` messages.
  void WaitReceived(uint64_t sent) const {
    for (int i = 0; i < 100 && !services_.empty(); ++i) {
      const ServiceStats st = services_.back()->Snapshot();
      if (st.ingest.messages + st.frames_other_shard >= sent) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  // Stops every service and sums their stats into *r (histograms merged).
  void StopInto(StreamResult* r) {
    for (auto& s : services_) s->Stop();
    LatencyHistogram latency, search;
    for (auto& s : services_) {
      const ServiceStats st = s->Snapshot();
      r->frames_accepted += st.ingest.frames_accepted;
      r->coalesced += st.match_coalesced;
      latency.Merge(st.latency);
      search.Merge(st.search_time);
    }
    r->service_p99_ms = latency.Percentile(99) / 1e3;
    r->search_p99_ms = search.Percentile(99) / 1e3;
    LatencyHistogram arrival, wait, analysis, window, publish;
    uint64_t tasks = 0, frames = 0, analysis_us = 0, ingest_frames = 0,
             ingest_us = 0;
    for (auto& s : services_) {
      const ServiceStats st = s->Snapshot();
      arrival.Merge(st.arrival_lag);
      wait.Merge(st.queue_wait);
      analysis.Merge(st.analysis_time);
      window.Merge(st.window_time);
      publish.Merge(st.publish_time);
      tasks += st.tasks;
      frames += st.frames_analyzed;
      analysis_us += st.task_analysis_us;
      ingest_frames += st.ingest_frames_analyzed;
      ingest_us += st.ingest_analysis_us;
    }
    auto ms = [](const LatencyHistogram& h, double p) {
      return h.Percentile(p) / 1e3;
    };
    r->stages = fmt::format(
        "stages p50/p99 ms: arrival {:.3f}/{:.3f} queue_wait {:.3f}/{:.3f} "
        "analysis {:.3f}/{:.3f} "
        "window {:.3f}/{:.3f} search {:.3f}/{:.3f} publish {:.3f}/{:.3f}; "
        "tasks {}, {:.2f} frames/task, analysis {:.1f} us/frame; "
        "ingest analysed {} frames, {:.1f} us/frame",
        ms(arrival, 50), ms(arrival, 99), ms(wait, 50), ms(wait, 99),
        ms(analysis, 50), ms(analysis, 99), ms(window, 50), ms(window, 99),
        ms(search, 50), ms(search, 99), ms(publish, 50), ms(publish, 99), tasks,
        tasks > 0 ? static_cast<double>(frames) / tasks : 0.0,
        frames > 0 ? static_cast<double>(analysis_us) / frames : 0.0,
        ingest_frames,
        ingest_frames > 0 ? static_cast<double>(ingest_us) / ingest_frames
                          : 0.0);
  }

 private:
  bool Fail(const Status& st) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return false;
  }
  Proxy frames_proxy_, matches_proxy_;
  std::vector<std::unique_ptr<Service>> services_;
  std::string frames_, matches_;
};

// serve's counters and histograms from its /metrics into *r, once it has
// received `sent` frames.
bool ReadMetricsInto(ServeProcess* serve, uint64_t sent, StreamResult* r) {
  std::map<std::string, double> m = serve->Metrics(sent);
  if (m.empty()) {
    std::fprintf(stderr, "error: serve's /metrics did not answer; log:\n%s\n",
                 serve->Log().c_str());
    return false;
  }
  r->frames_accepted =
      static_cast<uint64_t>(m["kinematch_frames_accepted_total"]);
  r->coalesced = static_cast<uint64_t>(m["kinematch_match_coalesced_total"]);
  r->service_p99_ms =
      1e3 * HistogramQuantile(m, "kinematch_latency_seconds", 0.99);
  r->search_p99_ms =
      1e3 * HistogramQuantile(m, "kinematch_search_seconds", 0.99);
  if (m.count("kinematch_queue_wait_seconds_count") > 0) {
    auto q = [&](const char* name, double p) {
      return 1e3 * HistogramQuantile(m, name, p);
    };
    const double frames = m["kinematch_frames_analyzed_total"];
    const double tasks = m["kinematch_tasks_total"];
    r->stages = fmt::format(
        "stages p50/p99 ms: arrival {:.3f}/{:.3f} queue_wait {:.3f}/{:.3f} "
        "analysis {:.3f}/{:.3f} "
        "window {:.3f}/{:.3f} search {:.3f}/{:.3f} publish {:.3f}/{:.3f}; "
        "tasks {:.0f}, {:.2f} frames/task, analysis {:.1f} us/frame; "
        "ingest analysed {:.0f} frames, {:.1f} us/frame",
        q("kinematch_arrival_lag_seconds", 0.5),
        q("kinematch_arrival_lag_seconds", 0.99),
        q("kinematch_queue_wait_seconds", 0.5),
        q("kinematch_queue_wait_seconds", 0.99),
        q("kinematch_analysis_seconds", 0.5),
        q("kinematch_analysis_seconds", 0.99),
        q("kinematch_window_seconds", 0.5), q("kinematch_window_seconds", 0.99),
        q("kinematch_search_seconds", 0.5), q("kinematch_search_seconds", 0.99),
        q("kinematch_publish_seconds", 0.5),
        q("kinematch_publish_seconds", 0.99), tasks,
        tasks > 0 ? frames / tasks : 0.0,
        frames > 0 ? 1e6 * m["kinematch_task_analysis_seconds_total"] / frames
                   : 0.0,
        m["kinematch_ingest_frames_analyzed_total"],
        m["kinematch_ingest_frames_analyzed_total"] > 0
            ? 1e6 * m["kinematch_ingest_analysis_seconds_total"] /
                  m["kinematch_ingest_frames_analyzed_total"]
            : 0.0);
  }
  return true;
}

// Starts the run's serve child: this binary's or a baseline's, with the
// run's window, rate and workers, then its own extra flags.
bool StartServe(const StreamSetup& setup, double window, double rate,
                int workers, ServeProcess* serve) {
  std::vector<std::string> extra = {"--window",      std::to_string(window),
                                    "--rate",        std::to_string(rate),
                                    "--stats-every", "0"};
  if (workers > 0) {
    extra.push_back("--workers");
    extra.push_back(std::to_string(workers));
  }
  extra.insert(extra.end(), setup.serve_args.begin(), setup.serve_args.end());
  if (Status st = serve->Start(setup.serve_exe, setup.index_path, extra);
      !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return false;
  }
  return true;
}

// The floor: a `kinematch proxy` child process that hands every frame the
// client publishes (to its XSUB frontend) straight back to the client (from
// its XPUB backend): the same client, sockets and hops as against serve,
// with no analysis and no search.
class ProxyProcess {
 public:
  bool Start(const std::string& exe) {
    const std::vector<int> ports = FreeLoopbackPorts(2);
    frames_ = LoopbackEndpoint(ports[0]);
    back_ = LoopbackEndpoint(ports[1]);
    if (!child_.Spawn({exe, "proxy", "--frontend", frames_, "--backend", back_,
                       "--stats-every", "0", "--log-level", "warn"})) {
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (child_.Exited()) {
      std::fprintf(stderr, "error: %s proxy did not start; its log:\n%s\n",
                   exe.c_str(), child_.Log().c_str());
      return false;
    }
    return true;
  }
  const std::string& frames_endpoint() const { return frames_; }
  const std::string& back_endpoint() const { return back_; }
  pid_t pid() const { return child_.pid(); }
  bool Stop() { return child_.Terminate(); }

 private:
  ChildProcess child_;
  std::string frames_, back_;
};

// Receives MatchSets (or, for the floor, the frames themselves) until
// stopped; latency = arrival - the echoed capture_time_us, both
// MonotonicMicros() (steady_clock: CLOCK_MONOTONIC, one clock for every
// process on this host).
class MatchReceiver {
 public:
  // With a check (not owned; may be null), every MatchSet and
  // SessionStatus goes through it, and only the run's own sessions'
  // MatchSets are timed and counted.
  MatchReceiver(MatchSubscriber* sub, bool frames,
                SessionCheck* check = nullptr)
      : sub_(sub), frames_(frames), check_(check) {
    thread_ = std::thread([this] { Run(); });
  }
  // Stops once the socket stays quiet for a poll (20 ms).
  void Finish(StreamResult* r) {
    done_.store(true);
    thread_.join();
    r->client = std::move(latency_);
    r->matches = matches_;
    std::map<int, int> sizes;  // MatchSets in one tick -> ticks
    for (const auto& kv : per_capture_) ++sizes[kv.second];
    r->burst_sizes = std::move(sizes);
  }

 private:
  void Run() {
    MatchSetData set;
    SessionStatusData status;
    FrameView frame;
    for (;;) {
      std::string_view topic, payload;
      if (sub_->Receive(&topic, &payload) ==
          MatchSubscriber::Result::kMessage) {
        const int64_t now = MonotonicMicros();
        uint64_t capture = 0;
        if (frames_) {
          if (!DecodeFrame(payload.data(), payload.size(), &frame).ok() ||
              frame.session == kFloorProbe) {
            continue;
          }
          capture = frame.capture_time_us;
        } else if (DecodeMatchSet(payload.data(), payload.size(), &set).ok()) {
          if (check_ != nullptr && !check_->ObserveMatchSet(topic, set)) {
            continue;
          }
          capture = set.capture_time_us;
        } else if (check_ != nullptr &&
                   DecodeSessionStatus(payload.data(), payload.size(), &status)
                       .ok()) {
          check_->ObserveStatus(topic, status);
          continue;
        } else {
          continue;
        }
        latency_.Add(now - static_cast<int64_t>(capture));
        if (!frames_) ++per_capture_[capture];
        ++matches_;
      } else if (done_.load()) {
        return;
      }
    }
  }
  MatchSubscriber* sub_;
  const bool frames_;
  SessionCheck* const check_;
  std::atomic<bool> done_{false};
  LatencyHistogram latency_;
  uint64_t matches_ = 0;
  // MatchSets per capture time (lock step: per tick), for the burst line.
  std::map<uint64_t, int> per_capture_;
  std::thread thread_;
};

// Sends probe frames through the floor's proxy until one comes back (the
// subscription has reached the publisher), up to 10 s.
bool WaitForFloorPath(FramePublisher* pub, MatchSubscriber* sub) {
  WireEncoder enc;
  const std::string topic = FrameTopic(kFloorProbe);
  FrameData d;
  d.session = kFloorProbe;
  d.fps = 120;
  for (int i = 0; i < 500; ++i) {
    d.seq = static_cast<uint64_t>(i + 1);
    pub->Publish(topic, enc.EncodeFrame(d));
    std::string_view t, payload;
    if (sub->Receive(&t, &payload) == MatchSubscriber::Result::kMessage) {
      return true;
    }
  }
  std::fprintf(stderr, "error: no frame came back through the floor proxy\n");
  return false;
}

// One sender thread paces every session at setup.hz (lock step or
// staggered, see StreamSetup). Session s plays clip s mod N, sessions on the
// same clip starting 997 frames apart; the skeleton rides along once a
// second.
void SendFrames(const StreamSetup& setup, const std::vector<Motion>& clips,
                FramePublisher* pub, StreamResult* res) {
  WireEncoder enc;
  const int n = setup.sessions;
  std::vector<std::string> names, topics;
  std::vector<int> cursor(n, 0);
  for (int s = 0; s < n; ++s) {
    names.push_back("bench" + std::to_string(s));
    topics.push_back(FrameTopic(names.back()));
    const Motion& m = clips[s % clips.size()];
    cursor[s] = static_cast<int>((s / clips.size()) * 997 % m.num_frames);
  }
  const int64_t period_us = static_cast<int64_t>(1e6 / setup.hz);
  const int64_t t0 = MonotonicMicros();
  const int64_t ticks = static_cast<int64_t>(setup.seconds * setup.hz);
  res->sent_per_session.assign(n, 0);
  auto wait_until = [](int64_t at) {
    const int64_t now = MonotonicMicros();
    if (at > now)
      std::this_thread::sleep_for(std::chrono::microseconds(at - now));
  };
  for (int64_t k = 0; k < ticks; ++k) {
    const int64_t tick = t0 + k * period_us;
    if (setup.lockstep) wait_until(tick);
    const uint64_t capture = static_cast<uint64_t>(MonotonicMicros());
    for (int s = 0; s < n; ++s) {
      if (!setup.lockstep) wait_until(tick + (period_us * s) / n);
      const Motion& m = clips[s % clips.size()];
      FrameData d;
      d.session = names[s];
      d.seq = static_cast<uint64_t>(k + 1) +
              (setup.check_sessions ? CheckSeqBase(s) : 0);
      d.fps = static_cast<float>(setup.hz);
      d.skeleton =
          k % static_cast<int64_t>(setup.hz) == 0 ? &m.skeleton : nullptr;
      d.positions = m.frame(cursor[s]);
      d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
      cursor[s] = (cursor[s] + 1) % m.num_frames;
      d.capture_time_us =
          setup.lockstep ? capture : static_cast<uint64_t>(MonotonicMicros());
      const std::string_view bytes = enc.EncodeFrame(d);
      if (pub->Publish(topics[s], bytes)) {
        ++res->frames_sent;
        ++res->sent_per_session[s];
        res->wire_bytes += topics[s].size() + bytes.size();
      }
    }
  }
  res->send_seconds = (MonotonicMicros() - t0) / 1e6;
}

// The endpoints a run's client talks to, and the services behind them.
struct StreamEnds {
  InProcessServices in_process;
  ServeProcess serve;
  ProxyProcess floor;
  CurveOptions client;
  std::string frames, matches;
};

bool StartServices(const Database* db, const StreamSetup& setup,
                   const ServiceOptions& base, StreamEnds* e) {
  e->frames = setup.frames_to;
  e->matches = setup.matches_from;
  if (setup.floor) {
    if (!e->floor.Start(setup.serve_exe)) return false;
    e->frames = e->floor.frames_endpoint();
    e->matches = e->floor.back_endpoint();
  } else if (setup.client_process) {
    if (!StartServe(setup, base.sessions.analyzer.window_seconds,
                    base.match_rate_hz, base.workers, &e->serve)) {
      return false;
    }
    e->frames = e->serve.frames_endpoint();
    e->matches = e->serve.matches_endpoint();
  } else if (setup.frames_to.empty()) {
    if (!e->in_process.Start(db, base, setup.shards, setup.curve, &e->client)) {
      return false;
    }
    e->frames = e->in_process.frames_endpoint();
    e->matches = e->in_process.matches_endpoint();
  }
  return true;
}

// CPU seconds of this process and of the run's child, if any.
double RunCpuSeconds(const StreamSetup& setup, const StreamEnds& e) {
  const pid_t child = setup.floor            ? e.floor.pid()
                      : setup.client_process ? e.serve.pid()
                                             : -1;
  return ProcessCpuSeconds() + (child > 0 ? ChildCpuSeconds(child) : 0);
}

// After the frames: the services' figures into *res, then stop them.
bool StopServices(const StreamSetup& setup, StreamEnds* e, StreamResult* res) {
  if (setup.floor) {
    res->frames_accepted = res->frames_sent;
    return e->floor.Stop();
  }
  if (setup.client_process) {
    const bool read = ReadMetricsInto(&e->serve, res->frames_sent, res);
    if (!e->serve.Stop()) {
      std::fprintf(stderr, "error: serve did not exit on SIGTERM; log:\n%s\n",
                   e->serve.Log().c_str());
      return false;
    }
    return read;
  }
  if (setup.frames_to.empty()) e->in_process.StopInto(res);
  return true;
}

StreamResult RunStreamOnce(const Database* db, const std::vector<Motion>& clips,
                           const StreamSetup& setup,
                           const ServiceOptions& base) {
  StreamResult res;
  const bool external = !setup.frames_to.empty();
  StreamEnds e;
  if (!StartServices(db, setup, base, &e)) return res;
  MatchSubscriber sub;
  SubscriberOptions so;
  so.endpoint = e.matches;
  so.connect = true;
  so.topics = {setup.floor ? std::string(kFrameTopicPrefix) : "match."};
  if (setup.check_sessions && !setup.floor) {
    so.topics.push_back(std::string(kStatusTopicPrefix));
  }
  so.poll_timeout_ms = 20;
  so.curve = e.client;
  FramePublisher pub;
  PublisherOptions po;
  po.endpoint = e.frames;
  po.connect = true;
  po.sndhwm = 100000;
  po.curve = e.client;
  if (!sub.Open(so).ok() || !pub.Open(po).ok()) return res;
  if (setup.floor) {
    if (!WaitForFloorPath(&pub, &sub)) return res;
  } else {
    // Slow joiner (subscriptions travel two hops through the proxies).
    const bool proxied = setup.shards != 1 || external;
    std::this_thread::sleep_for(
        std::chrono::milliseconds(proxied ? 1500 : 500));
  }

  std::unique_ptr<SessionCheck> check;
  if (setup.check_sessions && !setup.floor) {
    check = std::make_unique<SessionCheck>(
        setup.sessions, static_cast<uint64_t>(setup.seconds * setup.hz));
  }
  MatchReceiver receiver(&sub, setup.floor, check.get());
  const double cpu0 = RunCpuSeconds(setup, e);
  SendFrames(setup, clips, &pub, &res);
  if (check != nullptr) {
    // Each session's expiry status, after its last frame, carries its
    // count of frames accepted.
    const int64_t until = MonotonicMicros() +
                          static_cast<int64_t>(setup.check_wait_seconds * 1e6);
    while (check->Finals(res.sent_per_session) < setup.sessions &&
           MonotonicMicros() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  // External services: their CPU is not measured here; leave it 0.
  res.cpu_seconds = external ? 0 : RunCpuSeconds(setup, e) - cpu0;
  // Let the last frames and matches through, then stop.
  if (!setup.client_process) e.in_process.WaitReceived(res.frames_sent);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  receiver.Finish(&res);
  if (check != nullptr) res.check_finals = check->Finals(res.sent_per_session);
  res.ok = StopServices(setup, &e, &res);
  if (check != nullptr) check->Report(&res);  // frames_accepted, from statuses
  res.frames_dropped =
      external && check == nullptr
          ? 0
          : res.frames_sent - std::min(res.frames_sent, res.frames_accepted);
  pub.Close();
  sub.Close();
  return res;
}

// Clips: the HDM05 files of the dev split (120 Hz, one rig per actor).
bool LoadStreamClips(const std::string& root, std::vector<Motion>* clips) {
  std::vector<InputFile> inputs;
  if (Status st = CollectInputs({root + "/splits/dev.csv"}, root, &inputs);
      !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return false;
  }
  for (const InputFile& f : inputs) {
    if (f.path.find(".amc") == std::string::npos) continue;
    StatusOr<LoadedBody> b = LoadBody(f.path, kDefaultAmcFps);
    if (b.ok()) clips->push_back(std::move(b->motion));
  }
  if (clips->empty()) {
    std::fprintf(stderr, "error: no HDM05 clips under %s\n", root.c_str());
    return false;
  }
  return true;
}

// One server a `bench stream` row runs against.
struct StreamServer {
  std::string label;  // "self", "base", "in-proc"
  std::string exe;    // client-process only
  std::vector<std::string> args;
};

void PrintStreamHeader() {
  std::printf(
      "%-7s %-8s %6s %8s %5s %9s %8s %8s %8s %8s %8s %8s %9s %9s %7s %13s\n",
      "server", "mode", "shards", "sessions", "curve", "frames", "dropped",
      "matches", "p50_ms", "p99_ms", "max_ms", "srch_p99", "svc_p99_ms",
      "coalesced", "B/frame", "cpu_ms/s/sess");
}

void PrintStreamRow(const StreamServer& server, const StreamSetup& s,
                    const StreamResult& r, BenchContext* ctx) {
  const double cpu = r.send_seconds > 0
                         ? 1e3 * r.cpu_seconds / r.send_seconds / s.sessions
                         : 0.0;
  const double bytes = r.frames_sent > 0
                           ? static_cast<double>(r.wire_bytes) / r.frames_sent
                           : 0.0;
  const char* mode = s.lockstep ? "lockstep" : "stagger";
  const double p50 = r.client.Percentile(50) / 1e3;
  const double p99 = r.client.Percentile(99) / 1e3;
  const double max = r.client.max() / 1e3;
  std::printf(
      "%-7s %-8s %6d %8d %5s %9llu %8llu %8llu %8.3f %8.3f %8.3f %8.3f %9.3f "
      "%9llu %7.0f %13.1f%s\n",
      server.label.c_str(), mode, s.shards, s.sessions, s.curve ? "on" : "off",
      static_cast<unsigned long long>(r.frames_sent),
      static_cast<unsigned long long>(r.frames_dropped),
      static_cast<unsigned long long>(r.matches), p50, p99, max,
      r.search_p99_ms, r.service_p99_ms,
      static_cast<unsigned long long>(r.coalesced), bytes, cpu,
      r.ok ? "" : "  (failed)");
  if (!r.stages.empty()) std::printf("  %s\n", r.stages.c_str());
  if (s.lockstep && !r.burst_sizes.empty()) {
    std::string line;
    for (const auto& kv : r.burst_sizes) {
      line += fmt::format(" {}:{}", kv.first, kv.second);
    }
    std::printf("  MatchSets per tick (n:ticks):%s\n", line.c_str());
  }
  if (r.checked) {
    std::printf(
        "sessions check: %d sessions, %llu MatchSets and %llu statuses "
        "checked (%llu of other clients' sessions), %llu mixed up; frames "
        "%llu sent, %llu accepted, %llu lost; final status from %d of %d; "
        "%llu resets\n",
        s.sessions, static_cast<unsigned long long>(r.check_matchsets),
        static_cast<unsigned long long>(r.check_statuses),
        static_cast<unsigned long long>(r.check_foreign),
        static_cast<unsigned long long>(r.check_mixed),
        static_cast<unsigned long long>(r.frames_sent),
        static_cast<unsigned long long>(r.frames_accepted),
        static_cast<unsigned long long>(r.check_lost), r.check_finals,
        s.sessions, static_cast<unsigned long long>(r.check_resets));
    for (const std::string& e : r.check_examples) {
      std::printf("  mixed up: %s\n", EscapeText(e, 300).c_str());
    }
  }
  std::fflush(stdout);
  Json row;
  row["workload"] = "stream";
  row["server"] = server.label;
  row["mode"] = mode;
  row["client_process"] = s.client_process;
  row["shards"] = s.shards;
  row["sessions"] = s.sessions;
  row["hz"] = JsonFixed(s.hz, 0);
  row["frames"] = r.frames_sent;
  row["dropped"] = r.frames_dropped;
  row["matches"] = r.matches;
  row["p50_ms"] = JsonFixed(p50, 3);
  row["p99_ms"] = JsonFixed(p99, 3);
  row["max_ms"] = JsonFixed(max, 3);
  row["ok"] = r.ok;
  if (r.checked) {
    row["mixed"] = r.check_mixed;
    row["lost"] = r.check_lost;
    row["finals"] = r.check_finals;
  }
  WriteJsonLine(ctx, row);
}

// With --repeat, --baseline-exe or the floor: the median of each server's
// runs per session count, self's p99 over base's, and each server's p99
// less the floor's (the latency the service adds to the same client's
// sockets and hops).
void PrintStreamMedians(
    const std::vector<StreamServer>& servers, const std::vector<int>& counts,
    const std::vector<std::vector<std::vector<StreamResult>>>& runs) {
  std::printf("medians of %zu runs:\n", runs[0][0].size());
  std::printf("%-7s %8s %8s %8s %8s %8s %10s %10s\n", "server", "sessions",
              "p50_ms", "p99_ms", "max_ms", "dropped", "p99/base", "added_p99");
  for (size_t c = 0; c < counts.size(); ++c) {
    double base_p99 = 0, floor_p99 = -1;
    for (size_t v = 0; v < servers.size(); ++v) {
      std::vector<double> p50, p99, mx, dropped;
      for (const StreamResult& r : runs[c][v]) {
        p50.push_back(r.client.Percentile(50) / 1e3);
        p99.push_back(r.client.Percentile(99) / 1e3);
        mx.push_back(r.client.max() / 1e3);
        dropped.push_back(static_cast<double>(r.frames_dropped));
      }
      const double m99 = Median(p99);
      const std::string& label = servers[v].label;
      if (label == "base") base_p99 = m99;
      if (label == "floor") floor_p99 = m99;
      std::printf("%-7s %8d %8.3f %8.3f %8.3f %8.0f", label.c_str(), counts[c],
                  Median(p50), m99, Median(mx), Median(dropped));
      const bool service = label != "floor";
      if (service && label != "base" && base_p99 > 0) {
        std::printf(" %10.2f", m99 / base_p99);
      } else {
        std::printf(" %10s", "");
      }
      if (service && floor_p99 >= 0) std::printf(" %+10.3f", m99 - floor_p99);
      std::printf("\n");
    }
  }
}

// `bench stream`'s flags.
struct StreamFlags {
  std::string sessions_list = "1,8,32", root = DefaultDataRoot();
  // What every run shares (--hz, --seconds, --lockstep, --client-process,
  // --check-sessions, --check-wait, --frames-to, --matches-from), with
  // StreamSetup's defaults; BenchStream fills in the rest per run.
  StreamSetup setup;
  // The service's own defaults (stream/service.h).
  double rate = ServiceOptions().match_rate_hz;
  double window = ServiceOptions().sessions.analyzer.window_seconds;
  int workers = ServiceOptions().workers, repeat = 1;
  bool floor = true;
  std::string serve_exe, serve_args, baseline_exe, baseline_args;
  SearchFlags search{SearchOptions::Live()};
  std::string shards_list = "1", curve = "off";
  // Parsed by Check().
  std::vector<int> counts, shard_counts;
  std::vector<bool> curve_modes;

  void Register(Flags* flags);
  // "" when the flags make sense together, else the usage error.
  std::string Check();
};

void StreamFlags::Register(Flags* flags) {
  flags->AddBool("lockstep", &setup.lockstep,
                 "every session's frame i is sent at tick i, back to back, "
                 "stamped with one capture time (one capture system for all "
                 "actors); without it sessions are staggered over each "
                 "period, each frame stamped as sent");
  flags->AddBool("client-process", &setup.client_process,
                 "the service is a `kinematch serve` child process (this "
                 "binary, or --serve-exe); this process is only the client");
  flags->AddBool("floor", &floor,
                 "with --client-process: first a floor row, `kinematch proxy` "
                 "handing each frame straight back to this client (the same "
                 "sockets and hops, no analysis, no search); the medians "
                 "give each service's p99 less the floor's (--floor=false: "
                 "none)");
  flags->AddString("serve-exe", &serve_exe,
                   "with --client-process: the kinematch binary to serve "
                   "with (default: this one)");
  flags->AddString("serve-args", &serve_args,
                   "with --client-process: extra serve flags, "
                   "space-separated (e.g. search flags)");
  flags->AddString("baseline-exe", &baseline_exe,
                   "with --client-process: also run each configuration "
                   "against serve from this binary, interleaved (rows "
                   "'base'), and print medians and the ratio");
  flags->AddString("baseline-args", &baseline_args,
                   "extra serve flags for the baseline, space-separated");
  flags->AddInt("repeat", &repeat, "runs of each configuration (medians)");
  flags->AddString(
      "frames-to", &setup.frames_to,
      "send frames to this endpoint (services run elsewhere, "
      "e.g. tools/scripts/bench_shards.sh; the service columns are then "
      "0)");
  flags->AddString("matches-from", &setup.matches_from,
                   "with --frames-to: receive MatchSets from this endpoint");
  flags->AddString("sessions", &sessions_list,
                   "session counts, comma-separated");
  flags->AddString("shards", &shards_list,
                   "shard counts, comma-separated: N > 1 runs N services "
                   "(--shard i/N) behind two XSUB/XPUB proxies; each session "
                   "count runs with each shard count");
  flags->AddDouble("hz", &setup.hz, "frames per second per session");
  flags->AddDouble("seconds", &setup.seconds, "run length per session count");
  flags->AddDouble("rate", &rate, "periodic MatchSets per session per second");
  flags->AddDouble("window", &window, "sliding window, seconds");
  flags->AddInt("workers", &workers,
                "worker threads (0: the service's default, one per core less "
                "one for ingest)");
  flags->AddBool("check-sessions", &setup.check_sessions,
                 "check that no session's MatchSets or statuses are another's: "
                 "session s sends seqs from (s + 1) x 10^9 + 1, and every "
                 "MatchSet's seq and window and every status's seq must lie "
                 "in its session's range (a line 'sessions check: ... N mixed "
                 "up'); only the run's own MatchSets are timed; frames lost "
                 "come from each session's expiry status");
  flags->AddDouble("check-wait", &setup.check_wait_seconds,
                   "with --check-sessions: seconds to wait after the frames "
                   "for every session's expiry status (the service's "
                   "--idle-timeout and a little)");
  search.Register(flags);
  flags->AddString("root", &root, "data root (clips: HDM05 dev files, 120 Hz)");
  flags->AddString("curve", &curve,
                   "CURVE on both endpoints: off, on, or both (each session "
                   "count without, then with CURVE, in one run)");
}

std::string StreamFlags::Check() {
  counts = ParseList(sessions_list);
  if (counts.empty()) return "--sessions is empty";
  shard_counts = ParseList(shards_list);
  for (int n : shard_counts) {
    if (n < 1 || n > 64) return "--shards must be in [1, 64]";
  }
  if (shard_counts.empty()) return "--shards is empty";
  const bool one_shard = shard_counts == std::vector<int>{1};
  if (setup.frames_to.empty() != setup.matches_from.empty()) {
    return "--frames-to and --matches-from go together";
  }
  if (repeat < 1 || repeat > 100) return "--repeat must be in [1, 100]";
  if (!setup.client_process &&
      (!serve_exe.empty() || !baseline_exe.empty() || !serve_args.empty() ||
       !baseline_args.empty())) {
    return "--serve-exe, --serve-args, --baseline-exe and --baseline-args "
           "need --client-process";
  }
  if (setup.check_wait_seconds < 0 || setup.check_wait_seconds > 3600) {
    return "--check-wait must be in [0, 3600] seconds";
  }
  if (setup.client_process && (!one_shard || !setup.frames_to.empty())) {
    return "--client-process runs one serve, no --frames-to";
  }
  if (curve == "off" || curve == "both") curve_modes.push_back(false);
  if (curve == "on" || curve == "both") curve_modes.push_back(true);
  if (curve_modes.empty()) return "--curve must be off, on or both";
  if (curve != "off" &&
      (!one_shard || !setup.frames_to.empty() || setup.client_process)) {
    return "--curve on/both runs one in-process shard";
  }
  return "";
}

// The servers each configuration runs against: in process, or serve
// processes (the baseline's first, so each pair runs back to back).
std::vector<StreamServer> StreamServers(const StreamFlags& f) {
  std::vector<StreamServer> servers;
  if (!f.setup.client_process) return {{"in-proc", "", {}}};
  // The floor first: each session count's service rows read against it.
  if (f.floor) servers.push_back({"floor", SelfExe(), {}});
  if (!f.baseline_exe.empty()) {
    servers.push_back({"base", f.baseline_exe, SplitArgs(f.baseline_args)});
  }
  servers.push_back({"self", f.serve_exe.empty() ? SelfExe() : f.serve_exe,
                     SplitArgs(f.serve_args)});
  return servers;
}

}  // namespace

int BenchStream(BenchContext* ctx) {
  Flags flags("kinematch bench stream --index INDEX [options]",
              "Live-service latency at N sessions x HZ.");
  StreamFlags f;
  f.Register(&flags);
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  if (std::string e = f.Check(); !e.empty()) return flags.UsageError(e);
  std::vector<Motion> clips;
  if (!LoadStreamClips(f.root, &clips)) return kExitBadInput;
  ServiceOptions o;
  o.workers = f.workers;
  o.match_rate_hz = f.rate;
  if (std::string e = f.search.ToOptions(&o.search); !e.empty()) {
    return flags.UsageError(e);
  }
  o.sessions.analyzer.window_seconds = f.window;
  const std::vector<StreamServer> servers = StreamServers(f);
  std::printf(
      "stream: %zu clips, %.0f Hz, %.0f s per run, window %.1f s, rate %.1f "
      "Hz, %s workers, top %d, max_leaves %d, max_candidates %d, %s, %s\n",
      clips.size(), f.setup.hz, f.setup.seconds, f.window, f.rate,
      f.workers > 0 ? std::to_string(f.workers).c_str() : "default",
      o.search.top_k, o.search.max_leaves, o.search.max_candidates,
      f.setup.lockstep ? "lock step" : "staggered",
      f.setup.client_process
          ? "client process -> serve process (latency: client's "
            "CLOCK_MONOTONIC, arrival - capture_time_us)"
          : "in process");
  PrintStreamHeader();
  // runs[count][server][repeat], one shard without CURVE (the medians).
  std::vector<std::vector<std::vector<StreamResult>>> runs(
      f.counts.size(), std::vector<std::vector<StreamResult>>(servers.size()));
  StreamSetup s = f.setup;
  s.index_path = ctx->index_path;
  for (size_t c = 0; c < f.counts.size(); ++c) {
    s.sessions = f.counts[c];
    for (int shards : f.shard_counts) {
      s.shards = shards;
      for (bool cv : f.curve_modes) {
        s.curve = cv;
        for (int rep = 0; rep < f.repeat; ++rep) {
          for (size_t v = 0; v < servers.size(); ++v) {
            s.serve_exe = servers[v].exe;
            s.serve_args = servers[v].args;
            s.floor = servers[v].label == "floor";
            StreamResult r = RunStreamOnce(ctx->db.get(), clips, s, o);
            PrintStreamRow(servers[v], s, r, ctx);
            if (shards == 1 && !cv) runs[c][v].push_back(std::move(r));
          }
        }
      }
    }
  }
  if ((f.repeat > 1 || servers.size() > 1) && !runs[0][0].empty()) {
    PrintStreamMedians(servers, f.counts, runs);
  }
  return kExitOk;
}

// --- load -------------------------------------------------------------------

}  // namespace kinematch::tools
