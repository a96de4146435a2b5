// kinematch eval: retrieval quality of two-level matching and of the
// exhaustive baseline on a labelled protocol of the real data. The protocols
// and metrics are tools/eval/eval.h's; this file is the command line and the
// report.
#include "tools/eval/eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>

#include "core/confidence.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/search_flags.h"
#include "tools/commands/commands.h"
#include "tools/eval/performance.h"

namespace kinematch::tools {

namespace {

// recall@10 as the table shows it: the first 5 characters of %f, or "  -  ".
std::string RecallCell(double recall) {
  if (std::isnan(recall)) return "  -  ";
  return std::to_string(recall).substr(0, 5);
}

void PrintTable(const EvalResult& r, const EvalConfig& config) {
  const DatabaseOptions& options = config.options;
  std::printf(
      "protocol %s%s, %d files (%zu bad), feature set %s, tau %g, "
      "%g Hz, max leaves %d\n",
      r.protocol.c_str(),
      config.exclude_same_style ? " (same style excluded)" : "", r.files,
      r.bad.size(), EnumName(options.normalize.feature_set), options.ki.tau,
      options.normalize.fps, config.search.max_leaves);
  // Rows: each method over all queries, then per source as "method:source".
  std::vector<std::pair<std::string, const EvalMetrics*>> rows;
  for (const EvalMethod& m : r.methods) {
    rows.emplace_back(m.name, &m.overall);
    for (const auto& [source, t] : m.per_source) {
      rows.emplace_back(m.name + ":" + source, &t);
    }
  }
  int width = 11;
  for (const auto& row : rows) {
    width = std::max(width, static_cast<int>(row.first.size()));
  }
  for (const auto& [name, t] : rows) {
    std::printf(
        "%-*s queries %4d  P@1 %.3f  P@5 %.3f  mAP %.3f  AP@10 %.3f  "
        "recall@10 %s  cells/query %12.0f  median %.2f ms\n",
        width, name.c_str(), t->queries, t->p1, t->p5, t->map, t->ap10,
        RecallCell(t->recall10).c_str(), t->cells_per_query, t->median_ms);
  }
  double exh_cells = 0, two_cells = 0;
  for (const EvalMethod& m : r.methods) {
    if (m.name == "exhaustive") exh_cells = m.overall.cells_per_query;
    if (m.name == "two-level") two_cells = m.overall.cells_per_query;
  }
  if (two_cells > 0) {
    std::printf("exhaustive / two-level cells: %.1fx\n", exh_cells / two_cells);
  }
  // Null rejection.
  auto null_line = [](const std::string& what, const EvalNullRejection& n) {
    char auc[16] = "n/a", rejected[16] = "n/a", rejected_absent[16] = "n/a";
    if (!std::isnan(n.auc)) std::snprintf(auc, sizeof(auc), "%.3f", n.auc);
    if (!std::isnan(n.rejected_present)) {
      std::snprintf(rejected, sizeof(rejected), "%.3f", n.rejected_present);
    }
    if (!std::isnan(n.rejected_absent)) {
      std::snprintf(rejected_absent, sizeof(rejected_absent), "%.3f",
                    n.rejected_absent);
    }
    std::printf(
        "null rejection%s: %d present-class / %d absent-class queries, ROC "
        "AUC %s, rejected at the default threshold %g: present-class %s, "
        "absent-class %s\n",
        what.c_str(), n.present, n.absent, auc, kDefaultMinConfidence, rejected,
        rejected_absent);
  };
  if (r.null_rejection.overall.present == 0) return;
  null_line(" (two-level, top hit's confidence, leave one class out)",
            r.null_rejection.overall);
  for (const auto& [source, n] : r.null_rejection.per_source) {
    null_line(" " + source, n);
  }
}

// One JSON line per method and query: the query, its label and source, and
// its first hits (name, label, distance, confidence or null, relevant).
bool WritePerQuery(const EvalResult& r, const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return false;
  std::vector<std::pair<std::string, const std::vector<EvalQuery>*>> sets;
  for (const EvalMethod& m : r.methods) sets.emplace_back(m.name, &m.queries);
  sets.emplace_back("two-level, class absent",
                    &r.null_rejection.absent_queries);
  for (const auto& [method, queries] : sets) {
    for (const EvalQuery& q : *queries) {
      Json row;
      row["method"] = method;
      row["query"] = q.query;
      row["label"] = q.label;
      row["source"] = q.source;
      Json hits = Json::array();
      for (const EvalQueryHit& h : q.hits) {
        Json hit;
        hit["name"] = h.name;
        hit["label"] = h.label;
        hit["distance"] = JsonNumber(h.distance);
        hit["confidence"] =
            h.confidence < 0 ? Json() : JsonNumber(h.confidence, 4);
        hit["relevant"] = h.relevant;
        hits.push_back(std::move(hit));
      }
      row["hits"] = std::move(hits);
      std::fprintf(f, "%s\n", JsonDump(row).c_str());
    }
  }
  return std::fclose(f) == 0;
}

}  // namespace

int RunEval(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch eval --protocol hdm05-xsubject|bandai2-content|mixed|"
      "performance "
      "[options]",
      "Measures P@1, P@5, mAP, AP@10, recall@10 and work (distance cells) of "
      "two-level retrieval\nand of the exhaustive DTW baseline on real, "
      "labelled data (tools/eval/eval.h says the\nexact protocols). "
      "bandai2-content needs the unpacked data "
      "(../shared/data/unpack_all.sh).");
  EvalConfig config;
  config.root = DefaultDataRoot();
  SearchFlags search(EvalSearchDefaults());
  config.threads =
      static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool json = false;
  int scale_frames = 0;
  std::string per_query;
  AnalysisFlags analysis;
  search.Register(&flags, /*tuning=*/true);
  flags.AddString("protocol", &config.protocol,
                  "hdm05-xsubject, bandai2-content or mixed");
  flags.AddString("root", &config.root, "data folder");
  flags.AddInt("limit", &config.limit,
               "at most this many queries per fold (0 = all)");
  flags.AddInt("threads", &config.threads, "analysis threads");
  flags.AddBool("exclude-same-style", &config.exclude_same_style,
                "bandai2: drop the query's style from the database");
  flags.AddInt("scale-frames", &scale_frames,
               "run the protocol's queries against splits/bench.csv's real "
               "files plus documented variants up to this many source "
               "frames (two-level; e.g. 1273227), and against the real "
               "files alone");
  flags.AddBool("json", &json, "one JSON object per method (and source)");
  flags.AddString("per-query", &per_query,
                  "also write each method's first hits of every query to "
                  "this file, one JSON line per method and query");
  analysis.Register(&flags);
  PerformanceFlags
      perform;  // --protocol performance (tools/eval/performance.h)
  perform.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (std::string e = analysis.ToOptions(&config.options); !e.empty()) {
    return flags.UsageError(e);
  }
  if (config.protocol == "performance") {
    PerformanceConfig pc;
    if (std::string e = perform.ToConfig(&pc); !e.empty()) {
      return flags.UsageError(e);
    }
    pc.root = config.root;
    pc.threads = config.threads;
    pc.options = config.options;
    if (Status s = RunPerformance(pc); !s.ok()) {
      std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
      return kExitBadInput;
    }
    return kExitOk;
  }
  if (!IsEvalProtocol(config.protocol)) {
    return flags.UsageError("unknown --protocol " + config.protocol);
  }
  if (std::string e = search.ToOptions(&config.search); !e.empty()) {
    return flags.UsageError(e);
  }
  config.progress = PrintAnalysisProgress;
  EvalResult result;
  if (Status s = scale_frames > 0
                     ? EvaluateAtScale(config, scale_frames, &result)
                     : Evaluate(config, &result);
      !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.message().c_str());
    return kExitBadInput;
  }
  for (const auto& [name, error] : result.bad) {
    std::fprintf(stderr, "bad file: %s\n", error.c_str());
  }
  if (!per_query.empty() && !WritePerQuery(result, per_query)) {
    std::fprintf(stderr, "error: cannot write %s\n", per_query.c_str());
    return kExitBadInput;
  }
  if (json) {
    for (const nlohmann::ordered_json& row :
         EvalJsonRows(result, config.options.normalize.feature_set)) {
      std::printf("%s\n", JsonDump(row).c_str());
    }
  } else {
    PrintTable(result, config);
  }
  return kExitOk;
}

}  // namespace kinematch::tools
