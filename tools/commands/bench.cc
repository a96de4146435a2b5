// tools/commands/bench.cc: `kinematch bench WORKLOAD...`, named benchmark
// workloads in the manner of leveldb's db_bench: a setup header, then one
// result block per workload. Add a workload by writing a function with the
// Workload signature and a row in kWorkloads.
//
//   stream    frame -> match latency (p50/p99/max) and frames dropped of the
//             live service over loopback TCP, at N sessions x HZ, sessions
//             staggered or in lock step; in process, or a client process
//             against a `kinematch serve` process (optionally a baseline
//             binary's, interleaved).
//   match     Table 1: two-level vs DDTW on intervals vs full DDTW on pairs
//             of 500/1000/2000 native-rate frames (tools/bench/match.cc).
//   build     Table 2: pre-compute and index time at four database sizes.
//   query     Table 2: retrieval time and recall@10 against exhaustive, for
//             KI+Gaussian, Gaussian-only and KI-only indexing.
//   features  Table 3: build and query for F15, F30, F39, all.
//   quality   P@1, P@5, mAP, recall@10 per feature set on the eval protocols.
//   load      index load time in process, and whole `kinematch query`
//             processes (loading included), optionally against a baseline
//             binary and index measured in the same run.
//
#include "tools/bench/bench.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>

#include "adapters/index_file.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {

using Workload = int (*)(BenchContext* ctx);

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
    {"variants", "scale variants' distance to their source vs same-class takes",
     BenchVariants, false},
    {"quality", "P@1, P@5, mAP, recall@10 per feature set (eval protocols)",
     BenchQuality, false},
    {"split", "index shards queried in parallel, merged top-k, vs one index",
     BenchSplit, true},
    {"load", "index load in process; whole `kinematch query` processes",
     BenchLoad, false},
    {"bridge", "vendor datagram -> Frame latency vs a bare UDP->ZeroMQ relay",
     BenchBridge, false},
};

void PrintSetup(const BenchContext& ctx) {
  PrintMachine();
  if (ctx.db) {
    std::printf("index:     %s: %d motions, %lld feature frames, %d segments\n",
                ctx.index_path.c_str(), ctx.db->num_motions(),
                static_cast<long long>(ctx.db->total_frames()),
                ctx.db->total_segments());
    std::printf("features:  %s at %.0f Hz, tau %.3g\n",
                EnumName(ctx.db->options().normalize.feature_set),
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
    PrintSummaries(out, kWorkloads, 10);
    std::fprintf(out,
                 "\n`kinematch bench WORKLOAD --help` lists its options.\n");
    return args.empty() ? kExitUsage : kExitOk;
  }
  BenchContext ctx;
  const std::vector<std::string> names = SplitComma(args[0]);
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
    const WorkloadRow* row = FindByName(kWorkloads, n);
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
