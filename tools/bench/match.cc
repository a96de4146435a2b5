// tools/bench/match.cc: `kinematch bench match`, the paper's Table 1.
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

namespace {

// Two recordings of at least `longest` frames, CMU iclone first. No single
// take is that long in the data (CMU iclone takes are <= 1376 frames), so a
// recording is one CMU subject's takes concatenated in file order (same rig,
// same 60 Hz): the seams are pose jumps, which matters for timing no more
// than any other frame. Fewer than two when the data has none.
Status LoadRecordings(const std::string& root, int longest,
                      std::vector<std::pair<std::string, BodyMotion>>* recs) {
  std::vector<InputFile> inputs;
  if (Status s = CollectInputs({root + "/splits/bench.csv"}, root, &inputs);
      !s.ok()) {
    return s;
  }
  std::stable_partition(inputs.begin(), inputs.end(), [](const InputFile& f) {
    return f.name.find("cmu-iclone") != std::string::npos;
  });
  std::map<std::string, std::vector<const InputFile*>> by_dir;
  std::vector<std::string> dirs;
  for (const InputFile& f : inputs) {
    const std::string dir = f.name.substr(0, f.name.rfind('/'));
    if (!by_dir.count(dir)) dirs.push_back(dir);
    by_dir[dir].push_back(&f);
  }
  for (const std::string& dir : dirs) {
    if (recs->size() == 2) break;
    BodyMotion cat;
    std::string first, last;
    for (const InputFile* f : by_dir[dir]) {
      if (cat.num_frames >= longest) break;
      StatusOr<LoadedBody> b = LoadBody(f->path, kDefaultAmcFps);
      if (!b.ok() || (cat.num_frames > 0 && b->body.fps != cat.fps)) continue;
      cat.fps = b->body.fps;
      cat.num_frames += b->body.num_frames;
      cat.positions.insert(cat.positions.end(), b->body.positions.begin(),
                           b->body.positions.end());
      if (first.empty()) first = f->name;
      last = f->name.substr(f->name.rfind('/') + 1);
    }
    if (cat.num_frames >= longest)
      recs->emplace_back(first + ".." + last, std::move(cat));
  }
  return Status::Ok();
}

// One row of the match table: one pair, the three methods.
struct MatchPairRow {
  int frames_a = 0, frames_b = 0;
  int intervals_a = 0, intervals_b = 0;
  double seconds[3] = {0, 0, 0};  // two-level, dd-ki, ddtw (median)
  int64_t cells[3] = {0, 0, 0};
};
constexpr const char* kMatchMethods[] = {"two-level", "dd-ki", "ddtw"};

// Times the three methods on the first na and nb frames of a and b.
MatchPairRow MeasurePair(const BodyMotion& a_body, const BodyMotion& b_body,
                         int na, int nb, const DatabaseOptions& options,
                         int repeat) {
  const AnalyzedMotion a = AnalyzeMotion(CropBody(a_body, 0, na), options);
  const AnalyzedMotion b = AnalyzeMotion(CropBody(b_body, 0, nb), options);
  MatchPairRow row;
  row.frames_a = na;
  row.frames_b = nb;
  row.intervals_a = a.num_intervals();
  row.intervals_b = b.num_intervals();
  const TwoLevelOptions tl = TwoLevelOptions::Paper();
  TwoLevelScratch tls;
  const IntervalView va = AllIntervalsOf(a);
  const IntervalView vb = AllIntervalsOf(b);
  TwoLevelResult two;
  // Two-level takes microseconds: time batches so the clock resolves it.
  const int batch = 50;
  row.seconds[0] = MedianSecondsOf(repeat,
                                   [&] {
                                     for (int k = 0; k < batch; ++k)
                                       two = MatchTwoLevel(va, vb, tl, &tls);
                                   }) /
                   batch;
  DtwScratch ds;
  DdtwOnIntervalsResult ddki;
  row.seconds[1] = MedianSecondsOf(
      repeat, [&] { ddki = MatchDdtwOnIntervals(va, vb, &tls, &ds); });
  DtwOptions dtw;
  dtw.normalization = DtwNormalization::kSumOfLengths;
  DtwStats st;
  row.seconds[2] = MedianSecondsOf(repeat, [&] {
    st = DtwStats();
    DdtwDistance(SeqView{a.seq.features.data(), a.seq.num_frames, a.seq.dims},
                 SeqView{b.seq.features.data(), b.seq.num_frames, b.seq.dims},
                 dtw, &ds, std::numeric_limits<float>::infinity(), &st);
  });
  row.cells[0] = two.cells;
  row.cells[1] = ddki.cells;
  row.cells[2] = st.cells;
  return row;
}

// Prints the row and writes one --json line per method.
void ReportMatchRow(BenchContext* ctx, const MatchPairRow& r) {
  const double* t = r.seconds;
  char name[32];
  std::snprintf(name, sizeof(name), "(%d,%d)", r.frames_a, r.frames_b);
  std::printf(
      "%-11s %5d %5d %12.4f %12.4f %12.3f %9.0fx %9.1fx %12lld %12lld "
      "%12lld\n",
      name, r.intervals_a, r.intervals_b, t[0] * 1e3, t[1] * 1e3, t[2] * 1e3,
      t[2] / t[0], t[1] / t[0], static_cast<long long>(r.cells[0]),
      static_cast<long long>(r.cells[1]), static_cast<long long>(r.cells[2]));
  std::fflush(stdout);
  for (int k = 0; k < 3; ++k) {
    WriteJsonLine(ctx, Json{{"workload", "match"},
                            {"method", kMatchMethods[k]},
                            {"frames_a", r.frames_a},
                            {"frames_b", r.frames_b},
                            {"intervals_a", r.intervals_a},
                            {"intervals_b", r.intervals_b},
                            {"median_ms", JsonNumber(t[k] * 1e3)},
                            {"cells", r.cells[k]},
                            {"ratio_vs_two_level", JsonNumber(t[k] / t[0])}});
  }
}

}  // namespace

int BenchMatch(BenchContext* ctx) {
  Flags flags("kinematch bench match [options]",
              "Table 1: matching time of two-level, DD_msm+DD_msi and full "
              "DDTW on pairs of real recordings at their native rate.");
  std::string root = DefaultDataRoot(),
              pairs_list = "500x500,500x1000,1000x1000,1000x2000,2000x2000";
  int repeat = 5;
  AnalysisFlags analysis;
  analysis.options.normalize.fps = 0;  // native rate
  // As `kinematch match`: the paper's intervals, closed by tau only (the
  // retrieval cap is --interval-max-seconds 0.333).
  analysis.options.interval_max_seconds = 0;
  flags.AddString("root", &root, "data root (unpacked)");
  flags.AddString("pairs", &pairs_list, "AxB frame counts, comma-separated");
  flags.AddInt("repeat", &repeat, "timed runs per method (median)");
  analysis.Register(&flags);
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  std::vector<std::pair<int, int>> pairs;
  int longest = 0;
  for (const std::string& p : SplitComma(pairs_list)) {
    const size_t x = p.find('x');
    if (x == std::string::npos)
      return flags.UsageError("--pairs: AxB, got " + p);
    pairs.emplace_back(std::atoi(p.c_str()), std::atoi(p.c_str() + x + 1));
    longest = std::max({longest, pairs.back().first, pairs.back().second});
  }
  std::vector<std::pair<std::string, BodyMotion>> recs;
  if (Status s = LoadRecordings(root, longest, &recs); !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return kExitBadInput;
  }
  if (recs.size() < 2) {
    std::fprintf(stderr, "error: need two recordings of >= %d frames\n",
                 longest);
    return kExitBadInput;
  }
  DatabaseOptions options;
  if (analysis.options.normalize.fps == 0)
    analysis.options.normalize.fps = recs[0].second.fps;
  if (std::string e = analysis.ToOptions(&options); !e.empty())
    return flags.UsageError(e);
  const int cap_frames = EffectiveKiOptions(options).max_frames;
  std::printf(
      "match: A = %s, B = %s (%.0f Hz native, features at %.0f Hz, %s, "
      "interval cap %d frames), median of %d\n",
      recs[0].first.c_str(), recs[1].first.c_str(), recs[0].second.fps,
      options.normalize.fps, EnumName(options.normalize.feature_set),
      cap_frames, repeat);
  std::printf("%-11s %5s %5s %12s %12s %12s %10s %10s %12s %12s %12s\n", "pair",
              "KI_a", "KI_b", "two-lvl_ms", "dd-ki_ms", "ddtw_ms", "ddtw/2lvl",
              "ddki/2lvl", "cells_2lvl", "cells_ddki", "cells_ddtw");
  for (const auto& [na, nb] : pairs) {
    ReportMatchRow(ctx, MeasurePair(recs[0].second, recs[1].second, na, nb,
                                    options, repeat));
  }
  return kExitOk;
}

}  // namespace kinematch::tools
