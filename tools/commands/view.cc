// tools/commands/view.cc: `kinematch view`, one self-contained HTML file (page,
// script and data inline; nothing fetched) showing a motion, or a query and
// its top K matches, as 3D stick skeletons playing in sync.
//
//   view FILE --out file.html
//   view QUERY --index INDEX --out report.html [--top K]
//
// With an index, each match plays its matched window along the DTW path of
// the query's features against the window's (computed here over the stored
// features), so a pose of the query stands beside the pose it was aligned
// with. Under each figure: its kinetic intervals and Gaussian segments with
// the matched window marked. Database motions are drawn from their files
// (as indexed, else under --root) when those are present, else from the
// stored normalised features (feature-set joints only, and said so).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "adapters/index_file.h"
#include "core/database.h"
#include "core/features.h"
#include "core/motion.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/search_flags.h"
#include "tools/commands/commands.h"
#include "tools/viewer/viewer_data.h"

namespace kinematch::tools {

namespace {

namespace fs = std::filesystem;

std::string Basename(const std::string& path) {
  return fs::path(path).filename().string();
}

// One figure. frames: poses of timeline frames [offset, offset + n).
struct Figure {
  std::string heading;
  std::vector<std::string> lines;
  Json frames = Json::array();
  int offset = 0;
  int total = 0;
  Json intervals = Json::array(), segments = Json::array();
  int w0 = -1, w1 = -1;
  std::vector<int> path;  // timeline frame per step

  Json ToJson() const {
    Json j = {{"heading", heading},  {"lines", lines}, {"frames", frames},
              {"offset", offset},    {"total", total}, {"intervals", intervals},
              {"segments", segments}};
    if (w0 >= 0) j["window"] = Json::array({w0, w1});
    j["path"] = path;
    return j;
  }
};

// Poses of body frames [f0, f1) at the feature rate (body resampled to fps).
Json BodyFrames(const BodyMotion& source, double fps, float body_size, int f0,
                int f1) {
  const BodyMotion body = source.fps > 0 && std::abs(source.fps - fps) > 1e-6
                              ? Resample(source, fps)
                              : source;
  const float ground = GroundOf(body);
  Json out = Json::array();
  for (int f = f0; f < f1; ++f) {
    out.push_back(BodyPoseJson(body, f, ground, body_size));
  }
  return out;
}

Json FeatureFrames(const MotionView& view, FeatureSet set, float root_weight,
                   int f0, int f1) {
  Json out = Json::array();
  for (int f = f0; f < f1; ++f) {
    out.push_back(FeaturePoseJson(view, set, root_weight, f));
  }
  return out;
}

// The query's figure: its whole motion, the path the identity.
Figure QueryFigure(const std::string& qpath, const BodyMotion& body,
                   const AnalyzedMotion& query, double fps, bool with_index) {
  const MotionView qv = ViewOf(query);
  Figure f;
  f.heading = with_index ? "Query: " + GuessLabel(qpath) : GuessLabel(qpath);
  char buf[160];
  std::snprintf(buf, sizeof(buf),
                "%d frames at %g Hz (%.2f s), %d kinetic intervals, %zu "
                "Gaussian segments",
                body.num_frames, body.fps,
                body.num_frames / std::max(1.0, body.fps),
                query.num_intervals(), query.segments.size());
  f.lines = {buf, Basename(qpath)};
  f.frames = BodyFrames(body, fps, qv.body_size, 0, qv.num_frames);
  f.total = qv.num_frames;
  f.intervals =
      RangesJson(query.interval_ranges.data(), query.interval_ranges.size());
  f.segments = RangesJson(query.segments.data(), query.segments.size());
  f.w0 = 0;
  f.w1 = qv.num_frames;
  for (int i = 0; i < qv.num_frames; ++i) f.path.push_back(i);
  return f;
}

// Hit h's figure (rank from 1): its matched window along the DTW path of
// the query's features qv against the window's. Drawn from the motion's
// file when found (as indexed, else under root), else from the stored
// features (*from_features set).
Figure HitFigure(const Database& db, const Hit& h, int rank,
                 const MotionView& qv, const std::string& root, double amc_fps,
                 bool* from_features) {
  const DatabaseOptions& dbo = db.options();
  const MotionInfo& info = db.info(h.motion);
  const MotionView mv = db.motion(h.motion);
  int f0 = 0, f1 = 0;
  FeatureWindow(h.start_frame, h.end_frame, info.source_fps, mv.fps,
                mv.num_frames, &f0, &f1);
  Figure f;
  f.heading = "#" + std::to_string(rank) + " " +
              (info.label.empty() ? GuessLabel(info.name) : info.label);
  char d[64];
  std::snprintf(d, sizeof(d), "distance %.4g", h.distance);
  f.lines = {d, HitWindowText(h, info, "-"), Basename(info.name)};
  BodyMotion body;
  *from_features = !ReloadIndexedBody(info, root, amc_fps, &body);
  if (!*from_features) {
    f.frames = BodyFrames(body, mv.fps, mv.body_size, f0, f1);
  } else {
    f.frames = FeatureFrames(mv, dbo.normalize.feature_set,
                             dbo.normalize.root_weight, f0, f1);
    f.lines.push_back("(drawn from index features)");
  }
  f.offset = f0;
  f.total = mv.num_frames;
  f.intervals = RangesJson(mv.intervals.data(), mv.intervals.size());
  f.segments = RangesJson(mv.segments.data(), mv.segments.size());
  f.w0 = f0;
  f.w1 = f1;
  const std::vector<int> map =
      DtwPathMap(qv.features.data(), qv.num_frames, mv.feature(f0), f1 - f0,
                 std::min(qv.dims, mv.dims));
  for (int m : map) f.path.push_back(f0 + m);
  return f;
}

// Writes the viewer page showing `figures` (playing `steps` steps at fps) to
// `out`; false when it cannot. *bytes: the page's size.
bool WriteViewerPage(const std::string& out, const std::string& title,
                     const std::string& subtitle, double fps, int steps,
                     const std::vector<Figure>& figures, size_t* bytes) {
  Json data = {
      {"title", title}, {"subtitle", subtitle}, {"fps", static_cast<int>(fps)},
      {"steps", steps}, {"bones", BonesJson()}, {"figures", Json::array()}};
  for (const Figure& fig : figures) data["figures"].push_back(fig.ToJson());
  const std::string page =
      ViewerPage("window.KM_DATA = " + JsonDump(data) + ";");
  *bytes = page.size();
  std::ofstream f(out, std::ios::binary | std::ios::trunc);
  f << page;
  f.close();
  return static_cast<bool>(f);
}

int Fail(const Status& s) {
  std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
  return kExitBadInput;
}

}  // namespace

int RunView(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch view FILE --out OUT.html\n"
      "       kinematch view QUERY --index INDEX --out OUT.html [--top K]",
      "Writes one self-contained HTML file (script and data inline, no\n"
      "network) showing FILE, or QUERY beside its top K matches in INDEX,\n"
      "as 3D skeletons playing in sync along the DTW path of each matched\n"
      "window: drag to orbit, wheel to zoom, play/pause and a frame slider.\n"
      "Under each figure: kinetic intervals, Gaussian segments and the\n"
      "matched window. URL hash #frame=N opens at step N, paused.");
  std::string index, out;
  std::string root = DefaultDataRoot();
  double amc_fps = kDefaultAmcFps;
  AnalysisFlags analysis;
  SearchOptions search_defaults;
  search_defaults.top_k = 3;
  SearchFlags search(search_defaults);
  flags.AddString("index", &index, "index from `kinematch build` (optional)");
  flags.AddString("out", &out, "output HTML file (required)");
  search.Register(&flags);
  flags.AddString("root", &root, "folder the index's motion names are under");
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC files");
  analysis.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (out.empty()) return flags.UsageError("--out is required");
  if (flags.positional().size() != 1) {
    return flags.UsageError("exactly one motion FILE expected");
  }
  SearchOptions so;
  if (std::string e = search.ToOptions(&so, 12, " for view"); !e.empty()) {
    return flags.UsageError(e);
  }
  const std::string& qpath = flags.positional()[0];

  std::unique_ptr<Database> db;
  DatabaseOptions dbo;
  if (!index.empty()) {
    StatusOr<std::unique_ptr<Database>> loaded = LoadIndex(index);
    if (!loaded.ok()) return Fail(loaded.status());
    db = std::move(loaded.value());
    dbo = db->options();
  } else if (std::string e = analysis.ToOptions(&dbo); !e.empty()) {
    return flags.UsageError(e);
  }
  StatusOr<LoadedBody> q = LoadBody(qpath, amc_fps);
  if (!q.ok()) return Fail(q.status());
  const AnalyzedMotion query = AnalyzeMotion(q->body, dbo);
  const MotionView qv = ViewOf(query);
  const double fps = dbo.normalize.fps;
  if (qv.num_frames < 1) {
    return Fail(Status::InvalidArgument(qpath + ": no frames after analysis"));
  }

  std::vector<Figure> figures = {
      QueryFigure(qpath, q->body, query, fps, db != nullptr)};
  std::string subtitle;
  int from_features = 0;
  if (db) {
    const std::vector<Hit> hits = db->Search(query, so, nullptr);
    if (hits.empty()) {
      std::fprintf(stderr,
                   "error: no match for %s (%d intervals, %zu segments)\n",
                   qpath.c_str(), query.num_intervals(), query.segments.size());
      return kExitBadInput;
    }
    for (size_t i = 0; i < hits.size(); ++i) {
      bool drawn_from_features = false;
      figures.push_back(HitFigure(*db, hits[i], static_cast<int>(i + 1), qv,
                                  root, amc_fps, &drawn_from_features));
      from_features += drawn_from_features;
    }
    subtitle = "index " + Basename(index) + ": " +
               std::to_string(db->num_motions()) + " motions; top " +
               std::to_string(hits.size()) +
               " matches play along the DTW path of the query against each "
               "matched window";
  } else {
    subtitle = "kinetic intervals and Gaussian segments of one motion";
  }

  size_t bytes = 0;
  if (!WriteViewerPage(out,
                       db ? "Query " + Basename(qpath) + " and its matches"
                          : Basename(qpath),
                       subtitle, fps, qv.num_frames, figures, &bytes)) {
    std::fprintf(stderr, "error: cannot write %s\n", out.c_str());
    return kExitBadInput;
  }
  std::printf("wrote %s: %zu figure%s, %d steps at %g Hz%s (%zu bytes)\n",
              out.c_str(), figures.size(), figures.size() == 1 ? "" : "s",
              qv.num_frames, fps,
              from_features ? ", some drawn from index features" : "", bytes);
  return kExitOk;
}

}  // namespace kinematch::tools
