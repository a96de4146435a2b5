// tools/bench/scale.cc: `kinematch bench build|query|features`, the paper's
// Tables 2 and 3.
//
//   build     Table 2, offline. Real files in a fixed shuffled order are
//             taken until each --sizes target (source frames) is passed;
//             past the real data, documented variants are added (core/
//             variants.h, ScaleVariantKinds): every file mirrored, then at
//             speed 0.8, then 1.25, then splices (upper body of a
//             compatible take of the same class), more mirrors and speeds,
//             in the same order. Pre-compute (normalise,
//             kinetic intervals, Gaussian segments) on --threads workers,
//             then BuildIndex for segments (KI+GS and GS-only share it) and
//             for intervals (KI-only).
//   query     Table 2, online: the builds, then --queries 800-source-frame
//             queries cut from the middle of real files (the last files of
//             the shuffled order, never varied; each query excludes its own
//             file by name). Median search time (analysis excluded, stated
//             apart), cells, and recall@10 against exhaustive search on the
//             same database, per method: exact (recall10) and epsilon-recall
//             at 1 % and 5 % (recall10_eps1, recall10_eps5; core/recall.h),
//             with the exhaustive median (exh_med_ms) and the speed-up.
//             --sweep 'FLAGS;FLAGS;...' measures several search settings on
//             the same databases and exhaustive truth (one row each, for
//             `kinematch plot pareto`).
//   features  Table 3: build + query (KI+GS) for F15, F30, F39, all.
//   variants  how far each kind of ScaleVariantKinds() lies from its source
//             (frame DTW, clip against clip) against two different takes
//             of one class (--files sources with both splice donors).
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
#include "tools/cli/checked_write.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/search_flags.h"
#include "tools/eval/eval.h"

namespace kinematch::tools {

namespace {

// --- the real corpus ---------------------------------------------------------

struct CorpusFile {
  InputFile input;
  BodyMotion body;  // canonical body, source rate
};

struct Corpus {
  std::vector<CorpusFile> files;  // good files, in the fixed shuffled order
  int64_t source_frames = 0;
  int bad = 0;
  double load_seconds = 0;
};

// Loads every file of root/splits/bench.csv (all of the unpacked data) on
// `threads` workers and shuffles them with a fixed seed.
Status LoadCorpus(const std::string& root, int threads, uint32_t seed,
                  Corpus* corpus) {
  std::vector<InputFile> inputs;
  if (Status s = CollectInputs({root + "/splits/bench.csv"}, root, &inputs);
      !s.ok()) {
    return s;
  }
  const double t0 = NowSeconds();
  std::vector<std::optional<BodyMotion>> bodies(inputs.size());
  ParallelFor(static_cast<int>(inputs.size()), threads, [&](int i) {
    StatusOr<LoadedBody> b = LoadBody(inputs[i].path, kDefaultAmcFps);
    if (b.ok()) bodies[i] = std::move(b->body);
  });
  for (size_t i = 0; i < inputs.size(); ++i) {
    if (!bodies[i]) {
      ++corpus->bad;
      continue;
    }
    CorpusFile f;
    f.input = inputs[i];
    if (f.input.label.empty()) f.input.label = GuessLabel(f.input.name);
    f.body = std::move(*bodies[i]);
    corpus->source_frames += f.body.num_frames;
    corpus->files.push_back(std::move(f));
  }
  // Fisher-Yates with mt19937 (std::shuffle's algorithm is unspecified).
  std::mt19937 rng(seed);
  for (size_t i = corpus->files.size(); i > 1; --i) {
    const size_t j = rng() % i;
    std::swap(corpus->files[i - 1], corpus->files[j]);
  }
  corpus->load_seconds = NowSeconds() - t0;
  if (corpus->files.empty()) {
    return Status::InvalidArgument("no loadable file under " + root);
  }
  return Status::Ok();
}

// One database entry: a real file or a variant of one.
struct Entry {
  int file = 0;
  int variant = 0;  // 0 real, else 1 + its index in ScaleVariantKinds()
  int upper = -1;   // the upper-body donor's file, or -1
};

const VariantRecipe& RecipeOf(const Entry& e) {
  return ScaleVariantKinds()[e.variant - 1].recipe;
}

std::string EntryName(const Corpus& c, const Entry& e) {
  const std::string& n = c.files[e.file].input.name;
  if (e.variant == 0) return n;
  return n + VariantSuffix(RecipeOf(e),
                           e.upper >= 0 ? c.files[e.upper].input.name : "");
}

BodyMotion EntryBody(const Corpus& c, const Entry& e) {
  const BodyMotion& b = c.files[e.file].body;
  if (e.variant == 0) return b;
  return MakeVariant(b, e.upper >= 0 ? &c.files[e.upper].body : nullptr,
                     RecipeOf(e));
}

int EntryFrames(const Corpus& c, const Entry& e) {
  const int n = c.files[e.file].body.num_frames;
  if (e.variant == 0) return n;
  return VariantFrames(n, RecipeOf(e));
}

// The query pool: the last `count` files of the shuffled order with at
// least `frames` source frames. They are in the database only from "all
// real" on (excluded by name at search time), are never varied and never
// give their upper body to a splice.
std::vector<int> QueryPool(const Corpus& c, int count, int frames) {
  std::vector<int> pool;
  for (int i = static_cast<int>(c.files.size()) - 1;
       i >= 0 && (int)pool.size() < count; --i) {
    if (c.files[i].body.num_frames >= frames) pool.push_back(i);
  }
  return pool;
}

// The entry order: real files (query pool last), then each kind of
// ScaleVariantKinds() over every file outside the pool (a splice kind only
// over files with that donor: same source and label, compatible gait).
std::vector<Entry> EntryOrder(const Corpus& c, const std::vector<int>& pool) {
  std::vector<bool> in_pool(c.files.size(), false);
  for (int i : pool) in_pool[i] = true;
  std::vector<Entry> order;
  for (int i = 0; i < static_cast<int>(c.files.size()); ++i) {
    if (!in_pool[i]) order.push_back({i, 0});
  }
  for (int i : pool) order.push_back({i, 0});
  std::vector<GaitStats> gaits;
  std::vector<std::string> groups;
  std::vector<bool> may_donate;
  for (size_t i = 0; i < c.files.size(); ++i) {
    gaits.push_back(MeasureGait(c.files[i].body));
    const std::string& name = c.files[i].input.name;
    groups.push_back(name.substr(0, name.find('/')) + "|" +
                     c.files[i].input.label);
    may_donate.push_back(!in_pool[i]);
  }
  const std::vector<std::vector<int>> donors =
      UpperDonors(gaits, groups, may_donate, 2);
  const std::vector<VariantKind>& kinds = ScaleVariantKinds();
  for (int v = 1; v <= static_cast<int>(kinds.size()); ++v) {
    const int d = kinds[v - 1].donor;
    for (int i = 0; i < static_cast<int>(c.files.size()); ++i) {
      if (in_pool[i]) continue;
      if (d == 0) {
        order.push_back({i, v});
      } else if (static_cast<int>(donors[i].size()) >= d) {
        order.push_back({i, v, donors[i][d - 1]});
      }
    }
  }
  return order;
}

}  // namespace

namespace {

// --- build / query / features (Tables 2 and 3) ------------------------------

struct ScaleFlags {
  std::string root = DefaultDataRoot();
  std::string sizes = "5000,25000,100000";
  std::string methods = "ki+gs,gs,ki";
  std::string feature_sets;  // empty: the analysis flag's one
  int threads = DefaultThreads();
  int queries = 20;
  int query_frames = 800;
  SearchFlags search;     // --top: hits per query (recall@top vs exhaustive)
  SearchOptions options;  // what `search` gives, set after parsing
  int seed = 1;
  int repeat = 1;
  int exhaustive_threads = DefaultThreads();
  bool diagnose = false;
  // Where the largest size's segment database goes as an index file ("":
  // nowhere), for `serve --index` and `query` at that size.
  std::string write_index;
  // --truth-cache: where the exhaustive ground truth is kept between runs
  // ("": not kept).
  std::string truth_cache;
  // --sweep: search settings measured in turn, each the search flags above
  // plus its own; empty: the search flags alone. Labels are the flags as
  // given ("" for the base).
  std::string sweep;
  std::vector<std::pair<std::string, SearchOptions>> settings;
  AnalysisFlags analysis;

  void Register(Flags* f) {
    f->AddString("root", &root, "data root (unpacked, with splits/bench.csv)");
    f->AddString("sizes", &sizes,
                 "database sizes in source frames, comma-separated; 'all' = "
                 "every real file; past the real data, variants are added");
    f->AddString("methods", &methods, "ki+gs, gs, ki (comma-separated)");
    f->AddInt("threads", &threads, "pre-compute threads");
    f->AddInt("queries", &queries, "800-frame queries (query only)");
    f->AddInt("query-frames", &query_frames, "query length, source frames");
    search.Register(f, /*tuning=*/true);
    search.RegisterExperiments(f);
    f->AddInt("seed", &seed, "file order shuffle seed");
    f->AddInt("repeat", &repeat, "timed searches per query (median of each)");
    f->AddInt("exhaustive-threads", &exhaustive_threads,
              "threads running the exhaustive ground truth (0 = skip recall)");
    f->AddBool("diagnose", &diagnose,
               "split the recall loss: exhaustive top hits never among the "
               "candidates vs candidates ranked out (untimed extra searches)");
    f->AddString("sweep", &sweep,
                 "search settings measured in turn on the same databases and "
                 "exhaustive truth: search flags per setting, settings "
                 "separated by ';' (e.g. '--refine-top 6;--refine-top 20')");
    f->AddString("truth-cache", &truth_cache,
                 "file the exhaustive ground truth is read from when it "
                 "matches (same database size, queries, top and hub "
                 "weight) and written to otherwise: a rerun skips the "
                 "exhaustive searches");
    f->AddString("write-index", &write_index,
                 "write the last size's segment database (KI+GS) to this "
                 "index file (checked, as kinematch build writes; no "
                 "confidence calibration; radii only with queries)");
    analysis.Register(f);
  }
};

struct MethodSpec {
  std::string name;
  DatabaseOptions::IndexUnit unit;
  bool match_intervals;
};

struct QuerySet {
  std::vector<std::string> names;  // the file each query is cut from
  std::vector<AnalyzedMotion> motions;
  std::vector<double> analyze_ms;
};

// `count` queries of `frames` source frames: each pool file gives
// ceil(count / pool) cuts at evenly spaced offsets (overlapping where the file
// is shorter than that many disjoint cuts; few real files reach 800 frames).
QuerySet MakeQueries(const Corpus& c, const std::vector<int>& pool, int count,
                     int frames, const DatabaseOptions& options) {
  QuerySet q;
  if (pool.empty()) return q;
  const int per = (count + static_cast<int>(pool.size()) - 1) /
                  static_cast<int>(pool.size());
  for (int cut = 0; cut < per; ++cut) {
    for (int i : pool) {
      if (static_cast<int>(q.motions.size()) >= count) break;
      const BodyMotion& b = c.files[i].body;
      const int a =
          per == 1
              ? (b.num_frames - frames) / 2
              : static_cast<int>(static_cast<int64_t>(b.num_frames - frames) *
                                 cut / (per - 1));
      const BodyMotion crop = CropBody(b, a, a + frames);
      const double t0 = NowSeconds();
      q.motions.push_back(AnalyzeMotion(crop, options));
      q.analyze_ms.push_back((NowSeconds() - t0) * 1e3);
      q.names.push_back(c.files[i].input.name);
    }
  }
  return q;
}

// RunScale is three steps, for one feature set:
//   build    PlanScale fixes the entry order, the sizes and the queries;
//   measure  MeasureSize pre-computes, indexes and searches one size, giving
//            a BuildRow and a QueryRow per method;
//   report   ReportBuildRow, WriteQueryJson and PrintQueryTable turn the rows
//            into the tables and the --json lines.
// A new figure is a field of a row, set in the measure step and printed (and
// written) in the report step.

// What every step of one RunScale call reads.
struct ScaleInputs {
  const ScaleFlags& sf;
  const DatabaseOptions& options;
  const std::vector<MethodSpec>& methods;
  const Corpus& corpus;
};

// One database size: the --sizes item and the entries it takes.
struct ScaleTarget {
  std::string label;
  int entries = 0;
};

// The build step's result, shared by every size.
struct ScalePlan {
  bool run_queries = false;
  std::vector<int> pool;     // the query files
  std::vector<Entry> order;  // database entries, in the order they are taken
  std::vector<ScaleTarget> targets;
  QuerySet queries;  // empty without run_queries
};

ScalePlan PlanScale(const ScaleInputs& in, bool run_queries) {
  const ScaleFlags& sf = in.sf;
  ScalePlan plan;
  plan.run_queries = run_queries;
  plan.pool = QueryPool(in.corpus, sf.queries, sf.query_frames);
  plan.order = EntryOrder(in.corpus, plan.pool);
  for (const std::string& s : SplitComma(sf.sizes)) {
    const int64_t want =
        s == "all" ? in.corpus.source_frames : std::atoll(s.c_str());
    int64_t sum = 0;
    int k = 0;
    while (k < static_cast<int>(plan.order.size()) && sum < want)
      sum += EntryFrames(in.corpus, plan.order[k++]);
    if (s == "all") k = static_cast<int>(in.corpus.files.size());
    plan.targets.push_back({s, k});
  }
  if (run_queries) {
    plan.queries = MakeQueries(in.corpus, plan.pool, sf.queries,
                               sf.query_frames, in.options);
  }
  return plan;
}

// The analysed entries, grown size by size: sizes are prefixes of the entry
// order, so each size pre-computes only its new entries.
struct Precomputed {
  std::vector<AnalyzedMotion> analysed;
  std::vector<MotionInfo> infos;
  AnalysisTimes times;      // summed over entries (thread seconds)
  double wall_seconds = 0;  // summed over sizes
};

void PrecomputeUpTo(const ScaleInputs& in, const std::vector<Entry>& order,
                    int count, Precomputed* pre) {
  const int have = static_cast<int>(pre->analysed.size());
  if (count <= have) return;
  pre->analysed.resize(count);
  pre->infos.resize(count);
  std::vector<AnalysisTimes> per(count - have);
  const double t0 = NowSeconds();
  ParallelFor(count - have, in.sf.threads, [&](int k) {
    const Entry& e = order[have + k];
    const BodyMotion body = EntryBody(in.corpus, e);
    pre->analysed[have + k] = AnalyzeMotion(body, in.options, &per[k]);
    MotionInfo& info = pre->infos[have + k];
    info.name = EntryName(in.corpus, e);
    info.label = in.corpus.files[e.file].input.label;
    info.source_fps = body.fps;
    info.source_frames = body.num_frames;
  });
  pre->wall_seconds += NowSeconds() - t0;
  for (const AnalysisTimes& t : per) pre->times.Add(t);
}

// One row of the build table and its --json line: one database size.
struct BuildRow {
  int64_t src = 0, feat = 0;  // source and feature frames
  int motions = 0, variants = 0;
  double precompute_s = 0;  // wall, all sizes so far
  AnalysisTimes times;      // thread seconds, all sizes so far
  double index_segments_s = NAN, index_intervals_s = NAN;  // NaN: not built
  double rss_mib = 0;  // largest current RSS right after an index build
};

// One row of the query table and its --json line: one method at one size,
// medians over the queries. The figures against the exhaustive truth are NaN
// without it (--exhaustive-threads 0).
struct QueryRow {
  std::string method;
  std::string setting;    // the --sweep flags of this row ("" = the base)
  SearchOptions options;  // the search options measured
  int64_t src = 0, feat = 0;
  int queries = 0;
  double median_ms = 0, p90_ms = 0, cells = 0, cand_motions = 0;
  double recall = NAN;  // recall@top: share of the exhaustive top hits found
  // Distance view of the same hits (core/recall.h): epsilon-recall, the
  // share of the method's top hits whose exhaustive distance is within 1 %
  // / 5 % of the exhaustive k-th best, and the median over queries of (k-th
  // smallest exhaustive distance among the method's hits) / (exhaustive
  // k-th best).
  double recall_eps1 = NAN, recall_eps5 = NAN, kth_ratio = NAN;
  double exh_ms = NAN;  // median exhaustive search time
};

// The exhaustive top hits of every query: the ground truth of recall.
struct ExhaustiveTruth {
  bool have = false;
  std::vector<std::vector<int>> top;     // per query: motion ids, best first
  std::vector<std::vector<float>> dist;  // their distances
  std::vector<double> ms;                // per query: search time
};

ExhaustiveTruth SearchExhaustiveTruth(const Database& db,
                                      const QuerySet& queries,
                                      const SearchOptions& base, int threads) {
  const size_t n = queries.motions.size();
  ExhaustiveTruth truth;
  truth.have = true;
  truth.top.resize(n);
  truth.dist.resize(n);
  truth.ms.assign(n, 0);
  ParallelFor(static_cast<int>(n), threads, [&](int q) {
    SearchOptions so = base;
    so.method = SearchMethod::kExhaustive;
    so.exclude_motions = MotionsOfFile(db, queries.names[q], false);
    SearchStats st;
    const double t0 = NowSeconds();
    for (const Hit& h : db.Search(queries.motions[q], so, &st)) {
      truth.top[q].push_back(h.motion);
      truth.dist[q].push_back(h.score);  // what recall compares
    }
    truth.ms[q] = (NowSeconds() - t0) * 1e3;
  });
  return truth;
}

// What the exhaustive truth depends on, as one line: the database's size,
// the search options exhaustive search reads that the bench varies, and
// each query's file, length and feature sum. A cached truth is used only
// when its line is the same.
std::string TruthKey(const Database& db, const QuerySet& queries,
                     const SearchOptions& base) {
  std::string key =
      "kinematch-truth-v1 motions " + std::to_string(db.num_motions()) +
      " frames " + std::to_string(db.total_frames()) + " top " +
      std::to_string(base.top_k) + " hub " + std::to_string(base.hub_weight) +
      " mode " + EnumName(base.match_mode) + " queries " +
      std::to_string(queries.motions.size());
  for (size_t q = 0; q < queries.motions.size(); ++q) {
    double sum = 0;
    for (float v : queries.motions[q].seq.features) sum += v;
    char buf[64];
    std::snprintf(buf, sizeof(buf), " %d:%.9g",
                  queries.motions[q].seq.num_frames, sum);
    key += " " + queries.names[q] + buf;
  }
  return key;
}

// --truth-cache: the truth from `path` when its key line is `key` (else
// have = false). One line per query: time, hit count, then motion id and
// distance pairs (distances as %.9g: float round trip).
ExhaustiveTruth ReadTruthCache(const std::string& path, const std::string& key,
                               size_t queries) {
  ExhaustiveTruth truth;
  std::ifstream in(path);
  std::string line;
  if (!in || !std::getline(in, line) || line != key) return truth;
  truth.top.resize(queries);
  truth.dist.resize(queries);
  truth.ms.assign(queries, 0);
  for (size_t q = 0; q < queries; ++q) {
    size_t n = 0;
    if (!(in >> truth.ms[q] >> n) || n > 100000) return ExhaustiveTruth();
    for (size_t k = 0; k < n; ++k) {
      int id = 0;
      float d = 0;
      if (!(in >> id >> d)) return ExhaustiveTruth();
      truth.top[q].push_back(id);
      truth.dist[q].push_back(d);
    }
  }
  truth.have = true;
  return truth;
}

void WriteTruthCache(const std::string& path, const std::string& key,
                     const ExhaustiveTruth& truth) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "warning: cannot write %s\n", path.c_str());
    return;
  }
  std::fprintf(f, "%s\n", key.c_str());
  for (size_t q = 0; q < truth.top.size(); ++q) {
    std::fprintf(f, "%.3f %zu", truth.ms[q], truth.top[q].size());
    for (size_t k = 0; k < truth.top[q].size(); ++k) {
      std::fprintf(f, " %d %.9g", truth.top[q][k], truth.dist[q][k]);
    }
    std::fprintf(f, "\n");
  }
  std::fclose(f);
}

// One method's per-query figures, from which its QueryRow is made.
struct MethodTally {
  std::vector<double> ms, cells, cand, kth_ratios, shorts;
  double recall = 0, eps1 = 0, eps5 = 0;  // sums over queries
  // --diagnose: exhaustive top hits, those never candidates, those ranked out.
  int64_t exh_hits = 0, lost_candidates = 0, lost_ranking = 0;
};

bool Returned(const std::vector<Hit>& hits, int motion) {
  for (const Hit& h : hits) {
    if (h.motion == motion) return true;
  }
  return false;
}

// Searches `repeat` times (at least once); the hits and stats of the last
// search, and the median time in *ms.
// `scratch` is the caller's, kept across its searches as a server keeps
// one per worker (a fresh one would size its per-motion arrays every time).
std::vector<Hit> TimedSearch(const Database& db, const AnalyzedMotion& query,
                             const SearchOptions& so, int repeat,
                             SearchScratch* scratch, SearchStats* st,
                             double* ms) {
  std::vector<Hit> hits;
  std::vector<double> reps;
  for (int r = 0; r < std::max(1, repeat); ++r) {
    *st = SearchStats();
    const double t0 = NowSeconds();
    hits = db.Search(ViewOf(query), so, scratch, st);
    reps.push_back((NowSeconds() - t0) * 1e3);
  }
  *ms = Median(reps);
  return hits;
}

// The exhaustive score of each hit's motion, ascending: what exhaustive
// search gives that motion (Database::ExhaustiveHit: clip or window DTW as
// the match mode says, the window charge and the hub correction included).
std::vector<float> ExhaustiveScores(const Database& db,
                                    const AnalyzedMotion& query,
                                    const std::vector<Hit>& hits,
                                    const SearchOptions& so) {
  SearchOptions exhaustive = so;
  exhaustive.method = SearchMethod::kExhaustive;
  std::vector<float> got;
  for (const Hit& h : hits) {
    got.push_back(db.ExhaustiveHit(ViewOf(query), h.motion, exhaustive).score);
  }
  std::sort(got.begin(), got.end());
  return got;
}

// Adds one query's recall, 1 % and 5 % epsilon-recall and k-th distance
// ratio to *tally.
// REQUIRES: `top` (the exhaustive top hits, distances `dist`) is not empty.
void ScoreQuery(const Database& db, const AnalyzedMotion& query,
                const std::vector<Hit>& hits, const SearchOptions& so,
                const std::vector<int>& top, const std::vector<float>& dist,
                MethodTally* tally) {
  int common = 0;
  for (int id : top) common += Returned(hits, id);
  tally->recall += static_cast<double>(common) / top.size();
  const std::vector<float> got = ExhaustiveScores(db, query, hits, so);
  const float kth = dist.back();
  const int k = static_cast<int>(top.size());
  tally->eps1 += EpsilonRecall(got, kth, k, 0.01);
  tally->eps5 += EpsilonRecall(got, kth, k, 0.05);
  if (got.size() >= dist.size()) {
    tally->kth_ratios.push_back(got[dist.size() - 1] / std::max(1e-12f, kth));
  }
}

// Each motion's rank (1 = closest) in the order the sketch route of
// Database::Search takes clips (Database::SketchScores); 0 for a motion the
// route does not consider.
std::vector<int> SketchRanks(const Database& db, const AnalyzedMotion& query,
                             const SearchOptions& so) {
  std::vector<float> query_sketch;
  std::vector<std::pair<float, int>> order;
  db.SketchScores(ViewOf(query), so, &query_sketch, &order);
  std::sort(order.begin(), order.end());
  std::vector<int> rank(db.num_motions(), 0);
  for (size_t k = 0; k < order.size(); ++k) {
    rank[order[k].second] = static_cast<int>(k) + 1;
  }
  return rank;
}

// --diagnose: prints query q's exhaustive top hits, each marked returned
// (""), candidate ranked out ("r") or never a candidate ("c"), then the
// missed ones; counts them in *tally. Its searches are untimed.
void DiagnoseQuery(const Database& db, const QuerySet& queries, size_t q,
                   const std::vector<Hit>& hits, const SearchOptions& so,
                   const ExhaustiveTruth& exh, MethodTally* tally) {
  const std::vector<int>& top = exh.top[q];
  const std::vector<float>& dist = exh.dist[q];
  const AnalyzedMotion& query = queries.motions[q];
  // Every candidate motion: the search keeps one hit per motion.
  SearchOptions all = so;
  all.top_k = 1 << 30;
  all.refine_top = 0;
  // Each candidate's rank by the level-2 score (1 = best), 0 for none.
  std::vector<int> is_cand(db.num_motions(), 0);
  int level2_rank = 0;
  for (const Hit& h : db.Search(query, all, nullptr)) {
    is_cand[h.motion] = ++level2_rank;
  }
  // How many of the returned hits are within 1 % of the exhaustive 10th.
  const int close1 = static_cast<int>(std::lround(
      top.size() * EpsilonRecall(ExhaustiveScores(db, query, hits, so),
                                 dist.back(), static_cast<int>(top.size()),
                                 0.01)));
  std::printf(
      "  q%zu %s: %d frames, %zu segments, %d intervals, %zu hits (%d "
      "within 1 %%), exhaustive top:",
      q, queries.names[q].c_str(), query.seq.num_frames, query.segments.size(),
      query.num_intervals(), hits.size(), close1);
  for (size_t k = 0; k < top.size(); ++k) {
    std::printf(" %.3f%s", dist[k],
                Returned(hits, top[k]) ? ""
                : is_cand[top[k]]      ? "r"
                                       : "c");
  }
  std::printf("\n");
  // Where each clip stands in the sketch route's order (1 = closest).
  const std::vector<int> sketch_rank = SketchRanks(db, query, so);
  for (size_t k = 0; k < top.size(); ++k) {
    const int id = top[k];
    if (Returned(hits, id)) continue;
    std::printf("    %s %.3f %s: %d feature frames, %zu segments, ",
                is_cand[id] ? "ranked out" : "not found", dist[k],
                db.info(id).name.c_str(), db.motion(id).num_frames,
                db.motion(id).segments.size());
    if (is_cand[id] > 0) std::printf("level-2 rank %d, ", is_cand[id]);
    if (!so.MatchesAsClip(query.seq.num_frames, db.motion(id).num_frames)) {
      std::printf("window\n");
    } else if (sketch_rank[id] > 0) {
      std::printf("clip, sketch rank %d\n", sketch_rank[id]);
    } else {
      std::printf("clip, not sketched\n");
    }
  }
  for (int id : top) {
    ++tally->exh_hits;
    if (Returned(hits, id)) continue;
    ++(is_cand[id] ? tally->lost_ranking : tally->lost_candidates);
  }
}

// Runs every query with method m and search options `base` on db (its index
// unit's database) and returns its row (sizes left to the caller).
QueryRow MeasureMethod(const Database& db, const MethodSpec& m,
                       const SearchOptions& base, const QuerySet& queries,
                       const ExhaustiveTruth& exh, const ScaleFlags& sf,
                       const std::string& label) {
  MethodTally tally;
  SearchScratch scratch;
  for (size_t q = 0; q < queries.motions.size(); ++q) {
    SearchOptions so = base;
    so.match_intervals = m.match_intervals;
    so.exclude_motions = MotionsOfFile(db, queries.names[q], false);
    SearchStats st;
    double ms = 0;
    const std::vector<Hit> hits =
        TimedSearch(db, queries.motions[q], so, sf.repeat, &scratch, &st, &ms);
    tally.ms.push_back(ms);
    tally.cells.push_back(static_cast<double>(st.cells));
    tally.cand.push_back(st.candidate_motions);
    tally.shorts.push_back(st.short_clips);
    if (!exh.have || exh.top[q].empty()) continue;
    ScoreQuery(db, queries.motions[q], hits, so, exh.top[q], exh.dist[q],
               &tally);
    if (sf.diagnose) {
      std::printf(
          "  q%zu searched in %.2f ms: %lld cells, %d candidates, %d "
          "short clips\n",
          q, ms, static_cast<long long>(st.cells), st.candidate_motions,
          st.short_clips);
      DiagnoseQuery(db, queries, q, hits, so, exh, &tally);
    }
  }
  if (sf.diagnose && tally.exh_hits > 0) {
    std::printf(
        "diagnose %s %s: of %lld exhaustive top hits, %lld never "
        "candidates (%.3f), %lld candidates ranked out (%.3f); median %.0f "
        "short clips scored by clip DTW\n",
        label.c_str(), m.name.c_str(), static_cast<long long>(tally.exh_hits),
        static_cast<long long>(tally.lost_candidates),
        static_cast<double>(tally.lost_candidates) / tally.exh_hits,
        static_cast<long long>(tally.lost_ranking),
        static_cast<double>(tally.lost_ranking) / tally.exh_hits,
        Median(tally.shorts));
  }
  QueryRow row;
  row.method = m.name;
  row.options = base;
  row.queries = static_cast<int>(queries.motions.size());
  row.median_ms = Median(tally.ms);
  std::vector<double>& ms = tally.ms;
  std::sort(ms.begin(), ms.end());
  row.p90_ms = ms.empty() ? 0 : ms[std::min(ms.size() - 1, ms.size() * 9 / 10)];
  row.cells = Median(tally.cells);
  row.cand_motions = Median(tally.cand);
  if (exh.have) {
    const double n = std::max<size_t>(1, queries.motions.size());
    row.recall = tally.recall / n;
    row.recall_eps1 = tally.eps1 / n;
    row.recall_eps5 = tally.eps5 / n;
    if (!tally.kth_ratios.empty()) row.kth_ratio = Median(tally.kth_ratios);
    row.exh_ms = Median(exh.ms);
  }
  return row;
}

bool WantsUnit(const std::vector<MethodSpec>& methods,
               DatabaseOptions::IndexUnit unit) {
  for (const MethodSpec& m : methods) {
    if (m.unit == unit) return true;
  }
  return false;
}

// The measure step for one size: pre-computes its new entries, builds the
// indexes its methods need (segments: KI+GS and GS-only; intervals: KI-only)
// and, with queries, measures every method. The exhaustive truth is searched
// once, on the first database built. Returns kExitOk, or kExitBadInput after
// printing why an index could not be built.
int MeasureSize(const ScaleInputs& in, const ScalePlan& plan,
                const ScaleTarget& target, Precomputed* pre, BuildRow* build,
                std::vector<QueryRow>* rows) {
  const int count = target.entries;
  PrecomputeUpTo(in, plan.order, count, pre);
  *build = BuildRow();
  build->motions = count;
  build->precompute_s = pre->wall_seconds;
  build->times = pre->times;
  for (int k = 0; k < count; ++k) {
    build->src += pre->infos[k].source_frames;
    build->feat += pre->analysed[k].seq.num_frames;
    build->variants += plan.order[k].variant != 0;
  }
  ExhaustiveTruth exh;
  for (const auto unit : {DatabaseOptions::IndexUnit::kSegments,
                          DatabaseOptions::IndexUnit::kIntervals}) {
    if (!WantsUnit(in.methods, unit)) continue;
    DatabaseOptions o = in.options;
    o.index_unit = unit;
    Database db(o);
    for (int k = 0; k < count; ++k) db.Add(pre->infos[k], pre->analysed[k]);
    const double t0 = NowSeconds();
    if (Status s = db.BuildIndex(); !s.ok()) {
      std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
      return kExitBadInput;
    }
    (unit == DatabaseOptions::IndexUnit::kSegments ? build->index_segments_s
                                                   : build->index_intervals_s) =
        NowSeconds() - t0;
    // The hub correction's radii, as `kinematch build` measures them (with
    // the base search options; untimed: not part of the index build).
    if (plan.run_queries && in.sf.options.hub_weight > 0) {
      const double tr = NowSeconds();
      if (Status s = AddNeighbourRadii(&db, in.sf.options, in.sf.threads);
          !s.ok()) {
        std::fprintf(stderr, "warning: no hub correction: %s\n",
                     s.ToString().c_str());
      } else {
        std::fprintf(stderr, "neighbour radii of %d motions in %.1f s\n",
                     db.num_motions(), NowSeconds() - tr);
      }
    }
    build->rss_mib = std::max(build->rss_mib, CurrentRssMiB());
    if (!in.sf.write_index.empty() &&
        unit == DatabaseOptions::IndexUnit::kSegments &&
        &target == &plan.targets.back()) {
      const double tw = NowSeconds();
      if (Status s = WriteCheckedIndex(db, in.sf.write_index); !s.ok()) {
        std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
        return kExitBadInput;
      }
      std::fprintf(stderr, "wrote %s (%d motions) in %.1f s\n",
                   in.sf.write_index.c_str(), db.num_motions(),
                   NowSeconds() - tw);
    }
    if (!plan.run_queries) continue;
    if (!exh.have && in.sf.exhaustive_threads > 0) {
      const std::string key = in.sf.truth_cache.empty()
                                  ? ""
                                  : TruthKey(db, plan.queries, in.sf.options);
      if (!key.empty()) {
        exh =
            ReadTruthCache(in.sf.truth_cache, key, plan.queries.motions.size());
        if (exh.have) {
          std::fprintf(stderr, "exhaustive truth from %s\n",
                       in.sf.truth_cache.c_str());
        }
      }
      if (!exh.have) {
        exh = SearchExhaustiveTruth(db, plan.queries, in.sf.options,
                                    in.sf.exhaustive_threads);
        if (!key.empty()) WriteTruthCache(in.sf.truth_cache, key, exh);
      }
    }
    for (const MethodSpec& m : in.methods) {
      if (m.unit != unit) continue;
      for (const auto& [setting, options] : in.sf.settings) {
        QueryRow row = MeasureMethod(db, m, options, plan.queries, exh, in.sf,
                                     target.label);
        row.setting = setting;
        row.src = build->src;
        row.feat = build->feat;
        rows->push_back(std::move(row));
      }
    }
  }
  return kExitOk;
}

// --- report: the tables and the --json lines ---

void PrintScaleHeader(const char* workload, const ScaleInputs& in,
                      const ScalePlan& plan) {
  const ScaleFlags& sf = in.sf;
  std::printf(
      "%s: feature set %s at %.0f Hz, tau %.3g, %d pre-compute threads, "
      "max_leaves %d, top %d\n",
      workload, EnumName(in.options.normalize.feature_set),
      in.options.normalize.fps, in.options.ki.tau, sf.threads,
      sf.options.max_leaves, sf.options.top_k);
  if (plan.run_queries) {
    std::printf(
        "queries: %zu x %d source frames cut from %zu real files of >= %d "
        "frames (own file excluded by name), analysis median %.2f ms\n",
        plan.queries.motions.size(), sf.query_frames, plan.pool.size(),
        sf.query_frames, Median(plan.queries.analyze_ms));
  }
  std::printf("%9s %9s %8s %6s %9s %9s %8s %8s %8s %9s %9s\n", "src_frames",
              "feat_frm", "motions", "varnts", "precmp_s", "normlz_ts", "ki_ts",
              "gs_ts", "idx_gs_s", "idx_ki_s", "rss_MiB");
}

// Prints the build table's row and writes its --json line.
void ReportBuildRow(BenchContext* ctx, const char* workload, const char* fs,
                    int threads, const BuildRow& r) {
  std::printf("%9lld %9lld %8d %6d %9.2f %9.2f %8.2f %8.2f %8.3f %9.3f %9.0f\n",
              static_cast<long long>(r.src), static_cast<long long>(r.feat),
              r.motions, r.variants, r.precompute_s, r.times.normalize,
              r.times.ki, r.times.gaussian, r.index_segments_s,
              r.index_intervals_s, std::max(r.rss_mib, PeakRssMiB()));
  std::fflush(stdout);
  WriteJsonLine(ctx,
                Json{{"workload", workload},
                     {"table", "build"},
                     {"feature_set", fs},
                     {"db_frames", r.src},
                     {"db_feature_frames", r.feat},
                     {"motions", r.motions},
                     {"variants", r.variants},
                     {"threads", threads},
                     {"precompute_s", JsonNumber(r.precompute_s)},
                     {"normalize_thread_s", JsonNumber(r.times.normalize)},
                     {"ki_thread_s", JsonNumber(r.times.ki)},
                     {"gaussian_thread_s", JsonNumber(r.times.gaussian)},
                     {"summaries_thread_s", JsonNumber(r.times.summaries)},
                     {"index_segments_s", JsonNumber(r.index_segments_s)},
                     {"index_intervals_s", JsonNumber(r.index_intervals_s)},
                     {"peak_rss_mib", JsonNumber(PeakRssMiB())}});
}

void WriteQueryJson(BenchContext* ctx, const char* workload, const char* fs,
                    const QueryRow& r) {
  WriteJsonLine(
      ctx, Json{{"workload", workload},
                {"table", "query"},
                {"method", r.method},
                {"feature_set", fs},
                {"db_frames", r.src},
                {"db_feature_frames", r.feat},
                {"queries", r.queries},
                {"median_ms", JsonNumber(r.median_ms)},
                {"p90_ms", JsonNumber(r.p90_ms)},
                {"cells_per_query", JsonNumber(r.cells)},
                {"candidate_motions", JsonNumber(r.cand_motions)},
                {"recall10", JsonNumber(r.recall)},
                {"recall10_eps1", JsonNumber(r.recall_eps1)},
                {"recall10_eps5", JsonNumber(r.recall_eps5)},
                {"kth_distance_ratio", JsonNumber(r.kth_ratio)},
                {"exhaustive_median_ms", JsonNumber(r.exh_ms)},
                {"exh_med_ms", JsonNumber(r.exh_ms)},
                {"speedup_vs_exhaustive", JsonNumber(r.exh_ms / r.median_ms)},
                {"setting", r.setting},
                {"max_leaves", r.options.max_leaves},
                {"min_leaves", r.options.min_leaves},
                {"leaf_ratio", JsonNumber(r.options.leaf_ratio)},
                {"probe_intervals", r.options.probe_intervals},
                {"max_candidates", r.options.max_candidates},
                {"refine_top", r.options.refine_top},
                {"refine_max", r.options.refine_max},
                {"refine_share", JsonNumber(r.options.refine_share)},
                {"sketch_candidates", r.options.sketch_candidates},
                {"sketch_share", JsonNumber(r.options.sketch_share)},
                {"sketch_max", r.options.sketch_max},
                {"sketch_dtw", r.options.sketch_dtw},
                {"short_clip_ratio", JsonNumber(r.options.short_clip_ratio)},
                {"short_clip_max", r.options.short_clip_max},
                {"short_route", r.options.short_route},
                {"short_route_share", JsonNumber(r.options.short_route_share)},
                {"short_scale_clips", r.options.short_scale_clips},
                {"corridor_intervals", r.options.match.corridor_intervals}});
}

void PrintQueryTable(const std::vector<QueryRow>& rows) {
  std::printf("%9s %9s %-7s %10s %9s %12s %8s %9s %9s %9s %9s %11s %8s  %s\n",
              "src_frames", "feat_frm", "method", "median_ms", "p90_ms",
              "cells/query", "cand_mot", "recall10", "rec10@1%", "rec10@5%",
              "d10_ratio", "exh_med_ms", "speedup", "setting");
  for (const QueryRow& r : rows) {
    std::printf(
        "%9lld %9lld %-7s %10.3f %9.3f %12.0f %8.0f %9.3f %9.3f %9.3f %9.4f "
        "%11.1f %8.0f  %s\n",
        static_cast<long long>(r.src), static_cast<long long>(r.feat),
        r.method.c_str(), r.median_ms, r.p90_ms, r.cells, r.cand_motions,
        r.recall, r.recall_eps1, r.recall_eps5, r.kth_ratio, r.exh_ms,
        r.exh_ms / r.median_ms, r.setting.c_str());
  }
}

// Builds and (optionally) queries every size for one feature set.
int RunScale(BenchContext* ctx, const char* workload, const ScaleFlags& sf,
             const DatabaseOptions& options,
             const std::vector<MethodSpec>& methods, const Corpus& corpus,
             bool run_queries, bool print_header) {
  const ScaleInputs in{sf, options, methods, corpus};
  const ScalePlan plan = PlanScale(in, run_queries);
  if (print_header) PrintScaleHeader(workload, in, plan);
  const char* fs = EnumName(options.normalize.feature_set);
  Precomputed pre;
  std::vector<QueryRow> query_rows;
  for (const ScaleTarget& target : plan.targets) {
    BuildRow build;
    std::vector<QueryRow> rows;
    if (int rc = MeasureSize(in, plan, target, &pre, &build, &rows);
        rc != kExitOk) {
      return rc;
    }
    for (const QueryRow& r : rows) WriteQueryJson(ctx, workload, fs, r);
    ReportBuildRow(ctx, workload, fs, sf.threads, build);
    query_rows.insert(query_rows.end(), rows.begin(), rows.end());
  }
  if (run_queries) PrintQueryTable(query_rows);
  std::fflush(stdout);
  return kExitOk;
}

// --sweep: each ';'-separated setting is search flags on top of `base`
// (the command line's). An empty sweep is the base alone. Returns an error
// message, or "".
std::string ParseSweep(
    const std::string& sweep, const SearchOptions& base,
    std::vector<std::pair<std::string, SearchOptions>>* settings) {
  settings->clear();
  std::stringstream in(sweep);
  for (std::string setting; std::getline(in, setting, ';');) {
    std::vector<std::string> args;
    std::stringstream words(setting);
    for (std::string w; words >> w;) args.push_back(w);
    std::string label;
    for (const std::string& w : args) label += (label.empty() ? "" : " ") + w;
    SearchFlags search(base);
    Flags flags("--sweep setting", "search flags of one setting");
    search.Register(&flags, /*tuning=*/true);
    search.RegisterExperiments(&flags);
    if (flags.Parse(args) >= 0) {
      return "--sweep: bad setting '" + setting + "'";
    }
    if (!flags.positional().empty()) {
      return "--sweep: unexpected '" + flags.positional()[0] + "' in '" +
             setting + "'";
    }
    SearchOptions o;
    if (std::string e = search.ToOptions(&o); !e.empty()) {
      return "--sweep '" + setting + "': " + e;
    }
    if (o.top_k != base.top_k ||
        o.match.frame_warp_penalty != base.match.frame_warp_penalty) {
      return "--sweep: --top and --frame-warp-penalty are the exhaustive "
             "truth's; "
             "set them outside the sweep";
    }
    settings->emplace_back(label, o);
  }
  if (settings->empty()) settings->emplace_back("", base);
  return "";
}

int RunScaleWorkload(BenchContext* ctx, const char* workload, bool queries,
                     bool per_feature_set) {
  Flags flags(
      std::string("kinematch bench ") + workload + " [options]",
      "Tables 2/3 at several database sizes (see tools/bench/scale.cc).");
  ScaleFlags sf;
  if (per_feature_set) {
    sf.feature_sets = "F15,F30,F39,all";
    sf.methods = "ki+gs";
  }
  flags.AddString("feature-sets", &sf.feature_sets,
                  "features: F15,F30,F39,all (comma-separated)");
  sf.Register(&flags);
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  if (std::string e = sf.search.ToOptions(&sf.options); !e.empty()) {
    return flags.UsageError(e);
  }
  if (std::string e = ParseSweep(sf.sweep, sf.options, &sf.settings);
      !e.empty()) {
    return flags.UsageError(e);
  }
  std::vector<MethodSpec> methods;
  for (const std::string& m : SplitComma(sf.methods)) {
    if (m == "ki+gs") {
      methods.push_back({m, DatabaseOptions::IndexUnit::kSegments, true});
    } else if (m == "gs") {
      methods.push_back({m, DatabaseOptions::IndexUnit::kSegments, false});
    } else if (m == "ki") {
      methods.push_back({m, DatabaseOptions::IndexUnit::kIntervals, true});
    } else {
      return flags.UsageError("--methods: ki+gs, gs or ki, got " + m);
    }
  }
  std::vector<std::string> sets = SplitComma(sf.feature_sets);
  if (sets.empty()) sets.push_back(sf.analysis.feature_set);
  Corpus corpus;
  if (Status s = LoadCorpus(sf.root, sf.threads, static_cast<uint32_t>(sf.seed),
                            &corpus);
      !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return kExitBadInput;
  }
  std::printf(
      "corpus:    %s/splits/bench.csv: %zu files (%d unreadable), %lld "
      "source frames, loaded in %.1f s on %d threads\n",
      sf.root.c_str(), corpus.files.size(), corpus.bad,
      static_cast<long long>(corpus.source_frames), corpus.load_seconds,
      sf.threads);
  std::printf(
      "variants:  past the real data, ScaleVariantKinds (core/variants.h): "
      "mirror, speed 0.8, 1.25, then splices (#upper=...), mirrors and "
      "speeds 0.7-1.4; query files never varied or spliced\n");
  for (const std::string& set : sets) {
    ScaleFlags one = sf;
    one.analysis.feature_set = set;
    DatabaseOptions options;
    if (std::string e = one.analysis.ToOptions(&options); !e.empty()) {
      return flags.UsageError(e);
    }
    if (int rc = RunScale(ctx, workload, one, options, methods, corpus, queries,
                          true);
        rc != kExitOk) {
      return rc;
    }
  }
  return kExitOk;
}

// --- variants: how far each kind lies from its source ----------------------

// The frame-DTW distance (exhaustive search's: whole clip against whole
// clip, per query frame, no hub correction) of `query` to motion 0 of a
// one-motion database holding `target`.
float ClipDistance(const AnalyzedMotion& query, const AnalyzedMotion& target,
                   const DatabaseOptions& options) {
  Database db(options);
  db.Add(MotionInfo{}, target);
  SearchOptions so;
  so.method = SearchMethod::kExhaustive;
  so.match_mode = MatchMode::kClip;
  so.hub_weight = 0;
  return db.ExhaustiveHit(ViewOf(query), 0, so).distance;
}

// The median of the finite values of v (NaN when there are none).
double FiniteMedian(const std::vector<float>& v) {
  std::vector<double> d;
  for (float x : v) {
    if (std::isfinite(x)) d.push_back(x);
  }
  return d.empty() ? NAN : Median(d);
}

// bench variants' measurements: per sampled source file, every kind's
// distance to it, and that of one other take of its class.
struct VariantDistances {
  std::vector<int> sample;               // corpus files
  std::vector<std::vector<float>> dist;  // [sample][kind], NaN: none
  std::vector<float> same_class;         // [sample], NaN: no other take
};

// The files with both donors, the first `files` of the entry order, and
// their distances (computed on `threads` threads).
VariantDistances MeasureVariantDistances(const Corpus& corpus,
                                         const DatabaseOptions& options,
                                         int files, int threads) {
  const std::vector<Entry> order = EntryOrder(corpus, {});
  std::vector<int> donor1(corpus.files.size(), -1),
      donor2(corpus.files.size(), -1);
  const std::vector<VariantKind>& kinds = ScaleVariantKinds();
  for (const Entry& e : order) {
    if (e.variant == 0 || e.upper < 0) continue;
    (kinds[e.variant - 1].donor == 1 ? donor1 : donor2)[e.file] = e.upper;
  }
  VariantDistances out;
  std::vector<int>& sample = out.sample;
  for (int i = 0; i < static_cast<int>(corpus.files.size()) &&
                  static_cast<int>(sample.size()) < files;
       ++i) {
    if (donor2[i] >= 0) sample.push_back(i);
  }
  std::map<std::string, std::vector<int>> by_group;
  for (int i = 0; i < static_cast<int>(corpus.files.size()); ++i) {
    const std::string& name = corpus.files[i].input.name;
    by_group[name.substr(0, name.find('/')) + "|" + corpus.files[i].input.label]
        .push_back(i);
  }
  // Per sampled file: every kind's distance, and one other take of its class
  // (the next in the group's order, cyclically).
  out.dist.assign(sample.size(), std::vector<float>(kinds.size(), NAN));
  out.same_class.assign(sample.size(), NAN);
  ParallelFor(static_cast<int>(sample.size()), threads, [&](int k) {
    const int f = sample[k];
    const AnalyzedMotion source = AnalyzeMotion(corpus.files[f].body, options);
    for (size_t v = 0; v < kinds.size(); ++v) {
      const Entry e{f, static_cast<int>(v) + 1,
                    kinds[v].donor == 0   ? -1
                    : kinds[v].donor == 1 ? donor1[f]
                                          : donor2[f]};
      const AnalyzedMotion variant =
          AnalyzeMotion(EntryBody(corpus, e), options);
      out.dist[k][v] = ClipDistance(variant, source, options);
    }
    const std::string& name = corpus.files[f].input.name;
    const std::vector<int>& group = by_group[name.substr(0, name.find('/')) +
                                             "|" + corpus.files[f].input.label];
    const size_t at = std::find(group.begin(), group.end(), f) - group.begin();
    const int other = group[(at + 1) % group.size()];
    if (other != f) {
      out.same_class[k] = ClipDistance(
          AnalyzeMotion(corpus.files[other].body, options), source, options);
    }
  });
  return out;
}

// Prints (and writes to --json) each kind's median distance against the
// same-class median `same`, then that of every kind.
void PrintKindMedians(BenchContext* ctx, const VariantDistances& d,
                      double same) {
  const std::vector<VariantKind>& kinds = ScaleVariantKinds();
  const size_t n = d.sample.size();
  std::printf("%-36s %10s %10s %10s\n", "kind", "median", "vs_class",
              "below_cls");
  std::vector<float> all;
  for (size_t v = 0; v < kinds.size(); ++v) {
    std::vector<float> col;
    int below = 0;
    for (size_t k = 0; k < n; ++k) {
      col.push_back(d.dist[k][v]);
      all.push_back(d.dist[k][v]);
      below += d.dist[k][v] < same;
    }
    const double m = FiniteMedian(col);
    const std::string name =
        VariantSuffix(kinds[v].recipe, "D" + std::to_string(kinds[v].donor));
    std::printf("%-36s %10.4f %10.2f %10.3f\n", name.c_str(), m, m / same,
                static_cast<double>(below) / std::max<size_t>(1, n));
    WriteJsonLine(ctx, Json{{"workload", "variants"},
                            {"kind", name},
                            {"median_distance", JsonNumber(m)},
                            {"same_class_median", JsonNumber(same)},
                            {"files", static_cast<int>(n)}});
  }
  const double m = FiniteMedian(all);
  std::printf("%-36s %10.4f %10.2f\n", "every kind", m, m / same);
}

// The median distance of the library's variants: bench query's entry order
// (its query pool aside) up to `library` source frames; each kind's samples
// weigh its entries there. *variants: how many variants the library holds.
double LibraryVariantMedian(const Corpus& corpus, const VariantDistances& d,
                            int64_t library, int64_t* variants) {
  const std::vector<VariantKind>& kinds = ScaleVariantKinds();
  std::vector<int64_t> count(kinds.size() + 1, 0);
  {
    const std::vector<int> pool = QueryPool(corpus, 20, 800);
    int64_t frames = 0;
    for (const Entry& e : EntryOrder(corpus, pool)) {
      if (frames >= library) break;
      frames += EntryFrames(corpus, e);
      ++count[e.variant];
    }
  }
  std::vector<std::pair<float, double>> weighted;
  double total = 0;
  for (size_t v = 0; v < kinds.size(); ++v) {
    for (size_t k = 0; k < d.sample.size(); ++k) {
      if (!std::isfinite(d.dist[k][v]) || count[v + 1] == 0) continue;
      weighted.emplace_back(d.dist[k][v], static_cast<double>(count[v + 1]));
      total += count[v + 1];
    }
  }
  std::sort(weighted.begin(), weighted.end());
  double acc = 0, wm = NAN;
  for (const auto& [dist, w] : weighted) {
    acc += w;
    if (acc >= total / 2) {
      wm = dist;
      break;
    }
  }
  *variants = 0;
  for (size_t v = 1; v < count.size(); ++v) *variants += count[v];
  return wm;
}

int RunVariantDistances(BenchContext* ctx) {
  Flags flags("kinematch bench variants [options]",
              "the frame-DTW distance of each ScaleVariantKinds() kind to its "
              "source, against that of two different takes of one class");
  std::string root = DefaultDataRoot();
  int threads = DefaultThreads(), files = 200, seed = 1;
  int64_t library = 10000000;
  AnalysisFlags analysis;
  flags.AddString("root", &root, "data root (unpacked, with splits/bench.csv)");
  flags.AddInt("threads", &threads, "threads");
  flags.AddInt("files", &files, "source files sampled (each gives every kind)");
  flags.AddInt("seed", &seed, "file order shuffle seed (as bench query)");
  std::string library_flag = "10000000";
  flags.AddString("library-frames", &library_flag,
                  "the library (source frames, as bench query --sizes) whose "
                  "variants the last line's median weighs by kind");
  analysis.Register(&flags);
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  library = std::atoll(library_flag.c_str());
  DatabaseOptions options;
  if (std::string e = analysis.ToOptions(&options); !e.empty()) {
    return flags.UsageError(e);
  }
  Corpus corpus;
  if (Status s =
          LoadCorpus(root, threads, static_cast<uint32_t>(seed), &corpus);
      !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return kExitBadInput;
  }
  const VariantDistances d =
      MeasureVariantDistances(corpus, options, files, threads);
  const double same = FiniteMedian(d.same_class);
  std::printf(
      "variants:  %zu source files with two splice donors; distance = "
      "frame DTW, clip against clip, per query frame (exhaustive search's "
      "distance, no hub correction)\n",
      d.sample.size());
  std::printf("same class, two different takes: median %.4f (%zu pairs)\n",
              same, d.sample.size());
  PrintKindMedians(ctx, d, same);
  int64_t variants = 0;
  const double wm = LibraryVariantMedian(corpus, d, library, &variants);
  std::printf(
      "library of %lld source frames: %lld variants; their median distance "
      "to the source %.4f = %.2f x the same-class median\n",
      static_cast<long long>(library), static_cast<long long>(variants), wm,
      wm / same);
  WriteJsonLine(ctx, Json{{"workload", "variants"},
                          {"kind", "library"},
                          {"library_frames", library},
                          {"median_distance", JsonNumber(wm)},
                          {"same_class_median", JsonNumber(same)}});
  return kExitOk;
}

}  // namespace

int BenchVariants(BenchContext* ctx) { return RunVariantDistances(ctx); }

int BenchBuild(BenchContext* ctx) {
  return RunScaleWorkload(ctx, "build", false, false);
}
int BenchQuery(BenchContext* ctx) {
  return RunScaleWorkload(ctx, "query", true, false);
}
int BenchFeatures(BenchContext* ctx) {
  return RunScaleWorkload(ctx, "features", true, true);
}

}  // namespace kinematch::tools
