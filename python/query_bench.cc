// python/query_bench.cc: the in-process C++ search that
// tools/scripts/bench_python.py compares Python's Index.query with.
//
//   kinematch_query_bench --index INDEX [--repeat R] [--method M]
//       [--match MODE] [--top K] QUERY...
//
// Loads the index as `kinematch query` does, reads each query onto the body
// (LoadBody, outside the timing), then times R times per query exactly what
// `kinematch query` times: AnalyzeMotion + Database::Search. Prints one JSON
// object per query: {"query": path, "median_s": ..., "min_s": ...,
// "hits": N}.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "adapters/index_file.h"
#include "core/analysis.h"
#include "core/database.h"
#include "core/search.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/search_flags.h"

int main(int argc, char** argv) {
  using namespace kinematch;
  using namespace kinematch::tools;
  Flags flags("kinematch_query_bench --index INDEX [options] QUERY...",
              "Times AnalyzeMotion + Search per query, in process.");
  std::string index;
  int repeat = 15;
  double amc_fps = 120;
  SearchFlags search;
  flags.AddString("index", &index, "index file");
  flags.AddInt("repeat", &repeat, "timed runs per query");
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC queries");
  search.Register(&flags);
  if (int rc = flags.Parse(std::vector<std::string>(argv + 1, argv + argc));
      rc >= 0) {
    return rc;
  }
  if (index.empty() || flags.positional().empty() || repeat < 1) {
    return flags.UsageError("--index, --repeat >= 1 and a QUERY are needed");
  }
  SearchOptions so;
  if (std::string e = search.ToOptions(&so); !e.empty()) {
    return flags.UsageError(e);
  }
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(index);
  if (!db.ok()) {
    std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
    return kExitBadInput;
  }
  for (const std::string& path : flags.positional()) {
    StatusOr<LoadedBody> q = LoadBody(path, amc_fps);
    if (!q.ok()) {
      std::fprintf(stderr, "error: %s\n", q.status().ToString().c_str());
      return kExitBadInput;
    }
    std::vector<double> seconds;
    size_t hits = 0;
    for (int r = 0; r < repeat; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const AnalyzedMotion query = AnalyzeMotion(q->body, (*db)->options());
      SearchStats stats;  // as `kinematch query` calls it
      const std::vector<Hit> h = (*db)->Search(query, so, &stats);
      seconds.push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
              .count());
      hits = h.size();
    }
    std::sort(seconds.begin(), seconds.end());
    const Json line = {{"query", path},
                       {"median_s", seconds[seconds.size() / 2]},
                       {"min_s", seconds.front()},
                       {"hits", hits}};
    std::printf("%s\n", JsonDump(line).c_str());
  }
  return kExitOk;
}
