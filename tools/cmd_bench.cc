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
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <thread>

#include "adapters/crc32c.h"
#include "adapters/index_file.h"
#include "adapters/mapped_file.h"
#include "adapters/wire/wire_codec.h"
#include "stream/curve.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/service.h"
#include "tools/bench_retrieval.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"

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
  LatencyHistogram client;  // capture -> MatchSet received (client clock)
  ServiceStats service;
};

// curve: both service endpoints are CURVE servers admitting one client key,
// which the bench's publisher and subscriber use (fresh keys per run).
StreamResult RunStreamOnce(const Database* db, const std::vector<Motion>& clips,
                           int sessions, double hz, double seconds,
                           const ServiceOptions& base, bool curve) {
  StreamResult res;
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
  Service service(db, o);
  if (Status st = service.Start(); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return res;
  }
  MatchSubscriber sub;
  SubscriberOptions so;
  so.endpoint = service.matches_endpoint();
  so.connect = true;
  so.topics = {"match."};
  so.poll_timeout_ms = 20;
  so.curve = client;
  (void)sub.Open(so);
  FramePublisher pub;
  PublisherOptions po;
  po.endpoint = service.frames_endpoint();
  po.connect = true;
  po.sndhwm = 100000;
  po.curve = client;
  (void)pub.Open(po);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // slow joiner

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
      if (pub.Publish(topics[s], enc.EncodeFrame(d))) ++res.frames_sent;
    }
  }
  // Let the last frames and matches through, then stop.
  for (int i = 0; i < 100; ++i) {
    if (service.Snapshot().ingest.messages >= res.frames_sent) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  sending.store(false);
  receiver.join();
  service.Stop();
  res.service = service.Snapshot();
  res.frames_accepted = res.service.ingest.frames_accepted;
  res.frames_dropped =
      res.frames_sent - std::min(res.frames_sent, res.frames_accepted);
  pub.Close();
  sub.Close();
  return res;
}

int BenchStream(BenchContext* ctx) {
  Flags flags("kinematch bench stream --index INDEX [options]",
              "Live-service latency at N sessions x HZ.");
  std::string sessions_list = "1,8,32", root = DefaultDataRoot(), clips_csv;
  double hz = 120, seconds = 10, rate = 4, window = 4;
  int workers = 2, top = 5, max_leaves = 8, max_candidates = 16, refine_top = 3;
  flags.AddString("sessions", &sessions_list,
                  "session counts, comma-separated");
  flags.AddDouble("hz", &hz, "frames per second per session");
  flags.AddDouble("seconds", &seconds, "run length per session count");
  flags.AddDouble("rate", &rate, "periodic MatchSets per session per second");
  flags.AddDouble("window", &window, "sliding window, seconds");
  flags.AddInt("workers", &workers, "match worker threads");
  flags.AddInt("top", &top, "matches per MatchSet");
  flags.AddInt("max-leaves", &max_leaves, "tree leaves per query segment");
  flags.AddInt("max-candidates", &max_candidates,
               "candidate motions matched (0 = all)");
  flags.AddInt("refine-top", &refine_top, "candidates re-ranked by frame DTW");
  flags.AddString("root", &root, "data root (clips: HDM05 dev files, 120 Hz)");
  std::string curve = "off";
  flags.AddString("curve", &curve,
                  "CURVE on both endpoints: off, on, or both (each session "
                  "count without, then with CURVE, in one run)");
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  const std::vector<int> counts = ParseList(sessions_list);
  if (counts.empty()) return flags.UsageError("--sessions is empty");
  std::vector<bool> curve_modes;
  if (curve == "off" || curve == "both") curve_modes.push_back(false);
  if (curve == "on" || curve == "both") curve_modes.push_back(true);
  if (curve_modes.empty()) {
    return flags.UsageError("--curve must be off, on or both");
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
  o.search.top_k = top;
  o.search.max_leaves = max_leaves;
  o.search.max_candidates = max_candidates;
  o.search.refine_top = refine_top;
  o.sessions.analyzer.window_seconds = window;
  std::printf(
      "stream: %zu clips, %.0f Hz, %.0f s per run, window %.1f s, "
      "rate %.1f Hz, %d workers, top %d, max_leaves %d, max_candidates %d\n",
      clips.size(), hz, seconds, window, rate, workers, top, max_leaves,
      max_candidates);
  std::printf("%8s %5s %10s %9s %9s %9s %9s %9s %9s %10s %10s\n", "sessions",
              "curve", "frames", "dropped", "matches", "p50_ms", "p99_ms",
              "max_ms", "srch_p99", "svc_p99_ms", "coalesced");
  for (int n : counts) {
    for (bool c : curve_modes) {
      StreamResult r =
          RunStreamOnce(ctx->db.get(), clips, n, hz, seconds, o, c);
      std::printf(
          "%8d %5s %10llu %9llu %9llu %9.3f %9.3f %9.3f %9.3f %10.3f %10llu\n",
          n, c ? "on" : "off", static_cast<unsigned long long>(r.frames_sent),
          static_cast<unsigned long long>(r.frames_dropped),
          static_cast<unsigned long long>(r.matches),
          r.client.Percentile(50) / 1e3, r.client.Percentile(99) / 1e3,
          r.client.max() / 1e3, r.service.search_time.Percentile(99) / 1e3,
          r.service.latency.Percentile(99) / 1e3,
          static_cast<unsigned long long>(r.service.match_coalesced));
      std::fflush(stdout);
    }
  }
  return kExitOk;
}

// --- load -------------------------------------------------------------------

// Wall milliseconds of one child process `argv`, output discarded; < 0 if it
// could not run or failed.
double SpawnMillis(const std::vector<std::string>& argv) {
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
  if (waitpid(pid, &status, 0) != pid) return -1;
  const double ms = (NowSeconds() - t0) * 1e3;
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
  // byte, and the whole LoadIndex (map + checks + columns + tree).
  std::vector<double> map_ms, crc_ms, load_ms;
  size_t bytes = 0;
  int64_t frames = 0;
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
    t0 = NowSeconds();
    StatusOr<std::unique_ptr<Database>> db = LoadIndex(ctx->index_path);
    if (!db.ok()) {
      std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
      return kExitBadInput;
    }
    load_ms.push_back((NowSeconds() - t0) * 1e3);
    frames = (*db)->total_frames();
  }
  std::printf(
      "load: %s (%.1f MB, %lld feature frames), CRC-32C %s, median of %d\n",
      ctx->index_path.c_str(), bytes / 1e6, static_cast<long long>(frames),
      Crc32cIsHardware() ? "SSE4.2" : "tables", repeat);
  std::printf(
      "  in process: map+populate %.2f ms, checksum pass %.2f ms, LoadIndex "
      "%.2f ms\n",
      Median(map_ms), Median(crc_ms), Median(load_ms));

  // Whole processes, interleaved so that machine noise hits all alike.
  const std::string self = SelfExe();
  auto query_argv = [&](const std::string& bin, const std::string& index) {
    std::vector<std::string> a = {bin, "query", "--index", index, query};
    if (!range.empty()) a.insert(a.end(), {"--range", range});
    return a;
  };
  std::vector<double> help, q, base;
  for (int r = 0; r < repeat; ++r) {
    help.push_back(SpawnMillis({self, "--help"}));
    q.push_back(SpawnMillis(query_argv(self, ctx->index_path)));
    if (!baseline.empty())
      base.push_back(SpawnMillis(query_argv(baseline, baseline_index)));
  }
  for (const auto* v : {&q, &base}) {
    if (std::find_if(v->begin(), v->end(), [](double x) { return x < 0; }) !=
        v->end()) {
      std::fprintf(stderr, "error: a query process failed (%s)\n",
                   v == &q ? self.c_str() : baseline.c_str());
      return kExitBadInput;
    }
  }
  std::printf(
      "  processes:  `kinematch --help` %.1f ms, `kinematch query` %.1f ms "
      "(query %s%s%s)\n",
      Median(help), Median(q), query.c_str(), range.empty() ? "" : " --range ",
      range.c_str());
  if (!baseline.empty()) {
    std::printf(
        "  baseline:   `%s query --index %s` %.1f ms = %.1fx this build\n",
        baseline.c_str(), baseline_index.c_str(), Median(base),
        Median(base) / Median(q));
  }
  if (ctx->json) {
    std::fprintf(
        ctx->json,
        "{\"workload\":\"load\",\"index\":\"%s\",\"bytes\":%zu,\"map_ms\":%.3f,"
        "\"crc_ms\":%.3f,\"load_ms\":%.3f,\"help_process_ms\":%.3f,"
        "\"query_process_ms\":%.3f,\"baseline_process_ms\":%.3f}\n",
        ctx->index_path.c_str(), bytes, Median(map_ms), Median(crc_ms),
        Median(load_ms), Median(help), Median(q),
        base.empty() ? 0.0 : Median(base));
  }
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
