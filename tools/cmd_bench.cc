// tools/cmd_bench.cc: `kinematch bench WORKLOAD...`, named benchmark
// workloads in the manner of leveldb's db_bench: a setup header, then one
// result block per workload. Add a workload by writing a function with the
// Workload signature and a row in kWorkloads.
//
//   stream    frame -> match latency (p50/p99/max) and frames dropped of the
//             live service, in process over loopback TCP, at N sessions x HZ.
//   match     Table 1: two-level vs DDTW on intervals vs full DDTW on pairs
//             of 500/1000/2000 native-rate frames (bench_retrieval.cc).
//   build     Table 2: pre-compute and index time at four database sizes.
//   query     Table 2: retrieval time and recall@10 against exhaustive, for
//             KI+Gaussian, Gaussian-only and KI-only indexing.
//   features  Table 3: build and query for F15, F30, F39, all.
//   quality   P@1, P@5, mAP, recall@10 per feature set on the eval protocols.
//   load      index load time in process, and whole `kinematch query`
//             processes (loading included), optionally against a baseline
//             binary and index measured in the same run.
//
// --json OUT.jsonl appends one flat JSON object per result row.
#include <fcntl.h>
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
#include "tools/bench_retrieval.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/search_flags.h"

namespace kinematch::tools {

namespace {

using Workload = int (*)(BenchContext* ctx);

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(std::atoi(item.c_str()));
  }
  return out;
}

// --- stream -----------------------------------------------------------------

struct StreamResult {
  uint64_t frames_sent = 0;
  uint64_t frames_accepted = 0;
  uint64_t frames_dropped = 0;  // sent but never analysed
  uint64_t matches = 0;
  uint64_t wire_bytes = 0;  // topic + payload of every frame sent
  double cpu_seconds = 0;   // this process (services, proxies, the bench
                            // client itself) while frames were sent
  double send_seconds = 0;
  LatencyHistogram client;  // capture -> MatchSet received (client clock)
  ServiceStats service;
};

// shards > 1: that many services (--shard i/N) behind a frames proxy and a
// matches proxy (stream/proxy.h), as `kinematch proxy` + `serve --shard`
// run them, in this process.
// curve (one shard only): both service endpoints are CURVE servers admitting
// one client key, which the bench's publisher and subscriber use (fresh keys
// per run).
double ProcessCpuSeconds() {
  struct rusage u;
  ::getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec +
         (u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e6;
}

StreamResult RunStreamOnce(const Database* db, const std::vector<Motion>& clips,
                           int sessions, double hz, double seconds,
                           const ServiceOptions& base, int shards = 1,
                           const std::string& frames_to = "",
                           const std::string& matches_from = "",
                           bool curve = false) {
  StreamResult res;
  // External: services run elsewhere (tools/bench_shards.sh); this process
  // only sends frames and times MatchSets.
  const bool external = !frames_to.empty();
  if (external) shards = 0;
  ServiceOptions o = base;
  o.frames.endpoint = "tcp://127.0.0.1:*";
  o.matches.endpoint = "tcp://127.0.0.1:*";
  o.log = false;
  CurveOptions client;
  if (curve) {
    std::string server_pub, server_sec, client_pub, client_sec;
    if (Status st = GenerateCurveKeyPair(&server_pub, &server_sec);
        st.ok() && (st = GenerateCurveKeyPair(&client_pub, &client_sec)).ok()) {
      o.frames.curve.server_secret = server_sec;
      o.frames.curve.authorized = {client_pub};
      o.matches.curve = o.frames.curve;
      client.server_public = server_pub;
      client.client_secret = client_sec;
    } else {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return res;
    }
  }
  Proxy frames_proxy, matches_proxy;
  if (shards > 1) {
    ProxyOptions po;
    po.frontend = po.backend = "tcp://127.0.0.1:*";
    if (Status st = frames_proxy.Start(po); !st.ok()) return res;
    if (Status st = matches_proxy.Start(po); !st.ok()) return res;
    o.frames.endpoint = frames_proxy.backend_endpoint();
    o.frames.connect = true;
    o.matches.endpoint = matches_proxy.frontend_endpoint();
    o.matches.connect = true;
  }
  std::vector<std::unique_ptr<Service>> services;
  for (int i = 0; i < shards; ++i) {
    o.shard = {i, shards};
    services.push_back(std::make_unique<Service>(db, o));
    if (Status st = services.back()->Start(); !st.ok()) {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return res;
    }
  }
  MatchSubscriber sub;
  SubscriberOptions so;
  so.endpoint = external     ? matches_from
                : shards > 1 ? matches_proxy.backend_endpoint()
                             : services[0]->matches_endpoint();
  so.connect = true;
  so.topics = {"match."};
  so.poll_timeout_ms = 20;
  so.curve = client;
  (void)sub.Open(so);
  FramePublisher pub;
  PublisherOptions po;
  po.endpoint = external     ? frames_to
                : shards > 1 ? frames_proxy.frontend_endpoint()
                             : services[0]->frames_endpoint();
  po.connect = true;
  po.sndhwm = 100000;
  po.curve = client;
  (void)pub.Open(po);
  // Slow joiner (subscriptions travel two hops through the proxies).
  std::this_thread::sleep_for(
      std::chrono::milliseconds(shards != 1 ? 1500 : 500));

  std::atomic<bool> sending{true};
  std::thread receiver([&] {
    MatchSetData set;
    while (true) {
      std::string_view topic, payload;
      if (sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage) {
        const int64_t now = MonotonicMicros();
        if (DecodeMatchSet(payload.data(), payload.size(), &set).ok()) {
          res.client.Add(now - static_cast<int64_t>(set.capture_time_us));
          ++res.matches;
        }
      } else if (!sending.load()) {
        break;
      }
    }
  });

  // One sender thread paces every session at hz (sessions start staggered
  // across one period so they do not all arrive in one burst).
  WireEncoder enc;
  std::vector<std::string> names, topics;
  for (int s = 0; s < sessions; ++s) {
    names.push_back("bench" + std::to_string(s));
    topics.push_back(FrameTopic(names.back()));
  }
  std::vector<int> cursor(sessions, 0);
  const int64_t period_us = static_cast<int64_t>(1e6 / hz);
  const int64_t t0 = MonotonicMicros();
  const int64_t ticks = static_cast<int64_t>(seconds * hz);
  const double cpu0 = ProcessCpuSeconds();
  for (int64_t k = 0; k < ticks; ++k) {
    for (int s = 0; s < sessions; ++s) {
      const int64_t at = t0 + k * period_us + (period_us * s) / sessions;
      int64_t now = MonotonicMicros();
      if (at > now)
        std::this_thread::sleep_for(std::chrono::microseconds(at - now));
      const Motion& m = clips[s % clips.size()];
      FrameData d;
      d.session = names[s];
      d.seq = static_cast<uint64_t>(k + 1);
      d.fps = static_cast<float>(hz);
      d.skeleton = k % static_cast<int64_t>(hz) == 0 ? &m.skeleton : nullptr;
      d.positions = m.frame(cursor[s]);
      d.num_positions = static_cast<size_t>(m.num_joints()) * 3;
      cursor[s] = (cursor[s] + 1) % m.num_frames;
      d.capture_time_us = static_cast<uint64_t>(MonotonicMicros());
      const std::string_view bytes = enc.EncodeFrame(d);
      if (pub.Publish(topics[s], bytes)) {
        ++res.frames_sent;
        res.wire_bytes += topics[s].size() + bytes.size();
      }
    }
  }
  // External services: their CPU is not this process's; leave it 0.
  res.cpu_seconds = external ? 0 : ProcessCpuSeconds() - cpu0;
  res.send_seconds = (MonotonicMicros() - t0) / 1e6;
  // Let the last frames and matches through, then stop.
  auto received = [](const Service& s) {
    const ServiceStats st = s.Snapshot();
    return st.ingest.messages + st.frames_other_shard;
  };
  for (int i = 0; i < 100 && !services.empty(); ++i) {
    if (received(*services.back()) >= res.frames_sent) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  sending.store(false);
  receiver.join();
  for (auto& s : services) s->Stop();
  // The shards' stats, summed (histograms merged).
  for (auto& s : services) {
    const ServiceStats st = s->Snapshot();
    res.frames_accepted += st.ingest.frames_accepted;
    res.service.match_coalesced += st.match_coalesced;
    res.service.matches_published += st.matches_published;
    res.service.frames_other_shard += st.frames_other_shard;
    res.service.latency.Merge(st.latency);
    res.service.search_time.Merge(st.search_time);
  }
  res.frames_dropped =
      external
          ? 0
          : res.frames_sent - std::min(res.frames_sent, res.frames_accepted);
  pub.Close();
  sub.Close();
  return res;
}

int BenchStream(BenchContext* ctx) {
  Flags flags("kinematch bench stream --index INDEX [options]",
              "Live-service latency at N sessions x HZ.");
  std::string sessions_list = "1,8,32", root = DefaultDataRoot(), clips_csv;
  double hz = 120, seconds = 10, rate = 4, window = 4;
  int workers = 2;
  SearchFlags search(SearchOptions::Live());
  std::string shards_list = "1", frames_to, matches_from;
  flags.AddString("frames-to", &frames_to,
                  "send frames to this endpoint (services run elsewhere, e.g. "
                  "tools/bench_shards.sh; the service columns are then 0)");
  flags.AddString("matches-from", &matches_from,
                  "with --frames-to: receive MatchSets from this endpoint");
  flags.AddString("sessions", &sessions_list,
                  "session counts, comma-separated");
  flags.AddString("shards", &shards_list,
                  "shard counts, comma-separated: N > 1 runs N services "
                  "(--shard i/N) behind two XSUB/XPUB proxies; each session "
                  "count runs with each shard count");
  flags.AddDouble("hz", &hz, "frames per second per session");
  flags.AddDouble("seconds", &seconds, "run length per session count");
  flags.AddDouble("rate", &rate, "periodic MatchSets per session per second");
  flags.AddDouble("window", &window, "sliding window, seconds");
  flags.AddInt("workers", &workers, "match worker threads");
  search.Register(&flags);
  flags.AddString("root", &root, "data root (clips: HDM05 dev files, 120 Hz)");
  std::string curve = "off";
  flags.AddString("curve", &curve,
                  "CURVE on both endpoints: off, on, or both (each session "
                  "count without, then with CURVE, in one run)");
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  const std::vector<int> counts = ParseList(sessions_list);
  if (counts.empty()) return flags.UsageError("--sessions is empty");
  const std::vector<int> shard_counts = ParseList(shards_list);
  for (int n : shard_counts) {
    if (n < 1 || n > 64) return flags.UsageError("--shards must be in [1, 64]");
  }
  if (shard_counts.empty()) return flags.UsageError("--shards is empty");
  if (frames_to.empty() != matches_from.empty()) {
    return flags.UsageError("--frames-to and --matches-from go together");
  }
  std::vector<bool> curve_modes;
  if (curve == "off" || curve == "both") curve_modes.push_back(false);
  if (curve == "on" || curve == "both") curve_modes.push_back(true);
  if (curve_modes.empty()) {
    return flags.UsageError("--curve must be off, on or both");
  }
  if (curve != "off" &&
      (shard_counts != std::vector<int>{1} || !frames_to.empty())) {
    return flags.UsageError("--curve on/both runs one in-process shard");
  }

  // Clips: the HDM05 files of the dev split (120 Hz, one rig per actor).
  std::vector<InputFile> inputs;
  if (Status st = CollectInputs({root + "/splits/dev.csv"}, root, &inputs);
      !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  std::vector<Motion> clips;
  for (const InputFile& f : inputs) {
    if (f.path.find(".amc") == std::string::npos) continue;
    StatusOr<LoadedBody> b = LoadBody(f.path, 120);
    if (b.ok()) clips.push_back(std::move(b->motion));
  }
  if (clips.empty()) {
    std::fprintf(stderr, "error: no HDM05 clips under %s\n", root.c_str());
    return kExitBadInput;
  }
  ServiceOptions o;
  o.workers = workers;
  o.match_rate_hz = rate;
  if (std::string e = search.ToOptions(&o.search); !e.empty()) {
    return flags.UsageError(e);
  }
  o.sessions.analyzer.window_seconds = window;
  std::printf(
      "stream: %zu clips, %.0f Hz, %.0f s per run, window %.1f s, "
      "rate %.1f Hz, %d workers, top %d, max_leaves %d, max_candidates %d\n",
      clips.size(), hz, seconds, window, rate, workers, o.search.top_k,
      o.search.max_leaves, o.search.max_candidates);
  std::printf("%6s %8s %5s %10s %9s %9s %9s %9s %9s %9s %10s %10s %8s %13s\n",
              "shards", "sessions", "curve", "frames", "dropped", "matches",
              "p50_ms", "p99_ms", "max_ms", "srch_p99", "svc_p99_ms",
              "coalesced", "B/frame", "cpu_ms/s/sess");
  for (int n : counts) {
    for (int shards : shard_counts) {
      for (bool c : curve_modes) {
        StreamResult r = RunStreamOnce(ctx->db.get(), clips, n, hz, seconds, o,
                                       shards, frames_to, matches_from, c);
        std::printf(
            "%6d %8d %5s %10llu %9llu %9llu %9.3f %9.3f %9.3f %9.3f %10.3f "
            "%10llu %8.0f %13.1f\n",
            shards, n, c ? "on" : "off",
            static_cast<unsigned long long>(r.frames_sent),
            static_cast<unsigned long long>(r.frames_dropped),
            static_cast<unsigned long long>(r.matches),
            r.client.Percentile(50) / 1e3, r.client.Percentile(99) / 1e3,
            r.client.max() / 1e3, r.service.search_time.Percentile(99) / 1e3,
            r.service.latency.Percentile(99) / 1e3,
            static_cast<unsigned long long>(r.service.match_coalesced),
            r.frames_sent > 0
                ? static_cast<double>(r.wire_bytes) / r.frames_sent
                : 0.0,
            r.send_seconds > 0 ? 1e3 * r.cpu_seconds / r.send_seconds / n
                               : 0.0);
        std::fflush(stdout);
      }
    }
  }
  return kExitOk;
}

// --- load -------------------------------------------------------------------

// Wall milliseconds of one child process `argv`, output discarded; < 0 if it
// could not run or failed.
// Wall time of one whole process (-1 if it failed); *minor_faults (if not
// null) gets its page faults (wait4's rusage).
double SpawnMillis(const std::vector<std::string>& argv,
                   long* minor_faults = nullptr) {
  std::vector<char*> cargv;
  for (const std::string& a : argv)
    cargv.push_back(const_cast<char*>(a.c_str()));
  cargv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  const double t0 = NowSeconds();
  pid_t pid;
  const int rc =
      posix_spawn(&pid, cargv[0], &fa, nullptr, cargv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return -1;
  int status = 0;
  struct rusage usage = {};
  if (wait4(pid, &status, 0, &usage) != pid) return -1;
  const double ms = (NowSeconds() - t0) * 1e3;
  if (minor_faults != nullptr) *minor_faults = usage.ru_minflt;
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? ms : -1;
}

std::string SelfExe() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  return n > 0 ? std::string(buf, n) : std::string("kinematch");
}

int BenchLoad(BenchContext* ctx) {
  Flags flags(
      "kinematch bench load --index INDEX [options]",
      "Index load time in process, and whole `kinematch query` processes.");
  std::string query, range, baseline, baseline_index, root = DefaultDataRoot();
  int repeat = 21;
  flags.AddString(
      "query", &query,
      "query file (default: the first HDM05 file of the dev split)");
  flags.AddString("range", &range,
                  "query frames A:B, passed to `query --range`");
  flags.AddString("root", &root, "data root (for the default query)");
  flags.AddInt("repeat", &repeat, "runs per measurement (median)");
  flags.AddString("baseline", &baseline,
                  "another kinematch binary to time the same way, interleaved");
  flags.AddString("baseline-index", &baseline_index,
                  "the index the baseline reads (default: --index)");
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  if (ctx->index_path.empty()) return flags.UsageError("--index is required");
  if (repeat < 1) return flags.UsageError("--repeat must be >= 1");
  if (query.empty()) {
    std::vector<InputFile> inputs;
    if (Status st = CollectInputs({root + "/splits/dev.csv"}, root, &inputs);
        !st.ok()) {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return kExitBadInput;
    }
    for (const InputFile& f : inputs) {
      if (f.path.find(".amc") != std::string::npos) {
        query = f.path;
        break;
      }
    }
    if (query.empty())
      return flags.UsageError("no HDM05 query in the dev split; give --query");
  }
  if (baseline_index.empty()) baseline_index = ctx->index_path;

  // In process: map (with the page faults), one checksum pass over every
  // byte, LoadIndex as `query` runs it (the bulk columns not read) and with
  // every checksum (`query --verify`), and serve's private copy.
  std::vector<double> map_ms, crc_ms, load_ms, verify_ms, copy_ms;
  size_t bytes = 0;
  int64_t frames = 0;
  auto timed_load = [&](auto load, std::vector<double>* ms) {
    const double t0 = NowSeconds();
    StatusOr<std::unique_ptr<Database>> db = load();
    if (!db.ok()) {
      std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
      return false;
    }
    ms->push_back((NowSeconds() - t0) * 1e3);
    frames = (*db)->total_frames();
    return true;
  };
  for (int r = 0; r < repeat; ++r) {
    double t0 = NowSeconds();
    StatusOr<std::shared_ptr<MappedFile>> f = MappedFile::Open(ctx->index_path);
    if (!f.ok()) {
      std::fprintf(stderr, "error: %s\n", f.status().ToString().c_str());
      return kExitBadInput;
    }
    map_ms.push_back((NowSeconds() - t0) * 1e3);
    bytes = (*f)->size();
    t0 = NowSeconds();
    volatile uint32_t sink = Crc32c((*f)->data(), (*f)->size());
    (void)sink;
    crc_ms.push_back((NowSeconds() - t0) * 1e3);
    f->reset();
    const std::string& path = ctx->index_path;
    if (!timed_load([&] { return LoadIndex(path); }, &load_ms) ||
        !timed_load(
            [&] { return LoadIndex(path, IndexLoadOptions::Verified()); },
            &verify_ms) ||
        !timed_load([&] { return LoadIndexCopy(path); }, &copy_ms)) {
      return kExitBadInput;
    }
  }
  std::printf(
      "load: %s (%.1f MB, %lld feature frames), CRC-32C %s, median of %d\n",
      ctx->index_path.c_str(), bytes / 1e6, static_cast<long long>(frames),
      Crc32cIsHardware() ? "SSE4.2" : "tables", repeat);
  std::printf(
      "  in process: map+populate %.2f ms, checksum pass %.2f ms, LoadIndex "
      "%.2f ms, --verify %.2f ms, LoadIndexCopy (serve) %.2f ms = %.2fx "
      "(%.0f ms/GB)\n",
      Median(map_ms), Median(crc_ms), Median(load_ms), Median(verify_ms),
      Median(copy_ms), Median(copy_ms) / Median(load_ms),
      Median(copy_ms) / (bytes / 1e9));

  // Whole processes, interleaved so that machine noise hits all alike:
  // `kinematch --help` is the floor (exec, dynamic linking, static
  // initialisers, exit) every command pays.
  const std::string self = SelfExe();
  auto query_argv = [&](const std::string& bin, const std::string& index,
                        bool verify) {
    std::vector<std::string> a = {bin, "query", "--index", index, query};
    if (!range.empty()) a.insert(a.end(), {"--range", range});
    if (verify) a.push_back("--verify");
    return a;
  };
  struct Row {
    std::vector<std::string> argv;
    std::vector<double> ms;
    std::vector<double> faults;
  };
  std::vector<Row> rows = {{{self, "--help"}, {}, {}},
                           {query_argv(self, ctx->index_path, false), {}, {}},
                           {query_argv(self, ctx->index_path, true), {}, {}}};
  if (!baseline.empty())
    rows.push_back({query_argv(baseline, baseline_index, false), {}, {}});
  for (int r = 0; r < repeat; ++r) {
    for (Row& row : rows) {
      long faults = 0;
      const double ms = SpawnMillis(row.argv, &faults);
      if (ms < 0) {
        std::fprintf(stderr, "error: a process failed (%s %s)\n",
                     row.argv[0].c_str(), row.argv[1].c_str());
        return kExitBadInput;
      }
      row.ms.push_back(ms);
      row.faults.push_back(static_cast<double>(faults));
    }
  }
  const double help = Median(rows[0].ms);
  std::printf(
      "  processes (query %s%s%s), median wall time, page faults, "
      "ratio to --help:\n",
      query.c_str(), range.empty() ? "" : " --range ", range.c_str());
  const char* names[] = {"kinematch --help", "kinematch query",
                         "kinematch query --verify", "baseline query"};
  for (size_t k = 0; k < rows.size(); ++k) {
    std::printf("    %-26s %7.1f ms %7.0f faults %5.2fx%s\n", names[k],
                Median(rows[k].ms), Median(rows[k].faults),
                Median(rows[k].ms) / help,
                k == 3 ? (" (" + baseline + ")").c_str() : "");
  }
  if (ctx->json) {
    std::fprintf(
        ctx->json,
        "{\"workload\":\"load\",\"index\":\"%s\",\"bytes\":%zu,\"map_ms\":%.3f,"
        "\"crc_ms\":%.3f,\"load_ms\":%.3f,\"verify_load_ms\":%.3f,"
        "\"help_process_ms\":%.3f,\"query_process_ms\":%.3f,"
        "\"verify_query_process_ms\":%.3f,\"query_to_help\":%.3f,"
        "\"help_faults\":%.0f,\"query_faults\":%.0f,"
        "\"baseline_process_ms\":%.3f}\n",
        ctx->index_path.c_str(), bytes, Median(map_ms), Median(crc_ms),
        Median(load_ms), Median(verify_ms), help, Median(rows[1].ms),
        Median(rows[2].ms), Median(rows[1].ms) / help, Median(rows[0].faults),
        Median(rows[1].faults), rows.size() > 3 ? Median(rows[3].ms) : 0.0);
  }
  return kExitOk;
}

// --- split ------------------------------------------------------------------

// A library split into K index shards (motions dealt round-robin, each part
// its own tree), every query searched on all K in parallel and the K top-k
// lists merged by distance, against the whole index; plus the round trip of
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
    StatusOr<LoadedBody> b = LoadBody(f.path, 120);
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
    std::sort(merged.begin(), merged.end(), [](const Hit& a, const Hit& b) {
      return a.distance < b.distance;
    });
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
  auto pct = [](std::vector<double> v, double p) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<size_t>(p / 100 * v.size()))];
  };
  std::printf(
      "split: %d motions into %d index shards (round-robin, trees built in "
      "%.1f s), %zu query windows of %.1f s x 3 passes, top %d, "
      "max_candidates %d per index\n",
      whole.num_motions(), parts, build_s, qs.size(), window, top,
      so.max_candidates);
  std::printf("  one index:       p50 %.3f ms  p99 %.3f ms\n",
              pct(whole_ms, 50), pct(whole_ms, 99));
  std::printf(
      "  %d shards, merged: p50 %.3f ms  p99 %.3f ms  (%.2fx / %.2fx), "
      "top-1 same %d/%zu, top-%d overlap %.2f\n",
      parts, pct(split_ms, 50), pct(split_ms, 99),
      pct(split_ms, 50) / pct(whole_ms, 50),
      pct(split_ms, 99) / pct(whole_ms, 99), top1_same, qs.size(), top,
      overlap / qs.size());
  std::printf(
      "  loopback hop (PUB/SUB there and back, window out, 400 B back): p50 "
      "%.3f ms  "
      "p99 %.3f ms\n",
      pct(hop_ms, 50), pct(hop_ms, 99));
  return kExitOk;
}

struct WorkloadRow {
  const char* name;
  const char* summary;
  Workload run;
  bool needs_index;
};

const WorkloadRow kWorkloads[] = {
    {"stream", "live frame->match latency and drops at 1/8/32 sessions",
     BenchStream, true},
    {"match", "Table 1: two-level vs DDTW-on-intervals vs full DDTW, pairs",
     BenchMatch, false},
    {"build", "Table 2: pre-compute + index time at 4 database sizes",
     BenchBuild, false},
    {"query", "Table 2: retrieval time, recall@10 (KI+GS, GS, KI) by size",
     BenchQuery, false},
    {"features", "Table 3: build and query for F15, F30, F39, all",
     BenchFeatures, false},
    {"quality", "P@1, P@5, mAP, recall@10 per feature set (eval protocols)",
     BenchQuality, false},
    {"split", "index shards queried in parallel, merged top-k, vs one index",
     BenchSplit, true},
    {"load", "index load in process; whole `kinematch query` processes",
     BenchLoad, false},
};

void PrintSetup(const BenchContext& ctx) {
  PrintMachine();
  if (ctx.db) {
    std::printf("index:     %s: %d motions, %lld feature frames, %d segments\n",
                ctx.index_path.c_str(), ctx.db->num_motions(),
                static_cast<long long>(ctx.db->total_frames()),
                ctx.db->total_segments());
    std::printf("features:  %s at %.0f Hz, tau %.3g\n",
                FeatureSetName(ctx.db->options().normalize.feature_set),
                ctx.db->options().normalize.fps, ctx.db->options().ki.tau);
  }
  std::printf("------------------------------------------------\n");
}

}  // namespace

int RunBench(const std::vector<std::string>& args) {
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    std::FILE* out = args.empty() ? stderr : stdout;
    std::fprintf(
        out,
        "usage: kinematch bench WORKLOAD[,WORKLOAD...] [--index INDEX] "
        "[--json OUT.jsonl] [workload options]\n(--index: stream and "
        "load)\n\nworkloads:\n");
    for (const WorkloadRow& w : kWorkloads) {
      std::fprintf(out, "  %-10s %s\n", w.name, w.summary);
    }
    std::fprintf(out,
                 "\n`kinematch bench WORKLOAD --help` lists its options.\n");
    return args.empty() ? kExitUsage : kExitOk;
  }
  BenchContext ctx;
  std::vector<std::string> names;
  {
    std::stringstream in(args[0]);
    std::string item;
    while (std::getline(in, item, ',')) names.push_back(item);
  }
  for (size_t i = 1; i < args.size(); ++i) {
    if (args[i] == "--index" && i + 1 < args.size()) {
      ctx.index_path = args[++i];
    } else if (args[i].rfind("--index=", 0) == 0) {
      ctx.index_path = args[i].substr(8);
    } else if (args[i] == "--json" && i + 1 < args.size()) {
      ctx.json_path = args[++i];
    } else if (args[i].rfind("--json=", 0) == 0) {
      ctx.json_path = args[i].substr(7);
    } else {
      ctx.args.push_back(args[i]);
    }
  }
  std::vector<Workload> runs;
  bool need_index = false;
  // build,query: query measures the builds too, so build is not run twice.
  const bool has_query =
      std::find(names.begin(), names.end(), "query") != names.end();
  for (const std::string& n : names) {
    if (n == "build" && has_query) continue;
    const WorkloadRow* row = nullptr;
    for (const WorkloadRow& w : kWorkloads) {
      if (n == w.name) row = &w;
    }
    if (row == nullptr) {
      std::fprintf(stderr, "error: unknown workload '%s'\n", n.c_str());
      return kExitUsage;
    }
    runs.push_back(row->run);
    need_index = need_index || row->needs_index;
  }
  const bool help =
      std::find(ctx.args.begin(), ctx.args.end(), "--help") != ctx.args.end();
  if (!help && !ctx.json_path.empty()) {
    ctx.json = std::fopen(ctx.json_path.c_str(), "a");
    if (ctx.json == nullptr) {
      std::fprintf(stderr, "error: cannot open %s\n", ctx.json_path.c_str());
      return kExitBadInput;
    }
  }
  if (!help && !need_index) {
    spdlog::set_level(spdlog::level::warn);
    PrintSetup(ctx);
  } else if (!help) {
    if (ctx.index_path.empty()) {
      std::fprintf(stderr, "error: --index is required\n");
      return kExitUsage;
    }
    StatusOr<std::unique_ptr<Database>> db = LoadIndex(ctx.index_path);
    if (!db.ok()) {
      std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
      return kExitBadInput;
    }
    ctx.db = std::move(db.value());
    spdlog::set_level(spdlog::level::warn);
    PrintSetup(ctx);
  }
  for (Workload w : runs) {
    if (int rc = w(&ctx); rc != kExitOk) {
      if (ctx.json) std::fclose(ctx.json);
      return rc;
    }
  }
  if (ctx.json) std::fclose(ctx.json);
  return kExitOk;
}

}  // namespace kinematch::tools
