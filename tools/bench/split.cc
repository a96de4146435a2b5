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

namespace {}  // namespace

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
  std::vector<std::unique_ptr<Database>> part(parts);
  const double t0 = NowSeconds();
  for (int p = 0; p < parts; ++p)
    part[p] = std::make_unique<Database>(whole.options());
  for (int m = 0; m < whole.num_motions(); ++m)
    part[m % parts]->Add(whole.info(m), whole.motion(m));
  for (auto& d : part) {
    if (Status st = d->BuildIndex(); !st.ok()) {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return kExitBadInput;
    }
  }
  const double build_s = NowSeconds() - t0;

  // Query windows cut from the HDM05 dev clips (120 Hz).
  std::vector<InputFile> inputs;
  if (Status st = CollectInputs({root + "/splits/dev.csv"}, root, &inputs);
      !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  std::vector<AnalyzedMotion> qs;
  const int wf = static_cast<int>(window * 120);
  for (const InputFile& f : inputs) {
    if (static_cast<int>(qs.size()) >= queries) break;
    if (f.path.find(".amc") == std::string::npos) continue;
    StatusOr<LoadedBody> b = LoadBody(f.path, kDefaultAmcFps);
    if (!b.ok()) continue;
    // Windows every half window; a clip shorter than one (>= 1 s) whole.
    const int n = b->body.num_frames;
    if (n < wf && n >= 120) {
      qs.push_back(AnalyzeMotion(b->body, whole.options()));
      continue;
    }
    for (int a = 0; a + wf <= n && static_cast<int>(qs.size()) < queries;
         a += std::max(1, wf / 2)) {
      qs.push_back(
          AnalyzeMotion(CropBody(b->body, a, a + wf), whole.options()));
    }
  }
  if (qs.empty()) return flags.UsageError("no query windows under --root");

  // A persistent pool: part 0 on the calling thread, the others on theirs.
  std::mutex mu;
  std::condition_variable cv;
  int generation = 0, done = 0;
  bool quit = false;
  const AnalyzedMotion* current = nullptr;
  std::vector<std::vector<Hit>> got(parts);
  std::vector<std::thread> pool;
  for (int p = 1; p < parts; ++p) {
    pool.emplace_back([&, p] {
      int seen = 0;
      for (;;) {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return quit || generation != seen; });
        if (quit) return;
        seen = generation;
        const AnalyzedMotion* q = current;
        lock.unlock();
        std::vector<Hit> h = part[p]->Search(*q, so, nullptr);
        lock.lock();
        got[p] = std::move(h);
        ++done;
        cv.notify_all();
      }
    });
  }
  auto split_search = [&](const AnalyzedMotion& q) {
    {
      std::lock_guard<std::mutex> lock(mu);
      current = &q;
      done = 0;
      ++generation;
    }
    cv.notify_all();
    got[0] = part[0]->Search(q, so, nullptr);
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return done == parts - 1; });
    std::vector<Hit> merged;
    for (int p = 0; p < parts; ++p) {
      for (Hit h : got[p]) {
        h.motion = h.motion * parts + p;  // the part's id -> the whole's
        merged.push_back(h);
      }
    }
    // By score, as each part ranked them (equal to the distance without
    // the hub correction).
    std::stable_sort(
        merged.begin(), merged.end(),
        [](const Hit& a, const Hit& b) { return a.score < b.score; });
    if (static_cast<int>(merged.size()) > top) merged.resize(top);
    return merged;
  };

  // Loopback hop: a window's features out, a MatchSet-sized reply back,
  // over the service's own PUB/SUB edges (an echo thread in between).
  FramePublisher out, back;
  MatchSubscriber echo_in, in;
  PublisherOptions po;
  po.endpoint = "tcp://127.0.0.1:*";
  SubscriberOptions si;
  si.poll_timeout_ms = 1000;
  if (!out.Open(po).ok() || !back.Open(po).ok()) return kExitBadInput;
  si.endpoint = out.endpoint();
  si.connect = true;
  if (!echo_in.Open(si).ok()) return kExitBadInput;
  si.endpoint = back.endpoint();
  if (!in.Open(si).ok()) return kExitBadInput;
  std::atomic<bool> echo_stop{false};
  std::thread echo([&] {
    const std::string reply(400, 'r');
    while (!echo_stop.load()) {
      std::string_view t, p;
      if (echo_in.Receive(&t, &p) == MatchSubscriber::Result::kMessage)
        back.Publish("r", reply);
    }
  });
  auto hop = [&](const std::string& payload) {
    std::string_view t, p;
    out.Publish("q", payload);
    return in.Receive(&t, &p) == MatchSubscriber::Result::kMessage;
  };
  for (int i = 0; i < 100 && !hop("probe"); ++i) {
  }  // slow joiner: until a probe comes back
  std::vector<double> whole_ms, split_ms, hop_ms;
  int top1_same = 0;
  double overlap = 0;
  for (int r = 0; r < 3; ++r) {  // three passes, interleaved
    for (const AnalyzedMotion& q : qs) {
      double a = NowSeconds();
      std::vector<Hit> w = whole.Search(q, so, nullptr);
      whole_ms.push_back((NowSeconds() - a) * 1e3);
      a = NowSeconds();
      std::vector<Hit> sp = split_search(q);
      split_ms.push_back((NowSeconds() - a) * 1e3);
      const size_t bytes =
          (q.seq.features.size() + q.interval_samples.size()) * sizeof(float);
      const std::string payload(std::max<size_t>(bytes, 1), 'q');
      a = NowSeconds();
      if (hop(payload)) hop_ms.push_back((NowSeconds() - a) * 1e3);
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
  echo_stop.store(true);
  echo.join();
  {
    std::lock_guard<std::mutex> lock(mu);
    quit = true;
  }
  cv.notify_all();
  for (std::thread& t : pool) t.join();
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
