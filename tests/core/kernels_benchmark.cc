// tests/core/kernels_benchmark.cc: micro-benchmarks of the hot kernels.
//
// BM_Dtw / BM_Ddtw: full and banded DTW of two random-walk sequences of the
// given length (F15-like 45 channels would be heavier; 3 channels shows the
// recurrence itself). Counters: cells/s ("distance cells computed").
// BM_Subsequence: a 60-frame query over the given series length.
// BM_ClipDtw: ClipDtwDistance of an 800-frame query against a clip of the
// given length, 19 channels (F15's feature frames), run to the end (the
// short-clip stage's DTW); counter: cells/s.
// BM_Level1Cells / BM_Level1Block: the level-1 cell costs of a 48-interval
// query against a candidate of the given intervals, 98 floats a row (F15's
// [derivative, mean] width), one SquaredL2 per cell against
// SquaredL2Block's rows (the build this CPU takes); counter: cells/s.
// BM_TreeSearch: best-first search of a 100k-point, 16-D tree, max_leaves as
// the argument; counter: candidate points per query.
// BM_LiveFrame: one 120 Hz frame of a real HDM05 clip (looped) through a
// LiveAnalyzer with a 4 s window: normalisation, resampling to 30 Hz,
// kinetic intervals (closed-form plane fits, LM only when the seed is not
// provably optimal) and Gaussian segments; counter: frames/s.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <random>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/ddtw.h"
#include "core/distance.h"
#include "core/kmeans_tree.h"
#include "core/live_analyzer.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

std::vector<float> Walk(int n, int d, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> step(0.0f, 1.0f);
  std::vector<float> x(static_cast<size_t>(n) * d);
  for (int k = 0; k < d; ++k) {
    float v = 0;
    for (int i = 0; i < n; ++i)
      x[static_cast<size_t>(i) * d + k] = v += step(rng);
  }
  return x;
}

void RunDtw(benchmark::State& state, bool derivative, double band) {
  const int n = static_cast<int>(state.range(0));
  const int d = 3;
  // Several prepared pairs, cycled, so the branch predictor cannot learn one.
  std::vector<std::vector<float>> seqs;
  for (uint32_t s = 0; s < 8; ++s) seqs.push_back(Walk(n, d, s));
  DtwOptions o;
  o.band_fraction = band;
  DtwScratch scratch;
  DtwStats stats;
  size_t i = 0;
  for (auto _ : state) {
    const SeqView a{seqs[i % 8].data(), n, d};
    const SeqView b{seqs[(i + 1) % 8].data(), n, d};
    const float r = derivative ? DdtwDistance(a, b, o, &scratch, 1e30f, &stats)
                               : DtwDistance(a, b, o, &scratch, 1e30f, &stats);
    benchmark::DoNotOptimize(r);
    ++i;
  }
  state.counters["cells/s"] = benchmark::Counter(
      static_cast<double>(stats.cells), benchmark::Counter::kIsRate);
}

void BM_Dtw(benchmark::State& state) { RunDtw(state, false, -1); }
void BM_DtwBand20(benchmark::State& state) { RunDtw(state, false, 0.2); }
void BM_Ddtw(benchmark::State& state) { RunDtw(state, true, -1); }
BENCHMARK(BM_Dtw)->Arg(500)->Arg(1000)->Arg(2000);
BENCHMARK(BM_DtwBand20)->Arg(500)->Arg(1000)->Arg(2000);
BENCHMARK(BM_Ddtw)->Arg(500)->Arg(1000)->Arg(2000);

void BM_Subsequence(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const std::vector<float> q = Walk(60, 3, 100);
  const std::vector<float> s = Walk(n, 3, 101);
  DtwScratch scratch;
  DtwStats stats;
  for (auto _ : state) {
    const SubsequenceMatch m =
        BestSubsequence(SeqView{q.data(), 60, 3}, SeqView{s.data(), n, 3},
                        DtwOptions(), &scratch, 1e30f, &stats);
    benchmark::DoNotOptimize(m);
  }
  state.counters["cells/s"] = benchmark::Counter(
      static_cast<double>(stats.cells), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Subsequence)->Arg(2000)->Arg(10000);

void BM_ClipDtw(benchmark::State& state) {
  const int m = static_cast<int>(state.range(0)), n = 800, d = 19;
  const std::vector<float> q = Walk(n, d, 102);
  const std::vector<float> c = Walk(m, d, 103);
  DtwScratch scratch;
  int64_t cells = 0;
  for (auto _ : state) {
    const float r =
        ClipDtwDistance(SeqView{q.data(), n, d}, SeqView{c.data(), m, d}, 0.05f,
                        1e30f, &scratch, &cells);
    benchmark::DoNotOptimize(r);
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(cells),
                                                 benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ClipDtw)->Arg(40)->Arg(200);

void RunLevel1(benchmark::State& state, bool block) {
  const int m = 48, n = static_cast<int>(state.range(0)), w = 98;
  const int np = (n + kL2BlockColumns - 1) / kL2BlockColumns * kL2BlockColumns;
  const std::vector<float> x = Walk(m, w, 1), y = Walk(n, w, 2);
  std::vector<float> yt(static_cast<size_t>(w) * np, 0.0f);
  for (int j = 0; j < n; ++j) {
    for (int k = 0; k < w; ++k) {
      yt[static_cast<size_t>(k) * np + j] = y[static_cast<size_t>(j) * w + k];
    }
  }
  std::vector<float> out(static_cast<size_t>(m) * np);
  for (auto _ : state) {
    if (block) {
      for (int i = 0; i < m; i += kL2BlockRows) {
        SquaredL2Block(x.data() + static_cast<size_t>(i) * w,
                       std::min(kL2BlockRows, m - i), yt.data(), np, w,
                       out.data() + static_cast<size_t>(i) * np);
      }
    } else {
      for (int i = 0; i < m; ++i) {
        for (int j = 0; j < n; ++j) {
          out[static_cast<size_t>(i) * np + j] =
              SquaredL2(x.data() + static_cast<size_t>(i) * w,
                        y.data() + static_cast<size_t>(j) * w, w);
        }
      }
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.counters["cells/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * m * n,
                         benchmark::Counter::kIsRate);
}
void BM_Level1Cells(benchmark::State& state) { RunLevel1(state, false); }
void BM_Level1Block(benchmark::State& state) { RunLevel1(state, true); }
BENCHMARK(BM_Level1Cells)->Arg(8)->Arg(40)->Arg(200);
BENCHMARK(BM_Level1Block)->Arg(8)->Arg(40)->Arg(200);

void BM_TreeSearch(benchmark::State& state) {
  const int n = 100000, d = 16;
  static KMeansTree* tree = [] {
    auto* t = new KMeansTree();
    const std::vector<float> x = Walk(n, d, 7);
    (void)t->Build(x.data(), n, d, KMeansTreeOptions(), nullptr);
    return t;
  }();
  const std::vector<float> queries = Walk(256, d, 8);
  const int max_leaves = static_cast<int>(state.range(0));
  std::vector<TreeNeighbor> out;
  TreeSearchStats stats;
  size_t i = 0;
  for (auto _ : state) {
    tree->SearchKnn(queries.data() + (i % 256) * d, 10, max_leaves, &out,
                    &stats);
    benchmark::DoNotOptimize(out.data());
    ++i;
  }
  state.counters["points/query"] =
      static_cast<double>(stats.point_distances) / std::max<size_t>(1, i);
}
BENCHMARK(BM_TreeSearch)->Arg(1)->Arg(8)->Arg(32);

void BM_LiveFrame(benchmark::State& state) {
  const std::string path = testing::DataPath(
      "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc");
  StatusOr<Motion> m = LoadMotionFile(path);
  if (!m.ok()) {
    state.SkipWithError(m.status().ToString().c_str());
    return;
  }
  StatusOr<std::vector<int>> map = MapToBody(m->skeleton);
  if (!map.ok()) {
    state.SkipWithError(map.status().ToString().c_str());
    return;
  }
  const BodyMotion body = ExtractBody(*m, *map);
  LiveAnalyzerOptions options;
  options.window_seconds = 4.0;
  LiveAnalyzer live(options, body.fps);
  const size_t stride = kBodyJointCount * 3;
  int f = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(live.AddFrame(body.positions.data() + f * stride));
    if (++f == body.num_frames) f = 0;
  }
  state.counters["frames/s"] = benchmark::Counter(
      static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LiveFrame);

}  // namespace
}  // namespace kinematch

BENCHMARK_MAIN();
