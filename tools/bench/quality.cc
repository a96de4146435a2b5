// tools/bench/quality.cc: `kinematch bench quality`: `kinematch eval` per
// feature set and protocol (the same code), one table.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include "core/ddtw.h"
#include "core/gaussian_segmenter.h"
#include "core/kinetic_interval.h"
#include "core/recall.h"
#include "core/two_level_matcher.h"
#include "core/variants.h"
#include "tools/bench/bench.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/search_flags.h"
#include "tools/eval/eval.h"

namespace kinematch::tools {

int BenchQuality(BenchContext* ctx) {
  Flags flags("kinematch bench quality [options]",
              "`kinematch eval` for every feature set x protocol, as one "
              "table (same code and protocols as eval: tools/eval/eval.h).");
  std::string root = DefaultDataRoot(), sets = "F15,F30,F39,all",
              protocols = "hdm05-xsubject,bandai2-content";
  int limit = 20;
  flags.AddString("root", &root, "data root (unpacked)");
  flags.AddString("feature-sets", &sets, "comma-separated");
  flags.AddString("protocols", &protocols, "comma-separated eval protocols");
  flags.AddInt("limit", &limit, "queries per fold (0 = all)");
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  std::printf(
      "quality: kinematch eval --root %s --limit %d, per protocol "
      "x feature set\n",
      root.c_str(), limit);
  std::printf("%-16s %-4s %-14s %7s %6s %6s %6s %6s %9s %14s %10s\n",
              "protocol", "set", "method", "queries", "P@1", "P@5", "mAP",
              "AP@10", "recall10", "cells/query", "median_ms");
  for (const std::string& protocol : SplitComma(protocols)) {
    if (!IsEvalProtocol(protocol)) {
      return flags.UsageError("unknown protocol " + protocol);
    }
    for (const std::string& set : SplitComma(sets)) {
      EvalConfig config;
      config.protocol = protocol;
      config.root = root;
      config.limit = limit;
      config.threads = DefaultThreads();
      config.search = EvalSearchDefaults();
      config.progress = PrintAnalysisProgress;
      AnalysisFlags analysis;
      analysis.feature_set = set;
      if (std::string e = analysis.ToOptions(&config.options); !e.empty()) {
        return flags.UsageError(e);
      }
      EvalResult result;
      if (Status s = Evaluate(config, &result); !s.ok()) {
        std::fprintf(stderr, "error: %s\n", s.message().c_str());
        return kExitBadInput;
      }
      for (const EvalMethod& m : result.methods) {
        const EvalMetrics& t = m.overall;
        std::printf(
            "%-16s %-4s %-14s %7d %6.3f %6.3f %6.3f %6.3f %9s %14.0f %10.3f\n",
            protocol.c_str(), set.c_str(), m.name.c_str(), t.queries, t.p1,
            t.p5, t.map, t.ap10,
            std::isnan(t.recall10)
                ? "-"
                : std::to_string(t.recall10).substr(0, 5).c_str(),
            t.cells_per_query, t.median_ms);
      }
      const EvalNullRejection& null = result.null_rejection.overall;
      std::printf("%-16s %-4s null rejection (two-level): AUC %.3f\n",
                  protocol.c_str(), set.c_str(), null.auc);
      if (ctx->json) {
        for (nlohmann::ordered_json row :
             EvalJsonRows(result, config.options.normalize.feature_set)) {
          nlohmann::ordered_json j;
          j["workload"] = "quality";
          j.update(row);
          j["limit"] = limit;
          WriteJsonLine(ctx, j);
        }
      }
      std::fflush(stdout);
    }
  }
  return kExitOk;
}

}  // namespace kinematch::tools
