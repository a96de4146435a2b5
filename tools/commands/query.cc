// kinematch query: rank the database motions of an index against a query file.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "adapters/index_file.h"
#include "core/confidence.h"
#include "core/features.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/search_flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {

// The hits, best first: one JSON object per line (--json) or a table row.
// JSON has no NaN or infinity: such a distance (damaged features that still
// pass the CRC) is written as null, with a warning.
void PrintHits(const Database& db, const std::vector<Hit>& hits, bool json) {
  int non_finite = 0;
  for (size_t r = 0; r < hits.size(); ++r) {
    const Hit& h = hits[r];
    const MotionInfo& info = db.info(h.motion);
    if (json) {
      non_finite += !std::isfinite(h.distance) + !std::isfinite(h.score);
      const Json line = {
          {"rank", r + 1},
          {"motion", info.name},
          {"start", h.start_frame},
          {"end", h.end_frame},
          {"distance", JsonNumber(h.distance)},
          {"label", info.label},
          // null for an index without a calibration
          {"confidence",
           h.confidence >= 0 ? JsonFixed(h.confidence, 4) : Json(nullptr)},
          // what the hits are ranked by (the distance less the hub
          // correction, core/hubness.h)
          {"score", JsonNumber(h.score)}};
      std::printf("%s\n", JsonDump(line).c_str());
    } else {
      char confidence[16] = "    -";  // no calibration
      if (h.confidence >= 0) {
        std::snprintf(confidence, sizeof(confidence), "%5.3f", h.confidence);
      }
      std::printf("%3zu  %10.5f  %s  %-28s %6d-%-6d %s\n", r + 1, h.distance,
                  confidence, info.label.c_str(), h.start_frame, h.end_frame,
                  info.name.c_str());
    }
  }
  if (non_finite > 0) {
    std::fprintf(stderr,
                 "warning: %d match(es) have a distance that is not a finite "
                 "number (damaged index features?); written as null\n",
                 non_finite);
  }
}

}  // namespace

int RunQuery(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch query --index INDEX [options] QUERY [--range A:B]",
      "Ranks the database motions most similar to QUERY (a .bvh/.amc file), "
      "best first.\nWith --json, one object per line: "
      "{\"rank\":1,\"motion\":\"...\",\"start\":S,\"end\":E,\"distance\":D,"
      "\n\"label\":\"...\",\"confidence\":C,\"score\":R} (C in [0, 1], higher "
      "= "
      "closer; null for an index built\nwithout a calibration; hits rank by R, "
      "the distance less the hub correction).");
  std::string index, range;
  SearchFlags search;
  bool json = false, quiet = false, verify = false;
  double amc_fps = kDefaultAmcFps;
  flags.AddString("index", &index, "index file from `kinematch build`");
  flags.AddBool("verify", &verify,
                "check the CRC-32C of every byte of the index, the bulk "
                "value columns too (docs/design.md, Start fast)");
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
  if (!SourceFpsInRange(amc_fps)) {
    char buffer[128];
    std::snprintf(buffer, sizeof(buffer), "--amc-fps %g is outside [%g, %g] Hz",
                  amc_fps, kMinSourceFps, kMaxSourceFps);
    return flags.UsageError(buffer);
  }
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
  IndexLoadOptions load;
  load.verify_checksums = verify;
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(index, load);
  if (!db.ok()) {
    std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
    return kExitBadInput;
  }
  if (so.min_confidence > 0 && (*db)->calibration() == nullptr) {
    return flags.UsageError(
        "--min-confidence: " + index +
        " has no confidence calibration (built before kinematch had one); "
        "rebuild it with `kinematch build`");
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
    if (so.min_confidence > 0) {
      std::fprintf(stderr, "nothing close: no match with confidence >= %g\n",
                   so.min_confidence);
    } else {
      std::fprintf(stderr,
                   "no match (the query has %d intervals, %zu segments)\n",
                   query.num_intervals(), query.segments.size());
    }
  } else if (!quiet && hits[0].confidence >= 0 &&
             hits[0].confidence < kDefaultMinConfidence) {
    std::fprintf(stderr,
                 "nothing close: the best match's confidence %.3f is below "
                 "%g\n",
                 hits[0].confidence, kDefaultMinConfidence);
  }
  PrintHits(**db, hits, json);
  if (quiet) return kExitOk;
  std::fprintf(stderr,
               "%s: %d candidate motions, %lld distance cells, %.2f ms "
               "(analysis + search)\n",
               SearchMethodName(so.method), stats.candidate_motions,
               static_cast<long long>(stats.cells), seconds * 1e3);
  return kExitOk;
}

}  // namespace kinematch::tools
