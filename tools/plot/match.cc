// tools/plot/match.cc: `kinematch plot match --index INDEX QUERY`: the query
// and its top K matches from an index, one row each: label, distance,
// matched window, key poses sampled at the same fractions of each window,
// and wrist / ankle heights over the window with the query's dashed behind.
// Poses are full bodies reloaded from the files the index names (as given,
// or under --root); when a file is gone the row falls back to the stored
// normalised features (feature-set joints only) and says so.
//
// Build: RunPlotMatch parses the flags, searches, and makes one MatchRow per
// figure row (QueryRow, HitRow). Lay out: MatchLayout and the trajectory
// panel's common height range (Trajectories). Draw: the header, then each
// row's labels, poses and trajectories.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "adapters/index_file.h"
#include "core/database.h"
#include "core/features.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/search_flags.h"
#include "tools/plot/plot.h"
#include "tools/plot/svg.h"

namespace kinematch::tools::plot {

namespace {

namespace fs = std::filesystem;
using svg::Attr;
using svg::Document;

// One row of the figure: the query or one match.
struct MatchRow {
  std::string heading;  // "Query" or "#1  label"
  std::vector<std::string> lines;
  std::string label, motion;
  int rank = 0;
  // The row's feature frames, borrowed: the query's AnalyzedMotion or the
  // database's storage (both outlive the rows).
  MotionView view;
  int f0 = 0, f1 = 0;  // feature frames of the window
  bool full_body = false;
  BodyMotion body;
  float ground = 0;
  int s0 = 0, s1 = 0;  // source frames of the window (full_body)
};

// Opens a database motion's file, as named or under root.
bool ReloadBody(const MotionInfo& info, const std::string& root, double amc_fps,
                const JointMap* joint_map, BodyMotion* body) {
  std::vector<std::string> candidates = {info.name};
  if (!root.empty() && !fs::path(info.name).is_absolute()) {
    candidates.push_back((fs::path(root) / info.name).string());
  }
  for (const std::string& c : candidates) {
    std::error_code ec;
    if (!fs::is_regular_file(c, ec)) continue;
    StatusOr<LoadedBody> b = LoadBody(c, amc_fps, 0, joint_map);
    if (!b.ok() || b->body.num_frames != info.source_frames) continue;
    *body = std::move(b->body);
    return true;
  }
  return false;
}

MatchRow QueryRow(const std::string& qpath, const BodyMotion& body,
                  const AnalyzedMotion& query) {
  MatchRow r;
  r.heading = "Query";
  r.label = GuessLabel(qpath);
  r.motion = qpath;
  r.view = ViewOf(query);
  r.f0 = 0;
  r.f1 = query.seq.num_frames;
  r.full_body = true;
  r.body = body;
  r.ground = GroundY(r.body);
  r.s0 = 0;
  r.s1 = r.body.num_frames;
  char buf[128];
  std::snprintf(buf, sizeof(buf), "%d frames at %g Hz (%.2f s)",
                r.body.num_frames, r.body.fps, r.body.num_frames / r.body.fps);
  r.lines = {r.label, buf, Ellipsize(Basename(qpath), 44)};
  return r;
}

// How hit rows find their full bodies.
struct ReloadOptions {
  std::string root;
  double amc_fps = kDefaultAmcFps;
  bool features_only = false;
  const JointMap* joint_map = nullptr;
};

// The row of hit `h` (rank from 1); it borrows the motion's features from
// db, which must outlive the row.
MatchRow HitRow(const Database& db, const Hit& h, int rank,
                const ReloadOptions& reload) {
  const MotionInfo& info = db.info(h.motion);
  MatchRow r;
  r.rank = rank;
  r.label = info.label.empty() ? GuessLabel(info.name) : info.label;
  r.motion = info.name;
  r.heading = "#" + std::to_string(r.rank) + "  " + r.label;
  r.view = db.motion(h.motion);
  FeatureWindow(h.start_frame, h.end_frame, info.source_fps, r.view.fps,
                r.view.num_frames, &r.f0, &r.f1);
  if (!reload.features_only && ReloadBody(info, reload.root, reload.amc_fps,
                                          reload.joint_map, &r.body)) {
    r.full_body = true;
    r.ground = GroundY(r.body);
    r.s0 = std::clamp(h.start_frame, 0, r.body.num_frames - 1);
    r.s1 = std::clamp(h.end_frame, r.s0 + 1, r.body.num_frames);
  }
  char d[64];
  std::snprintf(d, sizeof(d), "distance %.4g", h.distance);
  r.lines = {d, HitWindowText(h, info, "–"),
             Ellipsize(Basename(info.name), 44)};
  if (!r.full_body) r.lines.push_back("(drawn from index features)");
  return r;
}

// The trajectory panel: wrist and ankle heights above the lower ankle, on one
// height range for every row.
struct Trajectories {
  struct Curve {
    int joint;
    const char* name;
    const char* color;
  };
  std::vector<Curve> curves;  // those in the feature set
  std::vector<int> joints;    // the feature set's
  float root_weight = 0;
  double ymin = 1e30, ymax = -1e30;
  std::vector<double> yticks;

  double Height(const MotionView& s, int f, int joint) const {
    const int i = static_cast<int>(
        std::find(joints.begin(), joints.end(), joint) - joints.begin());
    const float* v = s.feature(f);
    return v[3 * i + 1] +
           (root_weight > 0 ? v[s.dims - kRootChannels] / root_weight : 0.0f);
  }
};

Trajectories MeasureTrajectories(const std::vector<MatchRow>& rows,
                                 const DatabaseOptions& dbo) {
  Trajectories tr;
  tr.joints = FeatureJoints(dbo.normalize.feature_set);
  tr.root_weight = dbo.normalize.root_weight;
  using Curve = Trajectories::Curve;
  for (const Curve& c : {Curve{kLWrist, "l wrist", "#1f77b4"},
                         Curve{kRWrist, "r wrist", "#d62728"},
                         Curve{kLAnkle, "l ankle", "#17becf"},
                         Curve{kRAnkle, "r ankle", "#ff7f0e"}}) {
    if (std::find(tr.joints.begin(), tr.joints.end(), c.joint) !=
        tr.joints.end())
      tr.curves.push_back(c);
  }
  for (const MatchRow& r : rows) {
    for (int f = r.f0; f < r.f1; ++f) {
      for (const Curve& c : tr.curves) {
        const double v = tr.Height(r.view, f, c.joint);
        tr.ymin = std::min(tr.ymin, v);
        tr.ymax = std::max(tr.ymax, v);
      }
    }
  }
  if (!(tr.ymax > tr.ymin)) {
    tr.ymin -= 0.5;
    tr.ymax += 0.5;
  }
  tr.yticks = svg::NiceTicks(tr.ymin, tr.ymax, 3);
  tr.ymin = std::min(tr.ymin, tr.yticks.front());
  tr.ymax = std::max(tr.ymax, tr.yticks.back());
  return tr;
}

// Positions (px) and what every row shares.
struct MatchLayout {
  double W = 1260, pose_x0 = 262, pose_w = 560;
  double traj_x0 = 0, traj_w = 0;
  double row_h = 150, top_y = 92, H = 0;
  int poses = 6;
  std::vector<double> fractions;  // of each window, one per key pose
  View view = View::kOblique;
  FeatureSet feature_set = FeatureSet::kF15;
};

MatchLayout LayOutMatch(size_t rows, int poses, View view,
                        const DatabaseOptions& dbo) {
  MatchLayout lay;
  lay.traj_x0 = lay.pose_x0 + lay.pose_w + 54;
  lay.traj_w = lay.W - lay.traj_x0 - 24;
  lay.H = lay.top_y + lay.row_h * rows + 14;
  lay.poses = poses;
  lay.view = view;
  lay.feature_set = dbo.normalize.feature_set;
  if (poses == 1) {
    lay.fractions = {0.5};
  } else {
    for (int i = 0; i < poses; ++i)
      lay.fractions.push_back(static_cast<double>(i) / (poses - 1));
  }
  return lay;
}

// The title, subtitle and the legends of both panels.
void DrawMatchHeader(Document* doc, const MatchLayout& lay,
                     const Trajectories& tr, const std::string& title,
                     const std::string& sub) {
  doc->Text(20, 28, title, kTitleAttrs);
  doc->Text(20, 47, sub, kSubAttrs);
  double lx = lay.traj_x0;
  doc->Text(lay.traj_x0, 66,
            "Height above the lower ankle (body sizes) over the window",
            " font-size=\"11\" font-weight=\"bold\"" + Attr("fill", kInk));
  for (const Trajectories::Curve& c : tr.curves) {
    doc->Line(lx, 80, lx + 18, 80,
              Attr("stroke", c.color) + " stroke-width=\"2\"");
    doc->Text(lx + 22, 84, c.name, " font-size=\"11\"");
    lx += 28 + 5.6 * std::strlen(c.name);
  }
  doc->Line(lx, 80, lx + 18, 80,
            " stroke=\"#555555\" stroke-width=\"1.5\" "
            "stroke-dasharray=\"4,3\" stroke-opacity=\"0.6\"");
  doc->Text(lx + 22, 84, "query", " font-size=\"11\"");
  doc->Text(lay.pose_x0, 84, "Key poses (left side blue, right side red)",
            " font-size=\"11\" font-weight=\"bold\"" + Attr("fill", kInk));
}

// The row's key poses at the layout's fractions of its window.
void DrawRowPoses(Document* doc, const MatchLayout& lay, const MatchRow& r,
                  float root_weight, double ry) {
  if (lay.poses <= 0) return;
  const double cell = lay.pose_w / lay.poses;
  const double base = ry + lay.row_h - 16;
  const double fig_h = lay.row_h - 34;
  for (int pi = 0; pi < lay.poses; ++pi) {
    const double cx = lay.pose_x0 + cell * (pi + 0.5);
    const double u = lay.fractions[pi];
    Pose pose;
    double size;
    if (r.full_body) {
      const int src =
          r.s0 + static_cast<int>(std::lround(u * (r.s1 - r.s0 - 1)));
      pose = PoseFromBody(r.body, src, r.ground);
      size = std::max(r.view.body_size, 1e-3f);
    } else {
      const int f = r.f0 + static_cast<int>(std::lround(u * (r.f1 - r.f0 - 1)));
      pose = PoseFromFeatures(r.view, lay.feature_set, root_weight, f);
      size = 1.0;
    }
    const double scale = fig_h / (1.12 * size);
    DrawPose(doc, pose, cx, base, scale, size, lay.view);
  }
  doc->Line(lay.pose_x0, base, lay.pose_x0 + lay.pose_w, base,
            " stroke=\"#cccccc\"");
  doc->Text(lay.pose_x0 + cell * 0.5, base + 12, "start",
            " text-anchor=\"middle\" font-size=\"9\"" + Attr("fill", kMuted));
  doc->Text(lay.pose_x0 + lay.pose_w - cell * 0.5, base + 12, "end",
            " text-anchor=\"middle\" font-size=\"9\"" + Attr("fill", kMuted));
}

// The row's trajectory panel; a match row has the query's curves dashed
// behind its own.
void DrawRowTrajectories(Document* doc, const MatchLayout& lay,
                         const Trajectories& tr, const MatchRow& r,
                         const MatchRow* query, double ry) {
  const double x0 = lay.traj_x0, w = lay.traj_w;
  const double py0 = ry + 14, ph = lay.row_h - 40;
  auto PX = [&](double u) { return x0 + w * u; };
  auto PY = [&](double v) {
    return py0 + ph * (tr.ymax - v) / (tr.ymax - tr.ymin);
  };
  doc->Rect(x0, py0, w, ph, " fill=\"#ffffff\" stroke=\"#bbbbbb\"");
  for (double t : tr.yticks) {
    doc->Line(x0, PY(t), x0 + w, PY(t), Attr("stroke", kGrid));
    doc->Text(x0 - 5, PY(t) + 3.5, svg::TickLabel(t),
              " text-anchor=\"end\" font-size=\"10\"" + Attr("fill", kMuted));
  }
  for (double u : lay.fractions) {
    doc->Line(PX(u), py0, PX(u), py0 + ph,
              " stroke=\"#cccccc\" stroke-dasharray=\"2,3\"");
  }
  for (double u : {0.0, 0.5, 1.0}) {
    doc->Text(PX(u), py0 + ph + 13,
              u == 0   ? "start"
              : u == 1 ? "end"
                       : "50%",
              " text-anchor=\"middle\" font-size=\"9\"" + Attr("fill", kMuted));
  }
  auto curve_points = [&](const MatchRow& m, int joint) {
    svg::Points pts;
    const int len = m.f1 - m.f0;
    for (int f = m.f0; f < m.f1; ++f) {
      const double u =
          len > 1 ? static_cast<double>(f - m.f0) / (len - 1) : 0.5;
      pts.emplace_back(PX(u), PY(tr.Height(m.view, f, joint)));
    }
    return pts;
  };
  for (const Trajectories::Curve& c : tr.curves) {
    if (query != nullptr) {
      doc->Polyline(curve_points(*query, c.joint),
                    " fill=\"none\"" + Attr("stroke", c.color) +
                        " stroke-width=\"1.3\" stroke-dasharray=\"4,3\" "
                        "stroke-opacity=\"0.55\"");
    }
    doc->Polyline(curve_points(r, c.joint),
                  " fill=\"none\"" + Attr("stroke", c.color) +
                      " stroke-width=\"1.9\" stroke-linejoin=\"round\"");
  }
}

// Row ri (0: the query) as one group: background, labels, poses,
// trajectories.
void DrawMatchRow(Document* doc, const MatchLayout& lay, const Trajectories& tr,
                  const std::vector<MatchRow>& rows, size_t ri) {
  const MatchRow& r = rows[ri];
  const double ry = lay.top_y + ri * lay.row_h;
  if (ri == 0) {
    doc->Open("g", " class=\"query-row\"" + Attr("data-label", r.label) +
                       Attr("data-motion", r.motion));
  } else {
    doc->Open("g", " class=\"match-row\"" + Attr("data-rank", r.rank) +
                       Attr("data-label", r.label) +
                       Attr("data-motion", r.motion));
  }
  doc->Rect(8, ry + 2, lay.W - 16, lay.row_h - 4,
            std::string(" rx=\"6\" fill=\"") +
                (ri == 0 ? "#eef3f8" : (ri % 2 ? "#ffffff" : "#f7f7f7")) +
                "\" stroke=\"#dddddd\"");
  doc->Text(22, ry + 30, r.heading,
            " font-size=\"15\" font-weight=\"bold\"" + Attr("fill", kInk));
  for (size_t li = 0; li < r.lines.size(); ++li) {
    const bool small = li >= 2;
    doc->Text(22, ry + 52 + 18 * li, r.lines[li],
              std::string(" font-size=\"") + (small ? "10" : "12") + "\"" +
                  Attr("fill", small ? "#777777" : "#333333"));
  }
  DrawRowPoses(doc, lay, r, tr.root_weight, ry);
  DrawRowTrajectories(doc, lay, tr, r, ri > 0 ? &rows[0] : nullptr, ry);
  doc->Close("g");
}

// Draws the query's row and its matches' (rows[0] the query, then one a
// hit) into the SVG file `out`; kExitOk, or the exit code after an error.
int WriteMatchPage(const Database& db, const std::string& index,
                   const std::string& qpath, const SearchOptions& so,
                   const std::vector<MatchRow>& rows, int poses, View view,
                   const std::string& out) {
  const DatabaseOptions& dbo = db.options();
  const size_t hits = rows.size() - 1;
  int reloaded = 0;
  for (size_t i = 1; i < rows.size(); ++i) reloaded += rows[i].full_body;
  const Trajectories tr = MeasureTrajectories(rows, dbo);
  const MatchLayout lay = LayOutMatch(rows.size(), poses, view, dbo);
  Document doc(lay.W, lay.H);
  char sub[512];
  std::snprintf(sub, sizeof(sub),
                "index %s: %d motions · %s search · features %s at %g Hz · "
                "poses at the same fractions of each window%s",
                Basename(index).c_str(), db.num_motions(), EnumName(so.method),
                EnumName(dbo.normalize.feature_set), dbo.normalize.fps,
                reloaded == static_cast<int>(hits)
                    ? " · full bodies reloaded from the data files"
                    : " · rows marked so drawn from index features");
  DrawMatchHeader(&doc, lay, tr,
                  "Query " + Basename(qpath) + " and its top " +
                      std::to_string(hits) + " matches",
                  sub);
  for (size_t ri = 0; ri < rows.size(); ++ri) {
    DrawMatchRow(&doc, lay, tr, rows, ri);
  }
  return WriteSvgOrFail(out, doc);
}

}  // namespace

int RunPlotMatch(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch plot match --index INDEX QUERY --out OUT.svg [--top K] "
      "[--method two-level|exhaustive] [options]",
      "Draws QUERY (.bvh/.amc) beside its top K matches in INDEX: one row\n"
      "each with label, distance and matched window, key poses at the same\n"
      "fractions of each window, and the wrist and ankle heights across the\n"
      "window (the query's dashed behind each match). Poses are full bodies\n"
      "from the files the index names (as stored, else under --root); a row\n"
      "whose file is missing draws the stored normalised features instead\n"
      "(feature-set joints only) and says so.");
  std::string index, out, view_name = "oblique";
  ReloadOptions reload;
  reload.root = DefaultDataRoot();
  int poses = 6;
  SearchOptions defaults;
  defaults.top_k = 3;
  SearchFlags search(defaults);
  flags.AddString("index", &index,
                  "index file from `kinematch build` (required)");
  flags.AddString("out", &out, "output SVG file (required)");
  search.Register(&flags);
  flags.AddInt("poses", &poses, "key poses per row (0 = none)");
  flags.AddString("view", &view_name,
                  "stick-figure view: side, front, oblique");
  flags.AddString("root", &reload.root,
                  "folder the index's motion names are under");
  flags.AddBool("features-only", &reload.features_only,
                "draw database motions from the index features, never reload");
  flags.AddDouble("amc-fps", &reload.amc_fps, "frame rate of AMC files");
  JointMapFlag joint_map;
  joint_map.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (index.empty()) return flags.UsageError("--index is required");
  if (out.empty()) return flags.UsageError("--out is required");
  if (int rc = joint_map.Load(); rc >= 0) return rc;
  reload.joint_map = joint_map.get();
  if (flags.positional().size() != 1) {
    return flags.UsageError("exactly one QUERY file expected");
  }
  SearchOptions so;
  if (std::string e = search.ToOptions(&so, 20); !e.empty()) {
    return flags.UsageError(e);
  }
  if (poses < 0 || poses > 12) return flags.UsageError("--poses must be 0..12");
  View view;
  if (!ParseEnum(view_name, &view)) {
    return flags.UsageError("--view must be side, front or oblique");
  }

  StatusOr<std::unique_ptr<Database>> db = LoadIndex(index);
  if (!db.ok()) return ReportLoadError(db.status());
  const std::string& qpath = flags.positional()[0];
  StatusOr<LoadedBody> q = LoadBody(qpath, reload.amc_fps, 0, reload.joint_map);
  if (!q.ok()) return ReportLoadError(q.status());
  const DatabaseOptions& dbo = (*db)->options();
  const AnalyzedMotion query = AnalyzeMotion(q->body, dbo);
  SearchStats stats;
  const std::vector<Hit> hits = (*db)->Search(query, so, &stats);
  if (hits.empty()) {
    std::fprintf(stderr,
                 "error: no match for %s (%d intervals, %zu segments)\n",
                 qpath.c_str(), query.num_intervals(), query.segments.size());
    return kExitBadInput;
  }
  std::vector<MatchRow> rows = {QueryRow(qpath, q->body, query)};
  int reloaded = 0;
  for (size_t i = 0; i < hits.size(); ++i) {
    rows.push_back(HitRow(**db, hits[i], static_cast<int>(i + 1), reload));
    reloaded += rows.back().full_body;
  }

  if (int rc = WriteMatchPage(**db, index, qpath, so, rows, poses, view, out);
      rc != kExitOk) {
    return rc;
  }
  std::fprintf(stderr,
               "wrote %s: query and %zu matches (%d drawn as full "
               "bodies)\n",
               out.c_str(), hits.size(), reloaded);
  return kExitOk;
}

}  // namespace kinematch::tools::plot
