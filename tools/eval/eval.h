// tools/eval/eval.h: retrieval quality on a labelled protocol of the real data,
// as a function: a protocol configuration in, metric structs out. Both
// `kinematch eval` (tools/commands/eval.cc) and `kinematch bench quality`
// (tools/bench/quality.cc) call Evaluate.
//
// Protocols:
//   hdm05-xsubject   HDM05 train (actors bd, bk, dg): for each actor, the
//                    database is the other two actors' clips and the queries
//                    are that actor's clips (3 folds, every clip a query once).
//   bandai2-content  Bandai-Namco dataset 2, labelled by content: one query
//                    per content x style (the lowest take id), the database
//                    every other dataset-2 file; exclude_same_style also
//                    drops the query's style (= performer) from the database.
//   mixed            both of the above in one library: the hdm05-xsubject
//                    folds and the bandai2-content queries, each fold's
//                    database holding the other source's database files too
//                    (the HDM05 folds every Bandai-2 file, the Bandai-2 fold
//                    every HDM05 clip). A hit of the other source is never
//                    relevant. Figures per source and over all queries.
//
// Methods, each ranking the same database for the same queries:
//   whole-clip DTW  the exhaustive reference of core/reference_dtw.h (F15
//                   pose at 30 Hz, whole clips, 20 % band, symmetric2 / (n+m))
//   exhaustive      subsequence DTW over every frame, or whole-clip DTW
//                   where the motion is matched as a clip (SearchMethod::
//                   kExhaustive, the query's features), with the same
//                   options as two-level (the hub correction included)
//   exhaustive, no hub
//                   the same without the hub correction (core/hubness.h):
//                   plain DTW; only when the correction is on
//   two-level       the default search (SearchMethod::kTwoLevel)
//
// Metrics over the ranked list of database motions (one hit per motion):
// P@1, P@5 (share of the first 5 with the query's label), mAP (average
// precision over the first top_k hits, divided by min(relevant, top_k)),
// AP@10 (the same over the first 10, divided by min(relevant, 10)),
// recall@10 of two-level against exhaustive (share of the exhaustive top 10
// that two-level also returns in its top 10), distance cells per query and the
// median milliseconds per query (analysis excluded; it is the same for both).
//
// Thread safety: Evaluate runs its own analysis threads; the metric
// functions are pure.

#ifndef KINEMATCH_TOOLS_EVAL_EVAL_H_
#define KINEMATCH_TOOLS_EVAL_EVAL_H_

#include <cmath>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/database.h"
#include "core/status.h"
#include "tools/cli/common.h"

namespace kinematch::tools {

// The protocol names Evaluate accepts.
const std::vector<std::string>& EvalProtocols();
bool IsEvalProtocol(const std::string& name);

struct EvalConfig {
  std::string protocol = "hdm05-xsubject";
  std::string root;  // data folder holding labels.csv
  int limit = 0;     // at most this many queries per fold (0 = all)
  int threads = 1;   // analysis threads
  bool exclude_same_style = false;  // bandai2: drop the query's style
  DatabaseOptions options;
  SearchOptions search;  // top_k is the ranked list mAP reads
  // Called as analysis progresses (done, total); may be empty.
  std::function<void(int, int)> progress;
};

// One method's figures over a set of queries.
struct EvalMetrics {
  int queries = 0;
  double p1 = 0, p5 = 0, map = 0, ap10 = 0;
  double recall10 = NAN;  // against exhaustive; NaN where not measured
  double cells_per_query = 0;
  double median_ms = 0;
};

// One query's first hits under one method (eval --per-query).
constexpr size_t kEvalQueryHits = 10;
struct EvalQueryHit {
  std::string name, label;
  float distance = 0;
  float confidence = -1;  // kConfidenceUnknown for the whole-clip reference
  bool relevant = false;
};
struct EvalQuery {
  std::string query, label, source;
  std::vector<EvalQueryHit> hits;  // at most kEvalQueryHits, best first
};

struct EvalMethod {
  std::string name;  // "whole-clip DTW", "exhaustive", "two-level"
  EvalMetrics overall;
  std::vector<EvalQuery> queries;  // in query order
  // Per query source, in name order; only where the protocol has several
  // (mixed).
  std::vector<std::pair<std::string, EvalMetrics>> per_source;
};

// Null rejection of two-level search: every query once with its class in the
// database (the ordinary search, "present") and once against the same
// database without every motion of its class (leave one class out,
// "absent"). A client that thresholds the top hit's score should keep the
// first and reject the second.
struct EvalNullRejection {
  int present = 0, absent = 0;  // queries of each kind
  // ROC AUC of the top hit's confidence (Hit::confidence; each database is
  // calibrated as `kinematch build` calibrates an index), present as
  // positives: the chance that a present-class query's top hit is more
  // confident than an absent-class one's (ties half).
  double auc = NAN;
  // Share of present-class queries whose top hit's confidence is below
  // kDefaultMinConfidence (core/confidence.h), or that found no hit.
  double rejected_present = NAN;
  // Share of absent-class queries rejected at that threshold (what it is
  // for: the higher, the more "nothing close" is said when it is true).
  double rejected_absent = NAN;
};

struct EvalNullSummary {
  EvalNullRejection overall;
  std::vector<std::pair<std::string, EvalNullRejection>> per_source;
  // Every query's first hits with its class absent, in query order.
  std::vector<EvalQuery> absent_queries;
};

struct EvalResult {
  std::string protocol;
  int files = 0;  // files of the protocol (good and bad)
  std::vector<std::pair<std::string, std::string>> bad;  // name, error
  std::vector<EvalMethod> methods;                       // in the order above
  EvalNullSummary null_rejection;                        // two-level
};

// The search options eval uses unless told otherwise: the defaults with a
// ranked list of 50 (the list mAP reads).
SearchOptions EvalSearchDefaults();

// Writes "\ranalysed D/N" to stderr every 100 files and at the end.
void PrintAnalysisProgress(int done, int total);

// Runs the protocol. InvalidArgument for an unknown protocol, NotFound when
// the protocol's files are absent under config.root; a file that fails to
// load is listed in result->bad and left out.
Status Evaluate(const EvalConfig& config, EvalResult* result);

// The figures as JSON objects (eval --json, bench quality --json), per
// method its overall row (source "all") and then one per source: protocol,
// method, source, feature_set, queries, p1, p5, map, ap10, recall10 (null
// where not measured), cells_per_query, median_ms; then the null rejection
// rows (table "null_rejection"; overall, then per source): protocol, method,
// source, feature_set, table, present, absent, auc, rejected_present,
// rejected_absent (null where not measured).
std::vector<nlohmann::ordered_json> EvalJsonRows(const EvalResult& result,
                                                 FeatureSet feature_set);

// The protocol's queries (config.protocol, normally mixed) against the
// bench's large database: every real file of root/splits/bench.csv, in the
// bench's fixed shuffled order (mt19937 seed 1), then every file mirrored,
// then at speed 0.8, then 1.25 (core/variants.h), until target_frames
// source frames are passed; each query's own file and its variants excluded
// (MotionsOfFile, core/variants.h). A mirrored variant of a sided class
// shows the other side's label (left <-> right; a sided HDM05 class a label
// of its own). Two methods, two-level search on the real files only and on
// the whole database, each named with its frames and motions; no reference,
// exhaustive or null rejection rows.
Status EvaluateAtScale(const EvalConfig& config, int64_t target_frames,
                       EvalResult* result);

// The evaluation data's two sources.
inline constexpr char kHdm05[] = "hdm05";
inline constexpr char kBandai2[] = "bandai2";

// A file of root/labels.csv from one of them, labelled by its name.
struct SourcedFile {
  InputFile input;        // its label: GuessLabel(name)
  std::string source;     // kHdm05 or kBandai2: a hit of another is irrelevant
  std::string performer;  // GuessPerformer(name)
};
// The files of root/labels.csv from HDM05's train set and Bandai-Namco's
// dataset-2 whose source `wants` accepts, appended to *out in the CSV's
// order; the error of reading the CSV (CollectInputs), else Ok.
Status CollectSourcedFiles(const std::string& root,
                           const std::function<bool(const char*)>& wants,
                           std::vector<SourcedFile>* out);

// Average precision of a ranked relevance list over its first `top` entries,
// divided by min(total_relevant, top); 0 when nothing is relevant.
double AveragePrecision(const std::vector<bool>& relevant, int total_relevant,
                        int top);
// ROC AUC of scores, `positive` the class that should score higher: the
// share of (positive, negative) pairs ordered right, ties counting half. NaN
// when either side is empty.
double RocAuc(const std::vector<double>& positive,
              const std::vector<double>& negative);
// Share of the first k entries that are relevant (missing entries count as
// not relevant).
double PrecisionAt(const std::vector<bool>& relevant, int k);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_EVAL_EVAL_H_
