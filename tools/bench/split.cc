// tools/bench/split.cc: `kinematch bench split`, index shards searched in
// parallel with their top-k merged, against one index.
// --json OUT.jsonl appends one flat JSON object per result row.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "adapters/crc32c.h"
#include "adapters/index_file.h"
#include "adapters/mapped_file.h"
#include "adapters/wire/wire_codec.h"
#include "stream/curve.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/proxy.h"
#include "stream/service.h"
#include "tools/bench/bench.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/search_flags.h"

namespace kinematch::tools {

namespace {

// The motions of `whole` dealt round-robin into `parts` databases, each
// with its own tree.
Status BuildShards(const Database& whole, int parts,
                   std::vector<std::unique_ptr<Database>>* part) {
  part->resize(parts);
  for (int p = 0; p < parts; ++p)
    (*part)[p] = std::make_unique<Database>(whole.options());
  for (int m = 0; m < whole.num_motions(); ++m)
    (*part)[m % parts]->Add(whole.info(m), whole.motion(m));
  for (auto& d : *part) {
    if (Status st = d->BuildIndex(); !st.ok()) return st;
  }
  return Status::Ok();
}

// Up to `queries` query windows of `window` seconds cut from the HDM05 dev
// clips (120 Hz) under root: windows every half window; a clip shorter than
// one (>= 1 s) whole.
Status QueryWindows(const std::string& root, const DatabaseOptions& options,
                    double window, int queries,
                    std::vector<AnalyzedMotion>* qs) {
  std::vector<InputFile> inputs;
  if (Status st = CollectInputs({root + "/splits/dev.csv"}, root, &inputs);
      !st.ok()) {
    return st;
  }
  const int wf = static_cast<int>(window * 120);
  for (const InputFile& f : inputs) {
    if (static_cast<int>(qs->size()) >= queries) break;
    if (f.path.find(".amc") == std::string::npos) continue;
    StatusOr<LoadedBody> b = LoadBody(f.path, kDefaultAmcFps);
    if (!b.ok()) continue;
    const int n = b->body.num_frames;
    if (n < wf && n >= 120) {
      qs->push_back(AnalyzeMotion(b->body, options));
      continue;
    }
    for (int a = 0; a + wf <= n && static_cast<int>(qs->size()) < queries;
         a += std::max(1, wf / 2)) {
      qs->push_back(AnalyzeMotion(CropBody(b->body, a, a + wf), options));
    }
  }
  return Status::Ok();
}

// Searches every shard in parallel and merges their top k: a persistent
// pool, part 0 on the calling thread, the others on theirs. The parts must
// outlive the pool. Search() from one thread at a time.
class ShardPool {
 public:
  ShardPool(const std::vector<std::unique_ptr<Database>>* part,
            const SearchOptions& so)
      : part_(*part),
        so_(so),
        parts_(static_cast<int>(part->size())),
        got_(parts_) {
    for (int p = 1; p < parts_; ++p) {
      pool_.emplace_back([this, p] { Serve(p); });
    }
  }
  ~ShardPool() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      quit_ = true;
    }
    cv_.notify_all();
    for (std::thread& t : pool_) t.join();
  }

  // The merged top k of q (ids of the whole: id * parts + part).
  std::vector<Hit> Search(const AnalyzedMotion& q) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      current_ = &q;
      done_ = 0;
      ++generation_;
    }
    cv_.notify_all();
    got_[0] = part_[0]->Search(q, so_, nullptr);
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return done_ == parts_ - 1; });
    std::vector<Hit> merged;
    for (int p = 0; p < parts_; ++p) {
      for (Hit h : got_[p]) {
        h.motion = h.motion * parts_ + p;  // the part's id -> the whole's
        merged.push_back(h);
      }
    }
    // By score, as each part ranked them (equal to the distance without
    // the hub correction).
    std::stable_sort(
        merged.begin(), merged.end(),
        [](const Hit& a, const Hit& b) { return a.score < b.score; });
    if (static_cast<int>(merged.size()) > so_.top_k) merged.resize(so_.top_k);
    return merged;
  }

 private:
  void Serve(int p) {
    int seen = 0;
    for (;;) {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return quit_ || generation_ != seen; });
      if (quit_) return;
      seen = generation_;
      const AnalyzedMotion* q = current_;
      lock.unlock();
      std::vector<Hit> h = part_[p]->Search(*q, so_, nullptr);
      lock.lock();
      got_[p] = std::move(h);
      ++done_;
      cv_.notify_all();
    }
  }

  const std::vector<std::unique_ptr<Database>>& part_;
  const SearchOptions so_;
  const int parts_;
  std::mutex mu_;
  std::condition_variable cv_;
  int generation_ = 0, done_ = 0;            // guarded by mu_
  bool quit_ = false;                        // guarded by mu_
  const AnalyzedMotion* current_ = nullptr;  // guarded by mu_
  std::vector<std::vector<Hit>> got_;        // got_[p]: part p's, until done_
  std::vector<std::thread> pool_;
};

// The loopback hop: a window's features out, a MatchSet-sized reply back,
// over the service's own PUB/SUB edges (an echo thread in between).
class LoopbackHop {
 public:
  ~LoopbackHop() {
    echo_stop_.store(true);
    if (echo_.joinable()) echo_.join();
  }
  bool Open() {
    PublisherOptions po;
    po.endpoint = "tcp://127.0.0.1:*";
    SubscriberOptions si;
    si.poll_timeout_ms = 1000;
    if (!out_.Open(po).ok() || !back_.Open(po).ok()) return false;
    si.endpoint = out_.endpoint();
    si.connect = true;
    if (!echo_in_.Open(si).ok()) return false;
    si.endpoint = back_.endpoint();
    if (!in_.Open(si).ok()) return false;
    echo_ = std::thread([this] {
      const std::string reply(400, 'r');
      while (!echo_stop_.load()) {
        std::string_view t, p;
        if (echo_in_.Receive(&t, &p) == MatchSubscriber::Result::kMessage)
          back_.Publish("r", reply);
      }
    });
    for (int i = 0; i < 100 && !Hop("probe"); ++i) {
    }  // slow joiner: until a probe comes back
    return true;
  }
  // Sends payload and waits for the reply; false when none came.
  bool Hop(const std::string& payload) {
    std::string_view t, p;
    out_.Publish("q", payload);
    return in_.Receive(&t, &p) == MatchSubscriber::Result::kMessage;
  }

 private:
  FramePublisher out_, back_;
  MatchSubscriber echo_in_, in_;
  std::atomic<bool> echo_stop_{false};
  std::thread echo_;
};

}  // namespace

// A library split into K index shards (motions dealt round-robin, each part
// its own tree), every query searched on all K in parallel and the K top-k
// lists merged by score, against the whole index; plus the round trip of
// one window over loopback TCP (the PUB/SUB edges), the hop a remote index
// shard would add.
int BenchSplit(BenchContext* ctx) {
  Flags flags("kinematch bench split --index INDEX [options]",
              "Index shards queried in parallel and merged top-k, vs one "
              "index.");
  std::string root = DefaultDataRoot();
  int parts = 2, queries = 60;
  SearchFlags search(SearchOptions::Live());  // max-candidates: per index
  double window = 4;
  flags.AddInt("parts", &parts, "index shards");
  flags.AddInt("queries", &queries, "query windows (HDM05 dev clips)");
  flags.AddDouble("window", &window, "query window, seconds");
  search.Register(&flags);
  flags.AddString("root", &root, "data root");
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  SearchOptions so;
  if (std::string e = search.ToOptions(&so); !e.empty()) {
    return flags.UsageError(e);
  }
  const int top = so.top_k;
  if (parts < 2 || parts > 16) return flags.UsageError("--parts in [2, 16]");
  if (queries < 1) return flags.UsageError("--queries must be >= 1");
  const Database& whole = *ctx->db;
  std::vector<std::unique_ptr<Database>> part;
  const double t0 = NowSeconds();
  std::vector<AnalyzedMotion> qs;
  Status st = BuildShards(whole, parts, &part);
  const double build_s = NowSeconds() - t0;
  if (st.ok()) st = QueryWindows(root, whole.options(), window, queries, &qs);
  if (!st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  if (qs.empty()) return flags.UsageError("no query windows under --root");

  ShardPool pool(&part, so);
  LoopbackHop hop;
  if (!hop.Open()) return kExitBadInput;
  std::vector<double> whole_ms, split_ms, hop_ms;
  int top1_same = 0;
  double overlap = 0;
  for (int r = 0; r < 3; ++r) {  // three passes, interleaved
    for (const AnalyzedMotion& q : qs) {
      double a = NowSeconds();
      std::vector<Hit> w = whole.Search(q, so, nullptr);
      whole_ms.push_back((NowSeconds() - a) * 1e3);
      a = NowSeconds();
      std::vector<Hit> sp = pool.Search(q);
      split_ms.push_back((NowSeconds() - a) * 1e3);
      const size_t bytes =
          (q.seq.features.size() + q.interval_samples.size()) * sizeof(float);
      const std::string payload(std::max<size_t>(bytes, 1), 'q');
      a = NowSeconds();
      if (hop.Hop(payload)) hop_ms.push_back((NowSeconds() - a) * 1e3);
      if (r == 0) {
        if (!w.empty() && !sp.empty() && w[0].motion == sp[0].motion)
          ++top1_same;
        std::set<int> ws;
        for (const Hit& h : w) ws.insert(h.motion);
        int common = 0;
        for (const Hit& h : sp) common += ws.count(h.motion);
        overlap += w.empty() ? 1.0 : static_cast<double>(common) / w.size();
      }
    }
  }
  std::printf(
      "split: %d motions into %d index shards (round-robin, trees built in "
      "%.1f s), %zu query windows of %.1f s x 3 passes, top %d, "
      "max_candidates %d per index\n",
      whole.num_motions(), parts, build_s, qs.size(), window, top,
      so.max_candidates);
  std::printf("  one index:       p50 %.3f ms  p99 %.3f ms\n",
              Percentile(whole_ms, 50), Percentile(whole_ms, 99));
  std::printf(
      "  %d shards, merged: p50 %.3f ms  p99 %.3f ms  (%.2fx / %.2fx), "
      "top-1 same %d/%zu, top-%d overlap %.2f\n",
      parts, Percentile(split_ms, 50), Percentile(split_ms, 99),
      Percentile(split_ms, 50) / Percentile(whole_ms, 50),
      Percentile(split_ms, 99) / Percentile(whole_ms, 99), top1_same, qs.size(),
      top, overlap / qs.size());
  std::printf(
      "  loopback hop (PUB/SUB there and back, window out, 400 B back): p50 "
      "%.3f ms  "
      "p99 %.3f ms\n",
      Percentile(hop_ms, 50), Percentile(hop_ms, 99));
  return kExitOk;
}

}  // namespace kinematch::tools
