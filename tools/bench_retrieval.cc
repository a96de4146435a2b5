// tools/bench_retrieval.cc: the retrieval workloads of `kinematch bench`.
//
//   match     Table 1. Two recordings of at least 2000 native frames (CMU
//             iclone takes, 60 Hz; else the longest files) are cut to
//             500/1000/2000 frames and analysed at their native rate. Timed,
//             median of --repeat runs, features precomputed:
//               two-level   MatchTwoLevel, whole against whole (DD_msm+I_msi)
//               dd-ki       DD_msm + DD_msi: DDTW on the interval means with
//                           its path, then full DDTW of the frames of every
//                           matched interval pair (MatchDdtwOnIntervals)
//               ddtw        DdtwDistance over all frames, unconstrained
//   build     Table 2, offline. Real files in a fixed shuffled order are
//             taken until each --sizes target (source frames) is passed;
//             past the real data, documented variants are added (core/
//             variants.h): every file mirrored, then every file at speed
//             0.8, then 1.25, in the same order. Pre-compute (normalise,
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
//   features  Table 3: build + query (KI+GS) for F15, F30, F39, all.
//   quality   `kinematch eval` per feature set and protocol (the same code),
//             one table.
#include "tools/bench_retrieval.h"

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
#include <sstream>
#include <thread>

#include "core/ddtw.h"
#include "core/gaussian_segmenter.h"
#include "core/kinetic_interval.h"
#include "core/recall.h"
#include "core/two_level_matcher.h"
#include "core/variants.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/search_flags.h"

namespace kinematch::tools {

namespace {

// --- shared helpers ----------------------------------------------------------

// One flat JSON object, written as a line to --json.
class JsonLine {
 public:
  JsonLine& Str(const char* k, const std::string& v) {
    Key(k);
    out_ += JsonString(v);
    return *this;
  }
  JsonLine& Num(const char* k, double v) {
    Key(k);
    char buf[64];
    if (std::isfinite(v)) {
      std::snprintf(buf, sizeof(buf), "%.6g", v);
    } else {
      std::snprintf(buf, sizeof(buf), "null");
    }
    out_ += buf;
    return *this;
  }
  void Write(BenchContext* ctx) {
    if (ctx->json == nullptr) return;
    std::fprintf(ctx->json, "{%s}\n", out_.c_str());
    std::fflush(ctx->json);
  }

 private:
  void Key(const char* k) {
    if (!out_.empty()) out_ += ",";
    out_ += JsonString(k) + ":";
  }
  std::string out_;
};

double PeakRssMiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // KiB on Linux
}

double CurrentRssMiB() {
  std::ifstream in("/proc/self/statm");
  long pages = 0, resident = 0;
  in >> pages >> resident;
  return resident * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1 << 20);
}

std::vector<std::string> SplitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// Runs fn(i) for i in [0, n) on `threads` workers.
template <typename Fn>
void ParallelFor(int n, int threads, Fn fn) {
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int i = next.fetch_add(1); i < n; i = next.fetch_add(1)) fn(i);
  };
  threads = std::max(1, std::min(threads, n));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}

int DefaultThreads() {
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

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
    StatusOr<LoadedBody> b = LoadBody(inputs[i].path, 120);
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
  int variant = 0;  // 0 real, 1 mirror, 2 speed 0.8, 3 speed 1.25
};
constexpr double kSpeeds[] = {0, 0, 0.8, 1.25};

std::string EntryName(const Corpus& c, const Entry& e) {
  const std::string& n = c.files[e.file].input.name;
  if (e.variant == 0) return n;
  if (e.variant == 1) return n + MirrorSuffix();
  return n + SpeedSuffix(kSpeeds[e.variant]);
}

BodyMotion EntryBody(const Corpus& c, const Entry& e) {
  const BodyMotion& b = c.files[e.file].body;
  if (e.variant == 0) return b;
  if (e.variant == 1) return MirrorLeftRight(b);
  return ResampleSpeed(b, kSpeeds[e.variant]);
}

int EntryFrames(const Corpus& c, const Entry& e) {
  const int n = c.files[e.file].body.num_frames;
  if (e.variant <= 1) return n;
  return static_cast<int>(std::floor((n - 1) / kSpeeds[e.variant] + 1e-9)) + 1;
}

// The query pool: the last `count` files of the shuffled order with at
// least `frames` source frames. They are in the database only from "all
// real" on (excluded by name at search time) and are never varied.
std::vector<int> QueryPool(const Corpus& c, int count, int frames) {
  std::vector<int> pool;
  for (int i = static_cast<int>(c.files.size()) - 1;
       i >= 0 && (int)pool.size() < count; --i) {
    if (c.files[i].body.num_frames >= frames) pool.push_back(i);
  }
  return pool;
}

// The entry order: real files (query pool last), then each variant kind.
std::vector<Entry> EntryOrder(const Corpus& c, const std::vector<int>& pool) {
  std::vector<bool> in_pool(c.files.size(), false);
  for (int i : pool) in_pool[i] = true;
  std::vector<Entry> order;
  for (int i = 0; i < static_cast<int>(c.files.size()); ++i) {
    if (!in_pool[i]) order.push_back({i, 0});
  }
  for (int i : pool) order.push_back({i, 0});
  for (int v = 1; v <= 3; ++v) {
    for (int i = 0; i < static_cast<int>(c.files.size()); ++i) {
      if (!in_pool[i]) order.push_back({i, v});
    }
  }
  return order;
}

// --- match (Table 1) ---------------------------------------------------------

template <typename Fn>
double MedianSecondsOf(int repeat, Fn fn) {
  std::vector<double> t;
  for (int r = 0; r < std::max(1, repeat); ++r) {
    const double t0 = NowSeconds();
    fn();
    t.push_back(NowSeconds() - t0);
  }
  return Median(t);
}

}  // namespace

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void PrintMachine() {
  char host[256] = "?";
  gethostname(host, sizeof(host) - 1);
  std::string model = "?";
  {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("model name", 0) == 0) {
        model = line.substr(line.find(':') + 2);
        break;
      }
    }
  }
  double mem_gib = 0;
  {
    std::ifstream in("/proc/meminfo");
    std::string key;
    long kb = 0;
    in >> key >> kb;
    mem_gib = kb / 1048576.0;
  }
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  std::printf("kinematch bench\n");
  std::printf("date:      %s\n", date);
  std::printf("host:      %s, %u hardware threads, %s, %.1f GiB RAM\n", host,
              std::thread::hardware_concurrency(), model.c_str(), mem_gib);
}

int BenchMatch(BenchContext* ctx) {
  Flags flags("kinematch bench match [options]",
              "Table 1: matching time of two-level, DD_msm+DD_msi and full "
              "DDTW on pairs of real recordings at their native rate.");
  std::string root = DefaultDataRoot(),
              pairs_list = "500x500,500x1000,1000x1000,1000x2000,2000x2000";
  int repeat = 5;
  AnalysisFlags analysis;
  analysis.fps = 0;  // native rate
  // As `kinematch match`: the paper's intervals, closed by tau only (the
  // retrieval cap is --interval-max-seconds 0.333).
  analysis.interval_max_seconds = 0;
  flags.AddString("root", &root, "data root (unpacked)");
  flags.AddString("pairs", &pairs_list, "AxB frame counts, comma-separated");
  flags.AddInt("repeat", &repeat, "timed runs per method (median)");
  analysis.Register(&flags);
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  std::vector<std::pair<int, int>> pairs;
  int longest = 0;
  for (const std::string& p : SplitList(pairs_list)) {
    const size_t x = p.find('x');
    if (x == std::string::npos)
      return flags.UsageError("--pairs: AxB, got " + p);
    pairs.emplace_back(std::atoi(p.c_str()), std::atoi(p.c_str() + x + 1));
    longest = std::max({longest, pairs.back().first, pairs.back().second});
  }
  // Two recordings of at least `longest` frames: CMU iclone first.
  std::vector<InputFile> inputs;
  if (Status s = CollectInputs({root + "/splits/bench.csv"}, root, &inputs);
      !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return kExitBadInput;
  }
  std::stable_partition(inputs.begin(), inputs.end(), [](const InputFile& f) {
    return f.name.find("cmu-iclone") != std::string::npos;
  });
  // No single take is that long in the data (CMU iclone takes are <= 1376
  // frames), so a recording is one CMU subject's takes concatenated in file
  // order (same rig, same 60 Hz): the seams are pose jumps, which matters
  // for timing no more than any other frame.
  std::vector<std::pair<std::string, BodyMotion>> recs;
  std::map<std::string, std::vector<const InputFile*>> by_dir;
  std::vector<std::string> dirs;
  for (const InputFile& f : inputs) {
    const std::string dir = f.name.substr(0, f.name.rfind('/'));
    if (!by_dir.count(dir)) dirs.push_back(dir);
    by_dir[dir].push_back(&f);
  }
  for (const std::string& dir : dirs) {
    if (recs.size() == 2) break;
    BodyMotion cat;
    std::string first, last;
    for (const InputFile* f : by_dir[dir]) {
      if (cat.num_frames >= longest) break;
      StatusOr<LoadedBody> b = LoadBody(f->path, 120);
      if (!b.ok() || (cat.num_frames > 0 && b->body.fps != cat.fps)) continue;
      cat.fps = b->body.fps;
      cat.num_frames += b->body.num_frames;
      cat.positions.insert(cat.positions.end(), b->body.positions.begin(),
                           b->body.positions.end());
      if (first.empty()) first = f->name;
      last = f->name.substr(f->name.rfind('/') + 1);
    }
    if (cat.num_frames >= longest)
      recs.emplace_back(first + ".." + last, std::move(cat));
  }
  if (recs.size() < 2) {
    std::fprintf(stderr, "error: need two recordings of >= %d frames\n",
                 longest);
    return kExitBadInput;
  }
  DatabaseOptions options;
  if (analysis.fps == 0) analysis.fps = recs[0].second.fps;
  if (std::string e = analysis.ToOptions(&options); !e.empty())
    return flags.UsageError(e);
  const int cap_frames = EffectiveKiOptions(options).max_frames;
  std::printf(
      "match: A = %s, B = %s (%.0f Hz native, features at %.0f Hz, %s, "
      "interval cap %d frames), median of %d\n",
      recs[0].first.c_str(), recs[1].first.c_str(), recs[0].second.fps,
      options.normalize.fps, FeatureSetName(options.normalize.feature_set),
      cap_frames, repeat);
  std::printf("%-11s %5s %5s %12s %12s %12s %10s %10s %12s %12s %12s\n", "pair",
              "KI_a", "KI_b", "two-lvl_ms", "dd-ki_ms", "ddtw_ms", "ddtw/2lvl",
              "ddki/2lvl", "cells_2lvl", "cells_ddki", "cells_ddtw");
  for (const auto& [na, nb] : pairs) {
    const AnalyzedMotion a =
        AnalyzeMotion(CropBody(recs[0].second, 0, na), options);
    const AnalyzedMotion b =
        AnalyzeMotion(CropBody(recs[1].second, 0, nb), options);
    const TwoLevelOptions tl = TwoLevelOptions::Paper();
    TwoLevelScratch tls;
    const MotionView a_view = ViewOf(a);
    const IntervalView va = IntervalsOf(a_view, 0, a.num_intervals());
    const MotionView b_view = ViewOf(b);
    const IntervalView vb = IntervalsOf(b_view, 0, b.num_intervals());
    TwoLevelResult two;
    // Two-level takes microseconds: time batches so the clock resolves it.
    const int batch = 50;
    const double t_two =
        MedianSecondsOf(repeat,
                        [&] {
                          for (int k = 0; k < batch; ++k)
                            two = MatchTwoLevel(va, vb, tl, &tls);
                        }) /
        batch;
    DtwScratch ds;
    DdtwOnIntervalsResult ddki;
    const double t_ddki = MedianSecondsOf(
        repeat, [&] { ddki = MatchDdtwOnIntervals(va, vb, &tls, &ds); });
    DtwOptions dtw;
    dtw.normalization = DtwNormalization::kSumOfLengths;
    DtwStats st;
    const double t_ddtw = MedianSecondsOf(repeat, [&] {
      st = DtwStats();
      DdtwDistance(SeqView{a.seq.features.data(), a.seq.num_frames, a.seq.dims},
                   SeqView{b.seq.features.data(), b.seq.num_frames, b.seq.dims},
                   dtw, &ds, std::numeric_limits<float>::infinity(), &st);
    });
    char name[32];
    std::snprintf(name, sizeof(name), "(%d,%d)", na, nb);
    std::printf(
        "%-11s %5d %5d %12.4f %12.4f %12.3f %9.0fx %9.1fx %12lld %12lld "
        "%12lld\n",
        name, a.num_intervals(), b.num_intervals(), t_two * 1e3, t_ddki * 1e3,
        t_ddtw * 1e3, t_ddtw / t_two, t_ddki / t_two,
        static_cast<long long>(two.cells), static_cast<long long>(ddki.cells),
        static_cast<long long>(st.cells));
    std::fflush(stdout);
    const char* methods[] = {"two-level", "dd-ki", "ddtw"};
    const double times[] = {t_two, t_ddki, t_ddtw};
    const double cells[] = {static_cast<double>(two.cells),
                            static_cast<double>(ddki.cells),
                            static_cast<double>(st.cells)};
    for (int k = 0; k < 3; ++k) {
      JsonLine()
          .Str("workload", "match")
          .Str("method", methods[k])
          .Num("frames_a", na)
          .Num("frames_b", nb)
          .Num("intervals_a", a.num_intervals())
          .Num("intervals_b", b.num_intervals())
          .Num("median_ms", times[k] * 1e3)
          .Num("cells", cells[k])
          .Num("ratio_vs_two_level", times[k] / t_two)
          .Write(ctx);
    }
  }
  return kExitOk;
}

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
    f->AddInt("seed", &seed, "file order shuffle seed");
    f->AddInt("repeat", &repeat, "timed searches per query (median of each)");
    f->AddInt("exhaustive-threads", &exhaustive_threads,
              "threads running the exhaustive ground truth (0 = skip recall)");
    f->AddBool("diagnose", &diagnose,
               "split the recall loss: exhaustive top hits never among the "
               "candidates vs candidates ranked out (untimed extra searches)");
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

// Builds and (optionally) queries every size for one feature set.
int RunScale(BenchContext* ctx, const char* workload, const ScaleFlags& sf,
             const DatabaseOptions& options,
             const std::vector<MethodSpec>& methods, const Corpus& corpus,
             bool run_queries, bool print_header) {
  const std::vector<int> pool =
      QueryPool(corpus, sf.queries, sf.query_frames);  // <= queries files
  const std::vector<Entry> order = EntryOrder(corpus, pool);
  // Targets -> entry counts.
  std::vector<std::pair<std::string, int>> targets;  // label, entries
  for (const std::string& s : SplitList(sf.sizes)) {
    int64_t want = s == "all" ? corpus.source_frames : std::atoll(s.c_str());
    int64_t sum = 0;
    int k = 0;
    while (k < static_cast<int>(order.size()) && sum < want)
      sum += EntryFrames(corpus, order[k++]);
    if (s == "all") k = static_cast<int>(corpus.files.size());
    targets.emplace_back(s, k);
  }
  const char* fs = FeatureSetName(options.normalize.feature_set);
  QuerySet queries;
  if (run_queries)
    queries = MakeQueries(corpus, pool, sf.queries, sf.query_frames, options);
  if (print_header) {
    std::printf(
        "%s: feature set %s at %.0f Hz, tau %.3g, %d pre-compute threads, "
        "max_leaves %d, top %d\n",
        workload, fs, options.normalize.fps, options.ki.tau, sf.threads,
        sf.options.max_leaves, sf.options.top_k);
    if (run_queries) {
      std::printf(
          "queries: %zu x %d source frames cut from %zu real files of >= %d "
          "frames (own file excluded by name), analysis median %.2f ms\n",
          queries.motions.size(), sf.query_frames, pool.size(), sf.query_frames,
          Median(queries.analyze_ms));
    }
    std::printf("%9s %9s %8s %6s %9s %9s %8s %8s %8s %9s %9s\n", "src_frames",
                "feat_frm", "motions", "varnts", "precmp_s", "normlz_ts",
                "ki_ts", "gs_ts", "idx_gs_s", "idx_ki_s", "rss_MiB");
  }
  std::vector<AnalyzedMotion> analysed;
  std::vector<MotionInfo> infos;
  AnalysisTimes times;
  double precompute_wall = 0;
  struct QueryRow {
    std::string size_label;
    int64_t src = 0, feat = 0;
    std::string method;
    double median_ms = 0, p90_ms = 0, cells = 0, recall = 0, exh_ms = 0;
    double cand_motions = 0;
    // Distance view of the same hits (core/recall.h): epsilon-recall, the
    // share of the method's top hits whose exhaustive distance is within
    // 1 % / 5 % of the exhaustive k-th best, and the median over queries of
    // (k-th smallest exhaustive distance among the method's hits) /
    // (exhaustive k-th best).
    double recall_eps1 = 0, recall_eps5 = 0, kth_ratio = 0;
  };
  std::vector<QueryRow> qrows;
  for (const auto& [label, count] : targets) {
    // Pre-compute only the entries new at this size (sizes are prefixes).
    const int have = static_cast<int>(analysed.size());
    if (count > have) {
      analysed.resize(count);
      infos.resize(count);
      std::vector<AnalysisTimes> per(count - have);
      const double t0 = NowSeconds();
      ParallelFor(count - have, sf.threads, [&](int k) {
        const Entry& e = order[have + k];
        const BodyMotion body = EntryBody(corpus, e);
        analysed[have + k] = AnalyzeMotion(body, options, &per[k]);
        MotionInfo& info = infos[have + k];
        info.name = EntryName(corpus, e);
        info.label = corpus.files[e.file].input.label;
        info.source_fps = body.fps;
        info.source_frames = body.num_frames;
      });
      precompute_wall += NowSeconds() - t0;
      for (const AnalysisTimes& t : per) times.Add(t);
    }
    int64_t src = 0, feat = 0;
    int variants = 0;
    for (int k = 0; k < count; ++k) {
      src += infos[k].source_frames;
      feat += analysed[k].seq.num_frames;
      variants += order[k].variant != 0;
    }
    // Indexes: segments (KI+GS, GS-only) and intervals (KI-only).
    bool want_seg = false, want_ki = false;
    for (const MethodSpec& m : methods) {
      (m.unit == DatabaseOptions::IndexUnit::kSegments ? want_seg : want_ki) =
          true;
    }
    double idx_seg = NAN, idx_ki = NAN;
    double rss_after = 0;
    std::vector<std::vector<int>> exh_top(queries.motions.size());
    std::vector<std::vector<float>> exh_dist(queries.motions.size());
    std::vector<double> exh_ms(queries.motions.size(), 0);
    bool have_exh = false;
    for (int u = 0; u < 2; ++u) {
      const auto unit = u == 0 ? DatabaseOptions::IndexUnit::kSegments
                               : DatabaseOptions::IndexUnit::kIntervals;
      if ((u == 0 && !want_seg) || (u == 1 && !want_ki)) continue;
      DatabaseOptions o = options;
      o.index_unit = unit;
      Database db(o);
      for (int k = 0; k < count; ++k) db.Add(infos[k], analysed[k]);
      const double t0 = NowSeconds();
      if (Status s = db.BuildIndex(); !s.ok()) {
        std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
        return kExitBadInput;
      }
      (u == 0 ? idx_seg : idx_ki) = NowSeconds() - t0;
      rss_after = std::max(rss_after, CurrentRssMiB());
      if (!run_queries) continue;
      const SearchOptions& base = sf.options;
      if (!have_exh && sf.exhaustive_threads > 0) {
        have_exh = true;
        ParallelFor(
            static_cast<int>(queries.motions.size()), sf.exhaustive_threads,
            [&](int q) {
              SearchOptions so = base;
              so.method = SearchMethod::kExhaustive;
              so.exclude_name = queries.names[q];
              SearchStats st;
              const double t1 = NowSeconds();
              for (const Hit& h : db.Search(queries.motions[q], so, &st)) {
                exh_top[q].push_back(h.motion);
                exh_dist[q].push_back(h.distance);
              }
              exh_ms[q] = (NowSeconds() - t1) * 1e3;
            });
      }
      for (const MethodSpec& m : methods) {
        if (m.unit != unit) continue;
        QueryRow row;
        row.size_label = label;
        row.src = src;
        row.feat = feat;
        row.method = m.name;
        std::vector<double> ms, cells, cand;
        double recall = 0, eps1 = 0, eps5 = 0;
        std::vector<double> ratios;
        int64_t lost_candidates = 0, lost_ranking = 0, exh_hits = 0;
        for (size_t q = 0; q < queries.motions.size(); ++q) {
          SearchOptions so = base;
          so.match_intervals = m.match_intervals;
          so.exclude_name = queries.names[q];
          std::vector<Hit> hits;
          SearchStats st;
          std::vector<double> reps;
          for (int r = 0; r < std::max(1, sf.repeat); ++r) {
            st = SearchStats();
            const double t1 = NowSeconds();
            hits = db.Search(queries.motions[q], so, &st);
            reps.push_back((NowSeconds() - t1) * 1e3);
          }
          ms.push_back(Median(reps));
          cells.push_back(static_cast<double>(st.cells));
          cand.push_back(st.candidate_motions);
          if (have_exh && !exh_top[q].empty()) {
            int common = 0;
            for (int id : exh_top[q]) {
              for (const Hit& h : hits) common += h.motion == id;
            }
            recall += static_cast<double>(common) / exh_top[q].size();
            // Exhaustive distance of each returned motion (one subsequence
            // DTW over its frames, as SearchExhaustive scores it).
            {
              DtwOptions dtw;
              dtw.warp_penalty = so.match.frame_warp_penalty;
              DtwScratch ds;
              const AnalyzedMotion& qm = queries.motions[q];
              const SeqView qv{qm.seq.features.data(), qm.seq.num_frames,
                               qm.seq.dims};
              std::vector<float> got;
              for (const Hit& h : hits) {
                const MotionView mv = db.motion(h.motion);
                const SubsequenceMatch sm = BestSubsequence(
                    qv, SeqView{mv.features.data(), mv.num_frames, mv.dims},
                    dtw, &ds, std::numeric_limits<float>::infinity(), nullptr);
                got.push_back(sm.distance / qv.length);
              }
              std::sort(got.begin(), got.end());
              const float kth = exh_dist[q].back();
              const int k = static_cast<int>(exh_top[q].size());
              eps1 += EpsilonRecall(got, kth, k, 0.01);
              eps5 += EpsilonRecall(got, kth, k, 0.05);
              if (got.size() >= exh_dist[q].size()) {
                ratios.push_back(got[exh_dist[q].size() - 1] /
                                 std::max(1e-12f, kth));
              }
            }
            if (sf.diagnose) {
              // Every candidate motion: the search keeps one hit per motion.
              SearchOptions all = so;
              all.top_k = 1 << 30;
              all.refine_top = 0;
              std::vector<char> is_cand(db.num_motions(), 0);
              for (const Hit& h : db.Search(queries.motions[q], all, nullptr)) {
                is_cand[h.motion] = 1;
              }
              std::printf(
                  "  q%zu %s: %d frames, %zu segments, %d intervals, %zu hits, "
                  "exhaustive top:",
                  q, queries.names[q].c_str(),
                  queries.motions[q].seq.num_frames,
                  queries.motions[q].segments.size(),
                  queries.motions[q].num_intervals(), hits.size());
              for (size_t k = 0; k < exh_top[q].size(); ++k) {
                const int id = exh_top[q][k];
                bool returned = false;
                for (const Hit& h : hits) returned |= h.motion == id;
                std::printf(" %.3f%s", exh_dist[q][k],
                            returned      ? ""
                            : is_cand[id] ? "r"
                                          : "c");
              }
              std::printf("\n");
              for (size_t k = 0; k < exh_top[q].size(); ++k) {
                const int id = exh_top[q][k];
                bool returned = false;
                for (const Hit& h : hits) returned |= h.motion == id;
                if (returned) continue;
                std::printf("    %s %.3f %s: %d feature frames, %zu segments\n",
                            is_cand[id] ? "ranked out" : "not found",
                            exh_dist[q][k], db.info(id).name.c_str(),
                            db.motion(id).num_frames,
                            db.motion(id).segments.size());
              }
              for (int id : exh_top[q]) {
                bool returned = false;
                for (const Hit& h : hits) returned |= h.motion == id;
                ++exh_hits;
                if (returned) continue;
                ++(is_cand[id] ? lost_ranking : lost_candidates);
              }
            }
          }
        }
        if (sf.diagnose && exh_hits > 0) {
          std::printf(
              "diagnose %s %s: of %lld exhaustive top hits, %lld never "
              "candidates (%.3f), %lld candidates ranked out (%.3f)\n",
              label.c_str(), m.name.c_str(), static_cast<long long>(exh_hits),
              static_cast<long long>(lost_candidates),
              static_cast<double>(lost_candidates) / exh_hits,
              static_cast<long long>(lost_ranking),
              static_cast<double>(lost_ranking) / exh_hits);
        }
        row.median_ms = Median(ms);
        std::sort(ms.begin(), ms.end());
        row.p90_ms =
            ms.empty() ? 0 : ms[std::min(ms.size() - 1, ms.size() * 9 / 10)];
        row.cells = Median(cells);
        row.cand_motions = Median(cand);
        row.recall = have_exh
                         ? recall / std::max<size_t>(1, queries.motions.size())
                         : NAN;
        row.recall_eps1 =
            have_exh ? eps1 / std::max<size_t>(1, queries.motions.size()) : NAN;
        row.recall_eps5 =
            have_exh ? eps5 / std::max<size_t>(1, queries.motions.size()) : NAN;
        row.kth_ratio = have_exh && !ratios.empty() ? Median(ratios) : NAN;
        row.exh_ms = have_exh ? Median(exh_ms) : NAN;
        qrows.push_back(row);
        JsonLine()
            .Str("workload", workload)
            .Str("table", "query")
            .Str("method", m.name)
            .Str("feature_set", fs)
            .Num("db_frames", static_cast<double>(src))
            .Num("db_feature_frames", static_cast<double>(feat))
            .Num("queries", static_cast<double>(queries.motions.size()))
            .Num("median_ms", row.median_ms)
            .Num("p90_ms", row.p90_ms)
            .Num("cells_per_query", row.cells)
            .Num("candidate_motions", row.cand_motions)
            .Num("recall10", row.recall)
            .Num("recall10_eps1", row.recall_eps1)
            .Num("recall10_eps5", row.recall_eps5)
            .Num("kth_distance_ratio", row.kth_ratio)
            .Num("exhaustive_median_ms", row.exh_ms)
            .Num("exh_med_ms", row.exh_ms)
            .Num("speedup_vs_exhaustive", row.exh_ms / row.median_ms)
            .Write(ctx);
      }
    }
    std::printf(
        "%9lld %9lld %8d %6d %9.2f %9.2f %8.2f %8.2f %8.3f %9.3f %9.0f\n",
        static_cast<long long>(src), static_cast<long long>(feat), count,
        variants, precompute_wall, times.normalize, times.ki, times.gaussian,
        idx_seg, idx_ki, std::max(rss_after, PeakRssMiB()));
    std::fflush(stdout);
    JsonLine()
        .Str("workload", workload)
        .Str("table", "build")
        .Str("feature_set", fs)
        .Num("db_frames", static_cast<double>(src))
        .Num("db_feature_frames", static_cast<double>(feat))
        .Num("motions", count)
        .Num("variants", variants)
        .Num("threads", sf.threads)
        .Num("precompute_s", precompute_wall)
        .Num("normalize_thread_s", times.normalize)
        .Num("ki_thread_s", times.ki)
        .Num("gaussian_thread_s", times.gaussian)
        .Num("summaries_thread_s", times.summaries)
        .Num("index_segments_s", idx_seg)
        .Num("index_intervals_s", idx_ki)
        .Num("peak_rss_mib", PeakRssMiB())
        .Write(ctx);
  }
  if (run_queries) {
    std::printf("%9s %9s %-7s %10s %9s %12s %8s %9s %9s %9s %9s %11s\n",
                "src_frames", "feat_frm", "method", "median_ms", "p90_ms",
                "cells/query", "cand_mot", "recall10", "rec10@1%", "rec10@5%",
                "d10_ratio", "exh_med_ms");
    for (const QueryRow& r : qrows) {
      std::printf(
          "%9lld %9lld %-7s %10.3f %9.3f %12.0f %8.0f %9.3f %9.3f %9.3f "
          "%9.4f %11.1f\n",
          static_cast<long long>(r.src), static_cast<long long>(r.feat),
          r.method.c_str(), r.median_ms, r.p90_ms, r.cells, r.cand_motions,
          r.recall, r.recall_eps1, r.recall_eps5, r.kth_ratio, r.exh_ms);
    }
  }
  std::fflush(stdout);
  return kExitOk;
}

int RunScaleWorkload(BenchContext* ctx, const char* workload, bool queries,
                     bool per_feature_set) {
  Flags flags(
      std::string("kinematch bench ") + workload + " [options]",
      "Tables 2/3 at several database sizes (see tools/bench_retrieval.cc).");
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
  std::vector<MethodSpec> methods;
  for (const std::string& m : SplitList(sf.methods)) {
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
  std::vector<std::string> sets = SplitList(sf.feature_sets);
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
      "variants:  past the real data, every file mirrored (#mirror), then "
      "speed 0.8 (#speed0.8), then 1.25 (#speed1.25); query files never "
      "varied\n");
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

}  // namespace

int BenchBuild(BenchContext* ctx) {
  return RunScaleWorkload(ctx, "build", false, false);
}
int BenchQuery(BenchContext* ctx) {
  return RunScaleWorkload(ctx, "query", true, false);
}
int BenchFeatures(BenchContext* ctx) {
  return RunScaleWorkload(ctx, "features", true, true);
}

// --- quality -----------------------------------------------------------------

int BenchQuality(BenchContext* ctx) {
  Flags flags(
      "kinematch bench quality [options]",
      "`kinematch eval --json` for every feature set x protocol, as one "
      "table (same code and protocols as eval).");
  std::string root = DefaultDataRoot(), sets = "F15,F30,F39,all",
              protocols = "hdm05-xsubject,bandai2-content";
  int limit = 20;
  flags.AddString("root", &root, "data root (unpacked)");
  flags.AddString("feature-sets", &sets, "comma-separated");
  flags.AddString("protocols", &protocols, "comma-separated eval protocols");
  flags.AddInt("limit", &limit, "queries per fold (0 = all)");
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  std::printf(
      "quality: kinematch eval --root %s --limit %d --json, per protocol "
      "x feature set\n",
      root.c_str(), limit);
  std::printf("%-16s %-4s %-11s %7s %6s %6s %6s %9s %14s %10s\n", "protocol",
              "set", "method", "queries", "P@1", "P@5", "mAP", "recall10",
              "cells/query", "median_ms");
  for (const std::string& protocol : SplitList(protocols)) {
    for (const std::string& set : SplitList(sets)) {
      std::fflush(stdout);
      std::FILE* tmp = std::tmpfile();
      const int saved = dup(1);
      dup2(fileno(tmp), 1);
      const int rc =
          RunEval({"--protocol", protocol, "--root", root, "--feature-set", set,
                   "--limit", std::to_string(limit), "--json"});
      std::fflush(stdout);
      dup2(saved, 1);
      close(saved);
      if (rc != kExitOk) {
        std::fclose(tmp);
        return rc;
      }
      std::rewind(tmp);
      char line[4096];
      while (std::fgets(line, sizeof(line), tmp)) {
        auto field = [&](const char* key) -> std::string {
          const std::string k = std::string("\"") + key + "\":";
          const char* p = std::strstr(line, k.c_str());
          if (!p) return "";
          p += k.size();
          const char* e = p;
          while (*e && *e != ',' && *e != '}') ++e;
          std::string v(p, e);
          if (!v.empty() && v.front() == '"') v = v.substr(1, v.size() - 2);
          return v;
        };
        std::string recall = field("recall10");
        std::printf(
            "%-16s %-4s %-11s %7s %6.3f %6.3f %6.3f %9s %14s %10s\n",
            protocol.c_str(), set.c_str(), field("method").c_str(),
            field("queries").c_str(), std::atof(field("p1").c_str()),
            std::atof(field("p5").c_str()), std::atof(field("map").c_str()),
            recall == "null" ? "-" : recall.substr(0, 5).c_str(),
            field("cells_per_query").c_str(), field("median_ms").c_str());
        if (ctx->json) {
          std::string l(line);
          while (!l.empty() && (l.back() == '\n' || l.back() == '}'))
            l.pop_back();
          std::fprintf(ctx->json,
                       "{\"workload\":\"quality\",%s,\"limit\":%d}\n",
                       l.c_str() + 1, limit);
          std::fflush(ctx->json);
        }
      }
      std::fclose(tmp);
      std::fflush(stdout);
    }
  }
  return kExitOk;
}

}  // namespace kinematch::tools
