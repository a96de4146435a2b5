// kinematch build / query.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "adapters/index_file.h"
#include "core/features.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/search_flags.h"

namespace kinematch::tools {

int RunBuild(const std::vector<std::string>& args) {
  Flags flags("kinematch build --out INDEX [options] PATH...",
              "Builds an index over motion files. PATH is a .bvh/.amc file, a "
              "folder (searched\nrecursively) or a CSV with a `path` column "
              "(resolved against --root; a `label`\ncolumn is kept). Bad files "
              "are listed and skipped; the exit code is 0 when some\nfile was "
              "indexed (with --strict: 1, and no index is written, when any "
              "file is bad).");
  std::string out, root = DefaultDataRoot();
  bool strict = false, quiet = false;
  double amc_fps = 120;
  int threads =
      static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  AnalysisFlags analysis;
  JointMapFlag joint_map;
  flags.AddString("out", &out, "index file to write");
  flags.AddString("root", &root, "folder CSV paths are relative to");
  flags.AddBool("strict", &strict,
                "exit 1 without writing the index if any file is bad");
  flags.AddBool("quiet", &quiet, "no progress on stderr");
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC files");
  flags.AddInt("threads", &threads, "worker threads");
  analysis.Register(&flags);
  joint_map.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (out.empty()) return flags.UsageError("--out is required");
  if (flags.positional().empty()) return flags.UsageError("no input PATH");
  if (!(amc_fps > 0)) return flags.UsageError("--amc-fps must be > 0");
  DatabaseOptions options;
  if (std::string e = analysis.ToOptions(&options); !e.empty()) {
    return flags.UsageError(e);
  }
  if (int rc = joint_map.Load(); rc >= 0) return rc;
  std::vector<InputFile> inputs;
  if (Status s = CollectInputs(flags.positional(), root, &inputs); !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return kExitBadInput;
  }
  if (inputs.empty()) {
    std::fprintf(stderr, "error: no .bvh or .amc files in the given paths\n");
    return kExitBadInput;
  }
  BuildReport report;
  // A terminal gets one updating line; a log or pipe a line per tenth.
  const bool tty = ::isatty(2) != 0;
  auto progress = [&](int done, int total) {
    if (quiet) return;
    if (tty) {
      if (done == total || done % 25 == 0) {
        std::fprintf(stderr, "\ranalysed %d/%d files", done, total);
        if (done == total) std::fprintf(stderr, "\n");
      }
    } else if (done == total || done % std::max(1, total / 10) == 0) {
      std::fprintf(stderr, "analysed %d/%d files\n", done, total);
    }
  };
  StatusOr<std::unique_ptr<Database>> db = BuildDatabase(
      inputs, options, amc_fps, threads, progress, &report, joint_map.get());
  if (!db.ok()) {
    std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
    return kExitBadInput;
  }
  for (const auto& [name, error] : report.bad) {
    std::fprintf(stderr, "bad file: %s\n", error.c_str());
  }
  if (strict && !report.bad.empty()) {
    std::fprintf(stderr, "error: --strict: %zu bad file(s); %s not written\n",
                 report.bad.size(), out.c_str());
    return kExitBadInput;
  }
  if (report.indexed == 0) {
    std::fprintf(stderr, "error: no file could be indexed (%zu bad)\n",
                 report.bad.size());
    return kExitBadInput;
  }
  if (Status s = SaveIndex(**db, out); !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return kExitBadInput;
  }
  int64_t intervals = 0;
  for (int i = 0; i < (*db)->num_motions(); ++i) {
    intervals += (*db)->motion(i).num_intervals();
  }
  std::fprintf(stderr,
               "indexed %d motions (%lld feature frames at %g Hz, %lld "
               "kinetic intervals, %d segments), %zu bad, in %.2f s -> %s\n",
               report.indexed, static_cast<long long>((*db)->total_frames()),
               options.normalize.fps, static_cast<long long>(intervals),
               (*db)->total_segments(), report.bad.size(), report.seconds,
               out.c_str());
  return kExitOk;
}

int RunQuery(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch query --index INDEX [options] QUERY [--range A:B]",
      "Ranks the database motions most similar to QUERY (a .bvh/.amc file), "
      "best first.\nWith --json, one object per line: "
      "{\"rank\":1,\"motion\":\"...\",\"start\":S,\"end\":E,\"distance\":D}.");
  std::string index, range;
  SearchFlags search;
  bool json = false, quiet = false;
  double amc_fps = 120;
  flags.AddString("index", &index, "index file from `kinematch build`");
  flags.AddBool("json", &json, "one JSON object per match");
  flags.AddBool("quiet", &quiet,
                "no summary on stderr (errors are still printed)");
  flags.AddString("range", &range,
                  "query frames A:B (source frames, B exclusive)");
  search.Register(&flags);
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of an AMC query");
  JointMapFlag joint_map;
  joint_map.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (int rc = joint_map.Load(); rc >= 0) return rc;
  if (index.empty()) return flags.UsageError("--index is required");
  if (flags.positional().size() != 1) {
    return flags.UsageError("exactly one QUERY file expected");
  }
  SearchOptions so;
  if (std::string e = search.ToOptions(&so); !e.empty()) {
    return flags.UsageError(e);
  }
  int range_a = -1, range_b = -1;
  if (!range.empty()) {
    if (std::sscanf(range.c_str(), "%d:%d", &range_a, &range_b) != 2 ||
        range_a < 0 || range_b <= range_a) {
      return flags.UsageError("--range must be A:B with 0 <= A < B");
    }
  }
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(index);
  if (!db.ok()) {
    std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
    return kExitBadInput;
  }
  if (!so.match.joint_weights.empty() &&
      static_cast<int>(so.match.joint_weights.size()) !=
          (*db)->options().normalize.num_joints()) {
    return flags.UsageError(
        "--joint-weights has " + std::to_string(so.match.joint_weights.size()) +
        " values; the index's feature set " +
        FeatureSetName((*db)->options().normalize.feature_set) + " has " +
        std::to_string((*db)->options().normalize.num_joints()) + " joints");
  }
  const std::string& qpath = flags.positional()[0];
  // With --range A:B only the first B frames are parsed.
  StatusOr<LoadedBody> q =
      LoadBody(qpath, amc_fps, range_a >= 0 ? range_b : 0, joint_map.get());
  if (!q.ok()) {
    std::fprintf(stderr, "error: %s\n", q.status().ToString().c_str());
    return kExitBadInput;
  }
  BodyMotion body = std::move(q->body);
  if (range_a >= 0) {
    if (range_b > body.num_frames) {
      std::fprintf(stderr, "error: --range %s is past the query's %d frames\n",
                   range.c_str(), body.num_frames);
      return kExitBadInput;
    }
    body = CropBody(body, range_a, range_b);
  }
  const double t0 = NowSeconds();
  const AnalyzedMotion query = AnalyzeMotion(body, (*db)->options());
  SearchStats stats;
  const std::vector<Hit> hits = (*db)->Search(query, so, &stats);
  const double seconds = NowSeconds() - t0;
  if (hits.empty() && !quiet) {
    std::fprintf(stderr,
                 "no match (the query has %d intervals, %zu segments)\n",
                 query.num_intervals(), query.segments.size());
  }
  for (size_t r = 0; r < hits.size(); ++r) {
    const Hit& h = hits[r];
    const MotionInfo& info = (*db)->info(h.motion);
    if (json) {
      std::printf(
          "{\"rank\":%zu,\"motion\":%s,\"start\":%d,\"end\":%d,"
          "\"distance\":%.6g,\"label\":%s}\n",
          r + 1, JsonString(info.name).c_str(), h.start_frame, h.end_frame,
          h.distance, JsonString(info.label).c_str());
    } else {
      std::printf("%3zu  %10.5f  %-28s %6d-%-6d %s\n", r + 1, h.distance,
                  info.label.c_str(), h.start_frame, h.end_frame,
                  info.name.c_str());
    }
  }
  if (quiet) return kExitOk;
  std::fprintf(stderr,
               "%s: %d candidate motions, %lld distance cells, %.2f ms "
               "(analysis + search)\n",
               SearchMethodName(so.method), stats.candidate_motions,
               static_cast<long long>(stats.cells), seconds * 1e3);
  return kExitOk;
}

}  // namespace kinematch::tools
