// python/query_bench.cc: the in-process C++ search that
// tools/scripts/bench_python.py compares Python's Index.query with.
//
//   kinematch_query_bench --index INDEX [--repeat R] [--method M]
//       [--match MODE] [--top K] [QUERY...]   (none: paths on stdin)
//
// Loads the index as `kinematch query` does, reads each query onto the body
// (LoadBody, outside the timing), then times R times per query exactly what
// `kinematch query` times: AnalyzeMotion + Database::Search (and freeing
// their results). Prints one JSON
// object per query: {"query": path, "median_s": ..., "min_s": ...,
// "hits": N}.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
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
  if (index.empty() || repeat < 1) {
    return flags.UsageError("--index and --repeat >= 1 are needed");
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
  // QUERY paths from the command line, or (with none) one per line on
  // stdin, each answered at once: a caller can interleave its own timing
  // with this one's, query by query.
  std::vector<std::string> paths = flags.positional();
  const bool from_stdin = paths.empty();
  std::string line;
  for (size_t i = 0;; ++i) {
    if (from_stdin) {
      if (!std::getline(std::cin, line)) break;
      if (line.empty()) continue;
      paths.assign(1, line);
      i = 0;
    } else if (i >= paths.size()) {
      break;
    }
    const std::string& path = paths[i];
    StatusOr<LoadedBody> q = LoadBody(path, amc_fps);
    if (!q.ok()) {
      std::fprintf(stderr, "error: %s\n", q.status().ToString().c_str());
      return kExitBadInput;
    }
    std::vector<double> seconds;
    size_t hits = 0;
    // One untimed run first (as the Python side warms up), then `repeat`
    // timed ones, each freeing what it made inside the timing (a Python
    // call frees its analysis and hits before it returns).
    for (int r = -1; r < repeat; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      {
        const AnalyzedMotion query = AnalyzeMotion(q->body, (*db)->options());
        SearchStats stats;  // as `kinematch query` calls it
        const std::vector<Hit> h = (*db)->Search(query, so, &stats);
        hits = h.size();
      }
      const double s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
              .count();
      if (r >= 0) seconds.push_back(s);
    }
    std::sort(seconds.begin(), seconds.end());
    const Json out = {{"query", path},
                      {"median_s", seconds[seconds.size() / 2]},
                      {"min_s", seconds.front()},
                      {"hits", hits}};
    std::printf("%s\n", JsonDump(out).c_str());
    std::fflush(stdout);
  }
  return kExitOk;
}
