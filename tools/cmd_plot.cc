// kinematch plot intervals|match|curves: SVG figures.
//
//   intervals FILE  the paper's Fig. 3: stick-figure poses over the feature
//                   matrix of one motion (track coordinates as a grey
//                   gradient, one row per joint axis), the arc plane of each
//                   joint in each kinetic interval, the kinetic-interval
//                   segmentation as alternating green blocks and the
//                   Gaussian segments as a second band, on a time axis.
//   match QUERY     the query and its top K matches from an index, one row
//                   each: label, distance, matched window, key poses sampled
//                   at the same fractions of each window, and wrist / ankle
//                   heights over the window with the query's dashed behind.
//                   Poses are full bodies reloaded from the files the index
//                   names (as given, or under --root); when a file is gone
//                   the row falls back to the stored normalised features
//                   (feature-set joints only) and says so.
//   curves IN.jsonl scaling curves from bench JSON lines: one polyline per
//                   series value, linear or log axes, ticks, legend.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "adapters/index_file.h"
#include "core/database.h"
#include "core/features.h"
#include "core/motion.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/json.h"
#include "tools/plot_pareto.h"
#include "tools/search_flags.h"
#include "tools/svg.h"

namespace kinematch::tools {

namespace {

namespace fs = std::filesystem;
using svg::Attr;
using svg::Document;
using svg::Num;

const char kInk[] = "#222222";
const char kMuted[] = "#666666";
const char kGrid[] = "#e3e3e3";
const char kTitleAttrs[] =
    " font-size=\"17\" font-weight=\"bold\" fill=\"#222222\"";
const char kSubAttrs[] = " font-size=\"12\" fill=\"#555555\"";
const char kPanelAttrs[] =
    " font-size=\"12\" font-weight=\"bold\" fill=\"#333333\"";

bool WriteFile(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return false;
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  f.close();
  return static_cast<bool>(f);
}

int WriteSvgOrFail(const std::string& path, const Document& doc) {
  if (!WriteFile(path, doc.Finish())) {
    std::fprintf(stderr, "error: cannot write %s: %s\n", path.c_str(),
                 std::strerror(errno));
    return kExitBadInput;
  }
  return kExitOk;
}

std::string Basename(const std::string& path) {
  return fs::path(path).filename().string();
}

std::string Ellipsize(const std::string& s, size_t max_chars) {
  if (s.size() <= max_chars) return s;
  return "..." + s.substr(s.size() - (max_chars - 3));
}

// ---------------------------------------------------------------------------
// Stick figures.

// A pose in the body's heading frame: x to the body's left, y up (above the
// ground), z forward. Units are the caller's (metres or body sizes).
struct Pose {
  std::array<Eigen::Vector3f, kBodyJointCount> p;
  std::array<bool, kBodyJointCount> valid{};
};

float GroundY(const BodyMotion& body) {
  float g = std::numeric_limits<float>::infinity();
  for (size_t i = 1; i < body.positions.size(); i += 3) {
    g = std::min(g, body.positions[i]);
  }
  return std::isfinite(g) ? g : 0.0f;
}

Pose PoseFromBody(const BodyMotion& body, int frame, float ground_y) {
  frame = std::clamp(frame, 0, body.num_frames - 1);
  const Eigen::Vector3f pelvis = body.joint(frame, kPelvis);
  Eigen::Vector3f left =
      (body.joint(frame, kLHip) - body.joint(frame, kRHip)) +
      (body.joint(frame, kLShoulder) - body.joint(frame, kRShoulder));
  left.y() = 0;
  if (left.norm() < 1e-6f) left = Eigen::Vector3f::UnitX();
  left.normalize();
  // left x up: a body facing +Z has its left on +X.
  const Eigen::Vector3f forward(-left.z(), 0, left.x());
  Pose pose;
  for (int b = 0; b < kBodyJointCount; ++b) {
    const Eigen::Vector3f d = body.joint(frame, b) - pelvis;
    pose.p[b] = Eigen::Vector3f(
        d.dot(left), body.joint(frame, b).y() - ground_y, d.dot(forward));
    pose.valid[b] = true;
  }
  return pose;
}

// The normalised features of a frame (feature-set joints relative to the
// pelvis, heading frame, body sizes); the pelvis stands at the stored root
// height.
Pose PoseFromFeatures(const FeatureSequence& seq, FeatureSet set,
                      float root_weight, int frame) {
  frame = std::clamp(frame, 0, seq.num_frames - 1);
  const float* f = seq.feature(frame);
  const float height = root_weight > 0
                           ? f[seq.dims - kRootChannels] / root_weight + 0.06f
                           : 0.55f;
  Pose pose;
  pose.p[kPelvis] = Eigen::Vector3f(0, height, 0);
  pose.valid[kPelvis] = true;
  const std::vector<int>& joints = FeatureJoints(set);
  for (size_t i = 0; i < joints.size(); ++i) {
    pose.p[joints[i]] =
        Eigen::Vector3f(f[3 * i], f[3 * i + 1] + height, f[3 * i + 2]);
    pose.valid[joints[i]] = true;
  }
  return pose;
}

enum class View { kSide, kFront, kOblique };

bool ParseView(const std::string& s, View* v) {
  if (s == "side") {
    *v = View::kSide;
  } else if (s == "front") {
    *v = View::kFront;
  } else if (s == "oblique") {
    *v = View::kOblique;
  } else {
    return false;
  }
  return true;
}

const char* SideColor(int b) {
  const char* name = BodyJointName(b);
  if (name[0] == 'l' && name[1] == '_') return "#2b6cb0";
  if (name[0] == 'r' && name[1] == '_') return "#c53030";
  return "#3a3a3a";
}

// Draws `pose` with its ground point at (cx, base_y); `scale` px per unit;
// `size` is the body size in pose units (line widths and head).
void DrawPose(Document* doc, const Pose& pose, double cx, double base_y,
              double scale, double size, View view) {
  const double a = view == View::kSide    ? 0.0
                   : view == View::kFront ? M_PI / 2
                                          : 0.62;  // ~35 degrees
  const double sa = std::sin(a), ca = std::cos(a);
  auto sx = [&](const Eigen::Vector3f& p) {
    return cx + scale * (p.x() * sa + p.z() * ca);
  };
  auto sy = [&](const Eigen::Vector3f& p) { return base_y - scale * p.y(); };
  // Toward the viewer: (screen right) x up.
  auto depth = [&](const Eigen::Vector3f& p) {
    return -ca * p.x() + sa * p.z();
  };
  struct Bone {
    int a, b;
    double depth;
  };
  std::vector<Bone> bones;
  for (int b = 1; b < kBodyJointCount; ++b) {
    if (!pose.valid[b]) continue;
    int p = BodyJointParent(b);
    while (p >= 0 && !pose.valid[p]) p = BodyJointParent(p);
    if (p < 0) continue;
    bones.push_back({p, b, depth(0.5f * (pose.p[p] + pose.p[b]))});
  }
  std::sort(bones.begin(), bones.end(),
            [](const Bone& x, const Bone& y) { return x.depth < y.depth; });
  const double width = std::max(1.2, 0.022 * size * scale);
  // Ground shadow.
  doc->Raw(
      "<ellipse cx=\"" +
      Num(cx + scale * (pose.p[kPelvis].x() * sa + pose.p[kPelvis].z() * ca)) +
      "\" cy=\"" + Num(base_y) + "\" rx=\"" + Num(0.22 * size * scale) +
      "\" ry=\"" + Num(0.035 * size * scale) +
      "\" fill=\"#000000\" fill-opacity=\"0.08\"/>\n");
  for (const Bone& bone : bones) {
    const bool far = bone.depth < -0.02 * size;
    doc->Line(sx(pose.p[bone.a]), sy(pose.p[bone.a]), sx(pose.p[bone.b]),
              sy(pose.p[bone.b]),
              Attr("stroke", SideColor(bone.b)) + Attr("stroke-width", width) +
                  " stroke-linecap=\"round\"" +
                  (far ? " stroke-opacity=\"0.5\"" : ""));
  }
  for (int b = 0; b < kBodyJointCount; ++b) {
    if (!pose.valid[b] || b == kHead) continue;
    doc->Circle(sx(pose.p[b]), sy(pose.p[b]), width * 0.75,
                Attr("fill", SideColor(b)));
  }
  if (pose.valid[kHead]) {
    doc->Circle(sx(pose.p[kHead]), sy(pose.p[kHead]), 0.06 * size * scale,
                " fill=\"#ffffff\" stroke=\"#3a3a3a\"" +
                    Attr("stroke-width", width * 0.8));
  }
}

// `count` frames spread evenly over [0, n).
std::vector<int> SpreadFrames(int n, int count) {
  std::vector<int> out;
  if (count <= 0 || n <= 0) return out;
  if (count == 1) return {n / 2};
  for (int i = 0; i < count; ++i) {
    out.push_back(static_cast<int>(
        std::lround(static_cast<double>(i) * (n - 1) / (count - 1))));
  }
  return out;
}

// Bottom time axis from t0 to t1 seconds over [x0, x1] at y.
void TimeAxis(Document* doc, double x0, double x1, double y, double t1,
              const std::string& label) {
  doc->Line(x0, y, x1, y, Attr("stroke", kInk));
  for (double t : svg::NiceTicks(0, t1, 10)) {
    const double x = x0 + (x1 - x0) * t / t1;
    doc->Line(x, y, x, y + 5, Attr("stroke", kInk));
    doc->Text(x, y + 18, svg::TickLabel(t),
              " text-anchor=\"middle\" font-size=\"11\"" + Attr("fill", kInk));
  }
  doc->Text((x0 + x1) / 2, y + 36, label,
            " text-anchor=\"middle\" font-size=\"12\"" + Attr("fill", kInk));
}

int ReportLoadError(const Status& s) {
  std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
  return kExitBadInput;
}

// ---------------------------------------------------------------------------
// plot intervals

int RunPlotIntervals(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch plot intervals FILE --out OUT.svg [--feature-set F] [--tau T] "
      "[--fps F] [options]",
      "Draws the paper's Fig. 3 for one motion (.bvh/.amc): key poses on top,\n"
      "the feature matrix (each feature joint minus its parent, heading "
      "frame,\n"
      "divided by the bone length: one grey row per axis), the arc plane\n"
      "normal of each joint per kinetic interval, the kinetic-interval\n"
      "segmentation (alternating green blocks) and the Gaussian segments,\n"
      "over time. Analysis options are those of `kinematch build`.");
  std::string out;
  int poses = 6;
  std::string view_name = "side";
  double amc_fps = 120;
  AnalysisFlags analysis;
  flags.AddString("out", &out, "output SVG file (required)");
  flags.AddInt("poses", &poses, "stick figures drawn on top (0 = none)");
  flags.AddString("view", &view_name,
                  "stick-figure view: side, front, oblique");
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC files");
  analysis.Register(&flags);
  JointMapFlag joint_map;
  joint_map.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().size() != 1) {
    return flags.UsageError("expected one motion FILE");
  }
  if (int rc = joint_map.Load(); rc >= 0) return rc;
  if (out.empty()) return flags.UsageError("--out is required");
  if (poses < 0 || poses > 24) return flags.UsageError("--poses must be 0..24");
  View view;
  if (!ParseView(view_name, &view)) {
    return flags.UsageError("--view must be side, front or oblique");
  }
  DatabaseOptions options;
  if (std::string e = analysis.ToOptions(&options); !e.empty()) {
    return flags.UsageError(e);
  }
  const std::string& path = flags.positional()[0];
  StatusOr<LoadedBody> loaded = LoadBody(path, amc_fps, 0, joint_map.get());
  if (!loaded.ok()) return ReportLoadError(loaded.status());
  const BodyMotion& body = loaded->body;
  const AnalyzedMotion am = AnalyzeMotion(body, options);
  const FeatureSequence& seq = am.seq;
  const int n = seq.num_frames;
  if (n < 2) {
    std::fprintf(stderr, "error: %s: only %d feature frame(s) at %g Hz\n",
                 path.c_str(), n, seq.fps);
    return kExitBadInput;
  }
  const int tracks = seq.num_tracks;
  const std::vector<int>& joints = FeatureJoints(options.normalize.feature_set);
  const bool have_arcs = !am.intervals.empty() && !am.intervals[0].arcs.empty();

  // Layout.
  const double W = 1200, L = 118, R = 96, plot_w = W - L - R;
  const int rows = tracks * 3;
  const double rh = std::clamp(std::floor(300.0 / rows), 4.0, 14.0);
  const double ph = std::clamp(std::floor(110.0 / tracks), 5.0, 16.0);
  double y = 64;
  const double pose_h = poses > 0 ? 132 : 0;
  const double pose_top = y;
  if (poses > 0) y += pose_h + 34;
  const double mat_top = y + 18, mat_h = rows * rh;
  y = mat_top + mat_h;
  const double plane_top = y + 30, plane_h = have_arcs ? tracks * ph : 0;
  if (have_arcs) y = plane_top + plane_h;
  const double ki_top = y + 30, band_h = 22;
  const double gs_top = ki_top + band_h + 28;
  const double axis_y = gs_top + band_h + 8;
  const double H = axis_y + 64;
  Document doc(W, H);
  auto X = [&](double frame) { return L + plot_w * frame / n; };

  const double seconds = n / seq.fps;
  doc.Text(L, 28, "Kinetic-interval decomposition of " + Basename(path),
           kTitleAttrs);
  char sub[512];
  std::snprintf(
      sub, sizeof(sub),
      "%d frames at %g Hz (%.2f s) · feature set %s · tau %g body "
      "sizes · %s · %d kinetic intervals · %zu Gaussian segments",
      n, seq.fps, seconds, FeatureSetName(options.normalize.feature_set),
      options.ki.tau,
      EffectiveKiOptions(options).max_frames > 0
          ? ("intervals capped at " +
             std::to_string(EffectiveKiOptions(options).max_frames) + " frames")
                .c_str()
          : "no interval cap",
      am.num_intervals(), am.segments.size());
  doc.Text(L, 47, sub, kSubAttrs);

  // Poses (Fig. 3a), each at its own time.
  if (poses > 0) {
    const float ground = GroundY(body);
    const double size = std::max(seq.body_size, 1e-3f);
    const double scale = (pose_h - 8) / (1.12 * size);
    const double base = pose_top + pose_h;
    doc.Line(L, base, L + plot_w, base, Attr("stroke", "#cccccc"));
    for (int f : SpreadFrames(n, poses)) {
      const int src =
          std::clamp(static_cast<int>(std::lround(f * body.fps / seq.fps)), 0,
                     body.num_frames - 1);
      const double x = X(f + 0.5);
      const double cx = std::clamp(x, L + 30, L + plot_w - 30);
      doc.Open("g", " class=\"pose\"" + Attr("data-frame", f));
      DrawPose(&doc, PoseFromBody(body, src, ground), cx, base, scale, size,
               view);
      doc.Close("g");
      char label[64];
      std::snprintf(label, sizeof(label), "frame %d · %.2f s", f, f / seq.fps);
      doc.Text(
          cx, base + 15, label,
          " text-anchor=\"middle\" font-size=\"11\"" + Attr("fill", kMuted));
      doc.Line(x, base + 20, x, mat_top,
               " stroke=\"#999999\" stroke-dasharray=\"2,3\"");
    }
  }

  // Feature matrix: per track and axis, coordinate / bone length.
  doc.Text(L, mat_top - 6,
           "Feature matrix: joint minus parent (heading frame) ÷ bone length",
           kPanelAttrs);
  std::vector<double> radius(tracks, 0);
  for (int f = 0; f < n; ++f) {
    for (int t = 0; t < tracks; ++t) {
      const float* p = seq.track(f) + 3 * t;
      radius[t] += std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    }
  }
  for (double& r : radius) r = std::max(r / n, 1e-6);
  // Columns: at most one per pixel and about 9000 cells in all (the file
  // stays small for long motions and the 'all' set).
  const int bins =
      std::min({n, static_cast<int>(plot_w), std::max(120, 9000 / rows)});
  const int levels = 16;
  auto gray = [&](double v) {  // v in [-1, 1]
    const double q =
        std::round((std::clamp(v, -1.0, 1.0) + 1) / 2 * (levels - 1)) /
        (levels - 1);
    const double g = 0.10 + 0.85 * q;
    return svg::Rgb(g, g, g);
  };
  svg::CellBatch cells;
  for (int t = 0; t < tracks; ++t) {
    for (int k = 0; k < 3; ++k) {
      const double ry = mat_top + (3 * t + k) * rh;
      // Run-length merge of equal shades along the row.
      int run_start = 0;
      std::string run_fill;
      for (int b = 0; b <= bins; ++b) {
        std::string fill;
        if (b < bins) {
          const int f0 = static_cast<int>(static_cast<int64_t>(b) * n / bins);
          const int f1 = std::max(
              f0 + 1, static_cast<int>(static_cast<int64_t>(b + 1) * n / bins));
          double sum = 0;
          for (int f = f0; f < f1; ++f) sum += seq.track(f)[3 * t + k];
          fill = gray(sum / (f1 - f0) / radius[t]);
        }
        if (b == bins || fill != run_fill) {
          if (b > 0) {
            const double xa = L + plot_w * run_start / bins;
            const double xb = L + plot_w * b / bins;
            cells.Add(xa, ry, xb - xa + 0.25, rh, run_fill);
          }
          run_start = b;
          run_fill = fill;
        }
      }
    }
  }
  doc.Open("g", " class=\"feature-matrix\" shape-rendering=\"crispEdges\"");
  cells.Emit(&doc);
  doc.Close("g");
  for (int t = 0; t < tracks; ++t) {
    const double ry = mat_top + 3 * t * rh;
    if (t > 0)
      doc.Line(L, ry, L + plot_w, ry, " stroke=\"#ffffff\" stroke-width=\"1\"");
    doc.Text(L - (rh >= 9 ? 22 : 8), ry + 1.5 * rh + 4,
             BodyJointName(joints[t]),
             " text-anchor=\"end\" font-size=\"11\"" + Attr("fill", kInk));
    if (rh >= 9) {
      for (int k = 0; k < 3; ++k) {
        doc.Text(L - 6, ry + (k + 0.5) * rh + 3.5, std::string(1, "xyz"[k]),
                 " text-anchor=\"end\" font-size=\"9\"" + Attr("fill", kMuted));
      }
    }
  }
  doc.Rect(L, mat_top, plot_w, mat_h, " fill=\"none\" stroke=\"#444444\"");
  // Colour bar.
  {
    const double cx = L + plot_w + 26, ch = std::min(mat_h, 160.0);
    doc.Raw(
        "<defs><linearGradient id=\"graybar\" x1=\"0\" y1=\"1\" x2=\"0\" "
        "y2=\"0\"><stop offset=\"0\" stop-color=\"" +
        gray(-1) + "\"/><stop offset=\"1\" stop-color=\"" + gray(1) +
        "\"/></linearGradient></defs>\n");
    doc.Rect(cx, mat_top, 12, ch, " fill=\"url(#graybar)\" stroke=\"#444444\"");
    doc.Text(cx + 16, mat_top + 9, "+1", " font-size=\"10\"");
    doc.Text(cx + 16, mat_top + ch / 2 + 3, "0", " font-size=\"10\"");
    doc.Text(cx + 16, mat_top + ch, "−1", " font-size=\"10\"");
    doc.Text(cx - 4, mat_top + ch + 14, "coordinate",
             " font-size=\"10\"" + Attr("fill", kMuted));
    doc.Text(cx - 4, mat_top + ch + 26, "÷ bone",
             " font-size=\"10\"" + Attr("fill", kMuted));
  }

  // Arc plane normals per interval.
  if (have_arcs) {
    doc.Text(L, plane_top - 6,
             "Arc plane of each joint per kinetic interval (colour = |normal|: "
             "lateral x red, up y green, forward z blue)",
             kPanelAttrs);
    svg::CellBatch planes;
    auto color = [](const Eigen::Vector3f& normal) {
      const Eigen::Vector3f a = normal.cwiseAbs();
      auto q = [](float v) { return 0.3 + 0.62 * std::round(v * 4) / 4; };
      return svg::Rgb(q(a.x()), q(a.y()), q(a.z()));
    };
    for (int t = 0; t < tracks; ++t) {
      // Run-length merge of equal colours along the row.
      int run = 0;
      for (int i = 1; i <= am.num_intervals(); ++i) {
        const std::string c = color(am.intervals[run].arcs[t].normal);
        if (i < am.num_intervals() &&
            color(am.intervals[i].arcs[t].normal) == c) {
          continue;
        }
        const double xa = X(am.intervals[run].start);
        planes.Add(xa, plane_top + t * ph,
                   X(am.intervals[i - 1].end) - xa + 0.25, ph, c);
        run = i;
      }
    }
    doc.Open("g", " class=\"planes\" shape-rendering=\"crispEdges\"");
    planes.Emit(&doc);
    doc.Close("g");
    for (int t = 0; t < tracks; ++t) {
      if (ph >= 8) {
        doc.Text(L - 8, plane_top + (t + 0.5) * ph + 4,
                 BodyJointName(joints[t]),
                 " text-anchor=\"end\" font-size=\"10\"" + Attr("fill", kInk));
      }
    }
    doc.Rect(L, plane_top, plot_w, plane_h,
             " fill=\"none\" stroke=\"#444444\"");
  }

  // Interval boundaries across the matrix and the plane rows (when they
  // are far enough apart to read).
  if (plot_w / std::max(1, am.num_intervals()) >= 6) {
    std::string d;
    for (size_t i = 1; i < am.intervals.size(); ++i) {
      const double x = X(am.intervals[i].start);
      d += "M" + Num(x) + " " + Num(mat_top) + "v" + Num(mat_h);
      if (have_arcs)
        d += "M" + Num(x) + " " + Num(plane_top) + "v" + Num(plane_h);
    }
    doc.Raw(
        "<path class=\"boundaries\" stroke=\"#2ca02c\" stroke-opacity=\"0.55\" "
        "stroke-width=\"0.8\" fill=\"none\" d=\"" +
        d + "\"/>\n");
  }

  // Kinetic intervals: alternating green blocks.
  doc.Text(L, ki_top - 6,
           "Kinetic intervals (" + std::to_string(am.num_intervals()) + ")",
           kPanelAttrs);
  for (int i = 0; i < am.num_intervals(); ++i) {
    const KineticInterval& ki = am.intervals[i];
    char title[128];
    std::snprintf(title, sizeof(title),
                  "kinetic interval %d: frames %d-%d (%.2f-%.2f s)", i + 1,
                  ki.start, ki.end - 1, ki.start / seq.fps, ki.end / seq.fps);
    doc.Rect(X(ki.start), ki_top, X(ki.end) - X(ki.start), band_h,
             std::string(" class=\"ki\" fill=\"") +
                 (i % 2 ? "#98df8a" : "#2ca02c") + "\"" +
                 (X(ki.end) - X(ki.start) >= 4
                      ? " stroke=\"#ffffff\" stroke-width=\"0.6\""
                      : ""),
             title);
  }
  doc.Text(L - 8, ki_top + 15, "intervals",
           " text-anchor=\"end\" font-size=\"11\"" + Attr("fill", kInk));
  doc.Text(L, gs_top - 6,
           "Gaussian segments of the body centroid (" +
               std::to_string(am.segments.size()) + ")",
           kPanelAttrs);
  for (size_t i = 0; i < am.segments.size(); ++i) {
    const FrameRange& s = am.segments[i];
    char title[128];
    std::snprintf(title, sizeof(title),
                  "Gaussian segment %zu: frames %d-%d (%.2f-%.2f s)", i + 1,
                  s.start, s.end - 1, s.start / seq.fps, s.end / seq.fps);
    doc.Rect(X(s.start), gs_top, X(s.end) - X(s.start), band_h,
             std::string(" class=\"gs\" fill=\"") +
                 (i % 2 ? "#aec7e8" : "#4e79a7") + "\"" +
                 (X(s.end) - X(s.start) >= 4
                      ? " stroke=\"#ffffff\" stroke-width=\"0.6\""
                      : ""),
             title);
  }
  doc.Text(L - 8, gs_top + 15, "segments",
           " text-anchor=\"end\" font-size=\"11\"" + Attr("fill", kInk));

  char axis_label[96];
  std::snprintf(axis_label, sizeof(axis_label),
                "time (s) — feature frames at %g Hz", seq.fps);
  TimeAxis(&doc, L, L + plot_w, axis_y, seconds, axis_label);

  if (int rc = WriteSvgOrFail(out, doc); rc != kExitOk) return rc;
  std::fprintf(stderr,
               "wrote %s: %d frames, %d kinetic intervals, %zu Gaussian "
               "segments\n",
               out.c_str(), n, am.num_intervals(), am.segments.size());
  return kExitOk;
}

// ---------------------------------------------------------------------------
// plot match

struct MatchRow {
  std::string heading;  // "Query" or "#1  label"
  std::vector<std::string> lines;
  std::string label, motion;
  int rank = 0;
  const FeatureSequence* seq = nullptr;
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
  std::string root = DefaultDataRoot();
  int poses = 6;
  double amc_fps = 120;
  bool features_only = false;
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
  flags.AddString("root", &root, "folder the index's motion names are under");
  flags.AddBool("features-only", &features_only,
                "draw database motions from the index features, never reload");
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC files");
  JointMapFlag joint_map;
  joint_map.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (index.empty()) return flags.UsageError("--index is required");
  if (out.empty()) return flags.UsageError("--out is required");
  if (int rc = joint_map.Load(); rc >= 0) return rc;
  if (flags.positional().size() != 1) {
    return flags.UsageError("exactly one QUERY file expected");
  }
  SearchOptions so;
  if (std::string e = search.ToOptions(&so); !e.empty()) {
    return flags.UsageError(e);
  }
  const int top = so.top_k;
  if (top < 1 || top > 20) return flags.UsageError("--top must be 1..20");
  if (poses < 0 || poses > 12) return flags.UsageError("--poses must be 0..12");
  View view;
  if (!ParseView(view_name, &view)) {
    return flags.UsageError("--view must be side, front or oblique");
  }

  StatusOr<std::unique_ptr<Database>> db = LoadIndex(index);
  if (!db.ok()) return ReportLoadError(db.status());
  const std::string& qpath = flags.positional()[0];
  StatusOr<LoadedBody> q = LoadBody(qpath, amc_fps, 0, joint_map.get());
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

  std::vector<MatchRow> rows;
  {
    MatchRow r;
    r.heading = "Query";
    r.label = GuessLabel(qpath);
    r.motion = qpath;
    r.seq = &query.seq;
    r.f0 = 0;
    r.f1 = query.seq.num_frames;
    r.full_body = true;
    r.body = q->body;
    r.ground = GroundY(r.body);
    r.s0 = 0;
    r.s1 = r.body.num_frames;
    char buf[128];
    std::snprintf(buf, sizeof(buf), "%d frames at %g Hz (%.2f s)",
                  r.body.num_frames, r.body.fps,
                  r.body.num_frames / r.body.fps);
    r.lines = {r.label, buf, Ellipsize(Basename(qpath), 44)};
    rows.push_back(std::move(r));
  }
  int reloaded = 0;
  std::deque<FeatureSequence> hit_seqs;  // stable addresses for rows
  for (size_t i = 0; i < hits.size(); ++i) {
    const Hit& h = hits[i];
    const MotionInfo& info = (*db)->info(h.motion);
    const MotionView view = (*db)->motion(h.motion);
    FeatureSequence& seq = hit_seqs.emplace_back();
    seq.fps = view.fps;
    seq.num_frames = view.num_frames;
    seq.dims = view.dims;
    seq.num_tracks = view.num_tracks;
    seq.body_size = view.body_size;
    seq.source_fps = info.source_fps;
    seq.features.assign(view.features.begin(), view.features.end());
    MatchRow r;
    r.rank = static_cast<int>(i + 1);
    r.label = info.label.empty() ? GuessLabel(info.name) : info.label;
    r.motion = info.name;
    r.heading = "#" + std::to_string(r.rank) + "  " + r.label;
    r.seq = &seq;
    const double k = seq.source_fps > 0 ? seq.fps / seq.source_fps : 1.0;
    r.f0 = std::clamp(static_cast<int>(std::floor(h.start_frame * k)), 0,
                      std::max(0, seq.num_frames - 1));
    r.f1 = std::clamp(static_cast<int>(std::ceil(h.end_frame * k)), r.f0 + 1,
                      seq.num_frames);
    if (!features_only &&
        ReloadBody(info, root, amc_fps, joint_map.get(), &r.body)) {
      r.full_body = true;
      r.ground = GroundY(r.body);
      r.s0 = std::clamp(h.start_frame, 0, r.body.num_frames - 1);
      r.s1 = std::clamp(h.end_frame, r.s0 + 1, r.body.num_frames);
      ++reloaded;
    }
    char d[64], w[160];
    std::snprintf(d, sizeof(d), "distance %.4g", h.distance);
    const double sfps = info.source_fps > 0 ? info.source_fps : 1;
    std::snprintf(w, sizeof(w), "frames %d–%d of %d (%.2f–%.2f s)",
                  h.start_frame, h.end_frame, info.source_frames,
                  h.start_frame / sfps, h.end_frame / sfps);
    r.lines = {d, w, Ellipsize(Basename(info.name), 44)};
    if (!r.full_body) r.lines.push_back("(drawn from index features)");
    rows.push_back(std::move(r));
  }

  // Trajectories: wrist and ankle heights above the lower ankle.
  const std::vector<int>& fj = FeatureJoints(dbo.normalize.feature_set);
  struct Curve {
    int joint;
    const char* name;
    const char* color;
  };
  std::vector<Curve> curves;
  for (const Curve& c : {Curve{kLWrist, "l wrist", "#1f77b4"},
                         Curve{kRWrist, "r wrist", "#d62728"},
                         Curve{kLAnkle, "l ankle", "#17becf"},
                         Curve{kRAnkle, "r ankle", "#ff7f0e"}}) {
    if (std::find(fj.begin(), fj.end(), c.joint) != fj.end())
      curves.push_back(c);
  }
  const float rw = dbo.normalize.root_weight;
  auto height = [&](const FeatureSequence& s, int f, int joint) {
    const int i =
        static_cast<int>(std::find(fj.begin(), fj.end(), joint) - fj.begin());
    const float* v = s.feature(f);
    return v[3 * i + 1] + (rw > 0 ? v[s.dims - kRootChannels] / rw : 0.0f);
  };
  double ymin = 1e30, ymax = -1e30;
  for (const MatchRow& r : rows) {
    for (int f = r.f0; f < r.f1; ++f) {
      for (const Curve& c : curves) {
        const double v = height(*r.seq, f, c.joint);
        ymin = std::min(ymin, v);
        ymax = std::max(ymax, v);
      }
    }
  }
  if (!(ymax > ymin)) {
    ymin -= 0.5;
    ymax += 0.5;
  }
  const std::vector<double> yticks = svg::NiceTicks(ymin, ymax, 3);
  ymin = std::min(ymin, yticks.front());
  ymax = std::max(ymax, yticks.back());

  // Layout.
  const double W = 1260, pose_x0 = 262, pose_w = 560;
  const double traj_x0 = pose_x0 + pose_w + 54, traj_w = W - traj_x0 - 24;
  const double row_h = 150, top_y = 92;
  const double H = top_y + row_h * rows.size() + 14;
  Document doc(W, H);
  doc.Text(20, 28,
           "Query " + Basename(qpath) + " and its top " +
               std::to_string(hits.size()) + " matches",
           kTitleAttrs);
  char sub[512];
  std::snprintf(sub, sizeof(sub),
                "index %s: %d motions · %s search · features %s at %g Hz · "
                "poses at the same fractions of each window%s",
                Basename(index).c_str(), (*db)->num_motions(),
                SearchMethodName(so.method),
                FeatureSetName(dbo.normalize.feature_set), dbo.normalize.fps,
                reloaded == static_cast<int>(hits.size())
                    ? " · full bodies reloaded from the data files"
                    : " · rows marked so drawn from index features");
  doc.Text(20, 47, sub, kSubAttrs);
  // Legend of the trajectory panel.
  {
    double lx = traj_x0;
    doc.Text(traj_x0, 66,
             "Height above the lower ankle (body sizes) over the window",
             " font-size=\"11\" font-weight=\"bold\"" + Attr("fill", kInk));
    for (const Curve& c : curves) {
      doc.Line(lx, 80, lx + 18, 80,
               Attr("stroke", c.color) + " stroke-width=\"2\"");
      doc.Text(lx + 22, 84, c.name, " font-size=\"11\"");
      lx += 28 + 5.6 * std::strlen(c.name);
    }
    doc.Line(lx, 80, lx + 18, 80,
             " stroke=\"#555555\" stroke-width=\"1.5\" "
             "stroke-dasharray=\"4,3\" stroke-opacity=\"0.6\"");
    doc.Text(lx + 22, 84, "query", " font-size=\"11\"");
    (void)lx;
    doc.Text(pose_x0, 84, "Key poses (left side blue, right side red)",
             " font-size=\"11\" font-weight=\"bold\"" + Attr("fill", kInk));
  }

  const std::vector<double> fractions =
      poses == 1 ? std::vector<double>{0.5} : [&] {
        std::vector<double> v;
        for (int i = 0; i < poses; ++i)
          v.push_back(static_cast<double>(i) / (poses - 1));
        return v;
      }();
  const MatchRow& qrow = rows[0];
  for (size_t ri = 0; ri < rows.size(); ++ri) {
    const MatchRow& r = rows[ri];
    const double ry = top_y + ri * row_h;
    if (ri == 0) {
      doc.Open("g", " class=\"query-row\"" + Attr("data-label", r.label) +
                        Attr("data-motion", r.motion));
    } else {
      doc.Open("g", " class=\"match-row\"" + Attr("data-rank", r.rank) +
                        Attr("data-label", r.label) +
                        Attr("data-motion", r.motion));
    }
    doc.Rect(8, ry + 2, W - 16, row_h - 4,
             std::string(" rx=\"6\" fill=\"") +
                 (ri == 0 ? "#eef3f8" : (ri % 2 ? "#ffffff" : "#f7f7f7")) +
                 "\" stroke=\"#dddddd\"");
    // Labels.
    doc.Text(22, ry + 30, r.heading,
             " font-size=\"15\" font-weight=\"bold\"" + Attr("fill", kInk));
    for (size_t li = 0; li < r.lines.size(); ++li) {
      const bool small = li >= 2;
      doc.Text(22, ry + 52 + 18 * li, r.lines[li],
               std::string(" font-size=\"") + (small ? "10" : "12") + "\"" +
                   Attr("fill", small ? "#777777" : "#333333"));
    }
    // Poses.
    if (poses > 0) {
      const double cell = pose_w / poses;
      const double base = ry + row_h - 16;
      const double fig_h = row_h - 34;
      for (int pi = 0; pi < poses; ++pi) {
        const double cx = pose_x0 + cell * (pi + 0.5);
        const double u = fractions[pi];
        Pose pose;
        double size, scale;
        if (r.full_body) {
          const int src =
              r.s0 + static_cast<int>(std::lround(u * (r.s1 - r.s0 - 1)));
          pose = PoseFromBody(r.body, src, r.ground);
          size = std::max(r.seq->body_size, 1e-3f);
        } else {
          const int f =
              r.f0 + static_cast<int>(std::lround(u * (r.f1 - r.f0 - 1)));
          pose = PoseFromFeatures(*r.seq, dbo.normalize.feature_set, rw, f);
          size = 1.0;
        }
        scale = fig_h / (1.12 * size);
        DrawPose(&doc, pose, cx, base, scale, size, view);
      }
      doc.Line(pose_x0, base, pose_x0 + pose_w, base, " stroke=\"#cccccc\"");
      doc.Text(
          pose_x0 + cell * 0.5, base + 12, "start",
          " text-anchor=\"middle\" font-size=\"9\"" + Attr("fill", kMuted));
      doc.Text(
          pose_x0 + pose_w - cell * 0.5, base + 12, "end",
          " text-anchor=\"middle\" font-size=\"9\"" + Attr("fill", kMuted));
    }
    // Trajectories.
    const double py0 = ry + 14, ph = row_h - 40;
    auto PX = [&](double u) { return traj_x0 + traj_w * u; };
    auto PY = [&](double v) { return py0 + ph * (ymax - v) / (ymax - ymin); };
    doc.Rect(traj_x0, py0, traj_w, ph, " fill=\"#ffffff\" stroke=\"#bbbbbb\"");
    for (double t : yticks) {
      doc.Line(traj_x0, PY(t), traj_x0 + traj_w, PY(t), Attr("stroke", kGrid));
      doc.Text(traj_x0 - 5, PY(t) + 3.5, svg::TickLabel(t),
               " text-anchor=\"end\" font-size=\"10\"" + Attr("fill", kMuted));
    }
    for (double u : fractions) {
      doc.Line(PX(u), py0, PX(u), py0 + ph,
               " stroke=\"#cccccc\" stroke-dasharray=\"2,3\"");
    }
    for (double u : {0.0, 0.5, 1.0}) {
      doc.Text(
          PX(u), py0 + ph + 13,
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
        pts.emplace_back(PX(u), PY(height(*m.seq, f, joint)));
      }
      return pts;
    };
    for (const Curve& c : curves) {
      if (ri > 0) {
        doc.Polyline(curve_points(qrow, c.joint),
                     " fill=\"none\"" + Attr("stroke", c.color) +
                         " stroke-width=\"1.3\" stroke-dasharray=\"4,3\" "
                         "stroke-opacity=\"0.55\"");
      }
      doc.Polyline(curve_points(r, c.joint),
                   " fill=\"none\"" + Attr("stroke", c.color) +
                       " stroke-width=\"1.9\" stroke-linejoin=\"round\"");
    }
    doc.Close("g");
  }

  if (int rc = WriteSvgOrFail(out, doc); rc != kExitOk) return rc;
  std::fprintf(stderr,
               "wrote %s: query and %zu matches (%d drawn as full "
               "bodies)\n",
               out.c_str(), hits.size(), reloaded);
  return kExitOk;
}

// ---------------------------------------------------------------------------
// plot curves

struct Record {
  int line = 0;
  std::map<std::string, std::string> strings;
  std::map<std::string, double> numbers;
};

// Reads one JSON line into a Record through nlohmann's SAX interface: the
// top-level strings and numbers; booleans, null and nested values are
// skipped. The line must be one object.
class RecordReader : public nlohmann::json_sax<Json> {
 public:
  explicit RecordReader(Record* rec) : rec_(rec) {}

  // False with *error set when the line is not one JSON object.
  static bool Read(const std::string& line, Record* rec, std::string* error) {
    RecordReader reader(rec);
    if (Json::sax_parse(line, &reader) && reader.error_.empty()) return true;
    *error = reader.error_.empty() ? "not one JSON object" : reader.error_;
    return false;
  }

  bool null() override { return Value(); }
  bool boolean(bool) override { return Value(); }
  bool number_integer(number_integer_t v) override { return Number(v); }
  bool number_unsigned(number_unsigned_t v) override { return Number(v); }
  bool number_float(number_float_t v, const string_t&) override {
    return Number(v);
  }
  bool string(string_t& v) override {
    if (depth_ == 1) rec_->strings[key_] = v;
    return Value();
  }
  bool binary(binary_t&) override { return Value(); }
  bool start_object(std::size_t) override { return Open(true); }
  bool end_object() override { return --depth_, true; }
  bool start_array(std::size_t) override { return Open(false); }
  bool end_array() override { return --depth_, true; }
  bool key(string_t& k) override {
    if (depth_ == 1) key_ = k;
    return true;
  }
  bool parse_error(std::size_t position, const std::string&,
                   const nlohmann::detail::exception& e) override {
    // "[json.exception.parse_error.101] parse error at line 1, column 9:
    // syntax error ..." -> "syntax error ..." with the column and last key.
    std::string what = e.what();
    const size_t colon = what.find(": ", what.find("column"));
    if (colon != std::string::npos) what = what.substr(colon + 2);
    error_ = what + " (column " + std::to_string(position) +
             (key_.empty() ? "" : ", after \"" + key_ + "\"") + ")";
    return false;
  }

 private:
  bool Open(bool object) {
    if (depth_ == 0 && !object) return Fail();
    ++depth_;
    return true;
  }
  // A value at depth 0 is a line that is not an object.
  bool Value() { return depth_ > 0 || Fail(); }
  bool Number(double v) {
    if (depth_ == 1) rec_->numbers[key_] = v;
    return Value();
  }
  bool Fail() {
    error_ = "expected '{' at the start of the line";
    return false;
  }

  Record* rec_;
  int depth_ = 0;
  std::string key_, error_;
};

// "median_ms" -> "median (ms)", "db_frames" -> "db frames".
std::string PrettyField(const std::string& field) {
  static const std::vector<std::pair<std::string, std::string>> kUnits = {
      {"_ms", "ms"}, {"_us", "µs"}, {"_ns", "ns"}, {"_seconds", "s"},
      {"_sec", "s"}, {"_s", "s"},   {"_mb", "MB"}, {"_kb", "KB"},
      {"_gb", "GB"}, {"_hz", "Hz"}, {"_pct", "%"}};
  std::string base = field, unit;
  for (const auto& [suffix, u] : kUnits) {
    if (base.size() > suffix.size() &&
        base.compare(base.size() - suffix.size(), suffix.size(), suffix) == 0) {
      base = base.substr(0, base.size() - suffix.size());
      unit = u;
      break;
    }
  }
  std::replace(base.begin(), base.end(), '_', ' ');
  return unit.empty() ? base : base + " (" + unit + ")";
}

std::vector<std::string> SplitComma(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string part; std::getline(in, part, ',');) {
    if (!part.empty()) out.push_back(part);
  }
  return out;
}

// A field's value as text (string as is, number compactly), or "".
std::string FieldText(const Record& r, const std::string& key, bool* found) {
  if (auto it = r.strings.find(key); it != r.strings.end()) {
    *found = true;
    return it->second;
  }
  if (auto it = r.numbers.find(key); it != r.numbers.end()) {
    *found = true;
    return Num(it->second, 6);
  }
  *found = false;
  return "";
}

int RunPlotCurves(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch plot curves IN.jsonl --out OUT.svg [--x FIELD] [--y FIELD] "
      "[--series FIELD] [--logx] [--logy] [--title T]",
      "Draws scaling curves from JSON lines (one flat object per line, e.g.\n"
      "{\"workload\":\"query\",\"method\":\"two-level\",\"db_frames\":100000,"
      "\"median_ms\":1.2}):\none polyline per distinct --series value (several "
      "fields joined by commas\nmake a combined series), points sorted by x. "
      "Other keys, booleans, null and\nnested values are ignored; lines "
      "without "
      "numeric x and y are skipped. A\nmalformed line is an error naming it.");
  std::string out, xf = "db_frames", yf = "median_ms", sf = "method", title;
  std::string xlabel, ylabel;
  std::vector<std::string> where;
  bool logx = false, logy = false;
  flags.AddString("out", &out, "output SVG file (required)");
  flags.AddString("x", &xf, "numeric field on the x axis");
  flags.AddString("y", &yf, "numeric field on the y axis");
  flags.AddString("series", &sf, "field(s) naming the series, comma separated");
  flags.AddList("where", &where, "keep lines whose FIELD=VALUE (repeatable)");
  flags.AddBool("logx", &logx, "logarithmic x axis");
  flags.AddBool("logy", &logy, "logarithmic y axis");
  flags.AddString("title", &title, "figure title (default: y vs x)");
  flags.AddString("xlabel", &xlabel, "x axis label (default from the field)");
  flags.AddString("ylabel", &ylabel, "y axis label (default from the field)");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().size() != 1) {
    return flags.UsageError("expected one IN.jsonl file");
  }
  if (out.empty()) return flags.UsageError("--out is required");
  std::vector<std::pair<std::string, std::string>> filters;
  for (const std::string& w : where) {
    const size_t eq = w.find('=');
    if (eq == std::string::npos || eq == 0) {
      return flags.UsageError("--where must be FIELD=VALUE, got '" + w + "'");
    }
    filters.emplace_back(w.substr(0, eq), w.substr(eq + 1));
  }
  const std::vector<std::string> series_fields = SplitComma(sf);
  const std::string& in = flags.positional()[0];
  std::ifstream f(in);
  if (!f) {
    std::fprintf(stderr, "error: %s: cannot open\n", in.c_str());
    return kExitBadInput;
  }
  struct Series {
    std::string name;
    svg::Points pts;  // data units
  };
  std::vector<Series> series;
  std::map<std::string, int> series_index;
  int lineno = 0, records = 0, skipped = 0, nonpositive = 0;
  for (std::string line; std::getline(f, line);) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    Record rec;
    rec.line = lineno;
    std::string error;
    if (!RecordReader::Read(line, &rec, &error)) {
      std::fprintf(stderr, "error: %s:%d: malformed JSON line: %s\n",
                   in.c_str(), lineno, error.c_str());
      return kExitBadInput;
    }
    ++records;
    bool keep = true;
    for (const auto& [k, v] : filters) {
      bool found;
      keep = keep && FieldText(rec, k, &found) == v && found;
    }
    if (!keep) continue;
    const auto xi = rec.numbers.find(xf), yi = rec.numbers.find(yf);
    if (xi == rec.numbers.end() || yi == rec.numbers.end() ||
        !std::isfinite(xi->second) || !std::isfinite(yi->second)) {
      ++skipped;
      continue;
    }
    if ((logx && xi->second <= 0) || (logy && yi->second <= 0)) {
      ++nonpositive;
      continue;
    }
    std::string name;
    for (size_t i = 0; i < series_fields.size(); ++i) {
      bool found;
      const std::string v = FieldText(rec, series_fields[i], &found);
      if (i > 0) name += " / ";
      name += found ? v : "(no " + series_fields[i] + ")";
    }
    if (series_fields.empty()) name = yf;
    auto [it, inserted] =
        series_index.emplace(name, static_cast<int>(series.size()));
    if (inserted) series.push_back({name, {}});
    series[it->second].pts.emplace_back(xi->second, yi->second);
  }
  if (series.empty()) {
    std::fprintf(stderr,
                 "error: %s: no line (of %d) has numeric \"%s\" and \"%s\"%s\n",
                 in.c_str(), records, xf.c_str(), yf.c_str(),
                 filters.empty() ? "" : " after --where");
    return kExitBadInput;
  }
  if (skipped > 0) {
    std::fprintf(stderr,
                 "note: skipped %d line(s) without numeric \"%s\" and "
                 "\"%s\"\n",
                 skipped, xf.c_str(), yf.c_str());
  }
  if (nonpositive > 0) {
    std::fprintf(stderr, "note: skipped %d point(s) <= 0 on a log axis\n",
                 nonpositive);
  }
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (Series& s : series) {
    std::stable_sort(
        s.pts.begin(), s.pts.end(),
        [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [x, y] : s.pts) {
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  }
  // Axis ranges (in transformed units for log axes).
  struct Axis {
    bool log;
    double lo, hi;              // transformed
    std::vector<double> ticks;  // data units
    double T(double v) const { return log ? std::log10(v) : v; }
  };
  auto make_axis = [](bool log, double lo, double hi, bool from_zero) {
    Axis a{log, 0, 0, {}};
    if (log) {
      double l = std::log10(lo), h = std::log10(hi);
      if (h - l < 1e-9) {
        l -= 0.5;
        h += 0.5;
      }
      const double pad = 0.04 * (h - l);
      a.lo = l - pad;
      a.hi = h + pad;
      a.ticks = svg::LogTicks(std::pow(10, a.lo), std::pow(10, a.hi));
      if (a.ticks.size() < 2) {
        a.ticks = svg::NiceTicks(std::pow(10, a.lo), std::pow(10, a.hi), 4);
        a.ticks.erase(std::remove_if(a.ticks.begin(), a.ticks.end(),
                                     [](double t) { return t <= 0; }),
                      a.ticks.end());
      }
    } else {
      if (from_zero && lo > 0 && lo < 0.5 * hi) lo = 0;
      if (hi - lo < 1e-12 * std::max(1.0, std::abs(hi))) {
        lo -= std::max(0.5, std::abs(lo) * 0.1);
        hi += std::max(0.5, std::abs(hi) * 0.1);
      }
      a.ticks = svg::NiceTicks(lo, hi, 6);
      const double pad = lo == 0 ? 0 : 0.03 * (hi - lo);
      a.lo = std::min(lo - pad, a.ticks.front());
      a.hi = std::max(hi + 0.03 * (hi - lo), a.ticks.back());
    }
    return a;
  };
  const Axis ax = make_axis(logx, x0, x1, false);
  const Axis ay = make_axis(logy, y0, y1, true);

  size_t longest = 0;
  for (const Series& s : series) longest = std::max(longest, s.name.size());
  const double legend_w = std::clamp(40.0 + 6.6 * (longest + 6), 150.0, 360.0);
  const double W = 760 + legend_w, H = 540;
  const double L = 84, T = 64, plot_w = W - L - legend_w - 24,
               plot_h = H - T - 70;
  auto PX = [&](double v) {
    return L + plot_w * (ax.T(v) - ax.lo) / (ax.hi - ax.lo);
  };
  auto PY = [&](double v) {
    return T + plot_h * (1 - (ay.T(v) - ay.lo) / (ay.hi - ay.lo));
  };
  Document doc(W, H);
  if (title.empty()) title = PrettyField(yf) + " vs " + PrettyField(xf);
  doc.Text(L, 30, title, kTitleAttrs);
  std::string sub =
      Basename(in) + " · " + std::to_string(series.size()) + " series by " + sf;
  for (const auto& [k, v] : filters) sub += " · " + k + " = " + v;
  if (logx || logy) {
    sub += std::string(" · log ") + (logx && logy ? "x and y"
                                     : logx       ? "x"
                                                  : "y");
  }
  doc.Text(L, 49, sub, kSubAttrs);
  doc.Rect(L, T, plot_w, plot_h, " fill=\"#fbfbfb\" stroke=\"none\"");
  // Grid and ticks (minor grid lines on log axes).
  if (ax.log) {
    for (double t :
         svg::LogMinorTicks(std::pow(10, ax.lo), std::pow(10, ax.hi))) {
      doc.Line(PX(t), T, PX(t), T + plot_h, " stroke=\"#f0f0f0\"");
    }
  }
  if (ay.log) {
    for (double t :
         svg::LogMinorTicks(std::pow(10, ay.lo), std::pow(10, ay.hi))) {
      doc.Line(L, PY(t), L + plot_w, PY(t), " stroke=\"#f0f0f0\"");
    }
  }
  for (double t : ax.ticks) {
    const double x = PX(t);
    if (x < L - 0.5 || x > L + plot_w + 0.5) continue;
    doc.Line(x, T, x, T + plot_h, Attr("stroke", kGrid));
    doc.Line(x, T + plot_h, x, T + plot_h + 5, Attr("stroke", kInk));
    doc.Text(x, T + plot_h + 19, svg::TickLabel(t),
             " text-anchor=\"middle\" font-size=\"11\"" + Attr("fill", kInk));
  }
  for (double t : ay.ticks) {
    const double yy = PY(t);
    if (yy < T - 0.5 || yy > T + plot_h + 0.5) continue;
    doc.Line(L, yy, L + plot_w, yy, Attr("stroke", kGrid));
    doc.Line(L - 5, yy, L, yy, Attr("stroke", kInk));
    doc.Text(L - 8, yy + 4, svg::TickLabel(t),
             " text-anchor=\"end\" font-size=\"11\"" + Attr("fill", kInk));
  }
  doc.Line(L, T + plot_h, L + plot_w, T + plot_h, Attr("stroke", kInk));
  doc.Line(L, T, L, T + plot_h, Attr("stroke", kInk));
  doc.Text(L + plot_w / 2, H - 22, xlabel.empty() ? PrettyField(xf) : xlabel,
           " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk));
  const std::string yl = ylabel.empty() ? PrettyField(yf) : ylabel;
  doc.Text(0, 0, yl,
           " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk) +
               " transform=\"translate(" + Num(24) + "," + Num(T + plot_h / 2) +
               ") rotate(-90)\"");
  // Series.
  for (size_t si = 0; si < series.size(); ++si) {
    const Series& s = series[si];
    const char* color = svg::Palette(static_cast<int>(si));
    svg::Points px;
    for (const auto& [x, y] : s.pts) px.emplace_back(PX(x), PY(y));
    doc.Open("g", " class=\"curve\"" + Attr("data-series", s.name));
    doc.Polyline(px, " class=\"series\"" + Attr("data-series", s.name) +
                         " fill=\"none\"" + Attr("stroke", color) +
                         " stroke-width=\"2.2\" stroke-linejoin=\"round\"");
    for (size_t i = 0; i < px.size(); ++i) {
      doc.Circle(
          px[i].first, px[i].second, 3.6,
          " fill=\"#ffffff\"" + Attr("stroke", color) + " stroke-width=\"2\"",
          s.name + ": " + xf + " = " + Num(s.pts[i].first, 6) + ", " + yf +
              " = " + Num(s.pts[i].second, 6));
    }
    doc.Close("g");
  }
  // Legend.
  const double lx = L + plot_w + 24;
  doc.Text(lx, T + 4, PrettyField(sf),
           " font-size=\"12\" font-weight=\"bold\"" + Attr("fill", kInk));
  for (size_t si = 0; si < series.size(); ++si) {
    const double ly = T + 24 + 20 * si;
    const char* color = svg::Palette(static_cast<int>(si));
    doc.Line(lx, ly, lx + 22, ly,
             Attr("stroke", color) + " stroke-width=\"2.2\"");
    doc.Circle(
        lx + 11, ly, 3.6,
        " fill=\"#ffffff\"" + Attr("stroke", color) + " stroke-width=\"2\"");
    doc.Text(
        lx + 30, ly + 4,
        series[si].name + "  (" + std::to_string(series[si].pts.size()) + ")",
        " font-size=\"12\"" + Attr("fill", kInk));
  }
  if (int rc = WriteSvgOrFail(out, doc); rc != kExitOk) return rc;
  std::fprintf(stderr, "wrote %s: %zu series from %d lines\n", out.c_str(),
               series.size(), records);
  return kExitOk;
}

void PrintPlotUsage(std::FILE* out) {
  std::fprintf(out,
               "usage: kinematch plot FIGURE [options]\n\n"
               "Writes an SVG figure.\n\nfigures:\n"
               "  intervals FILE --out OUT.svg     feature matrix, kinetic "
               "intervals and\n"
               "                                   Gaussian segments of one "
               "motion (Fig. 3)\n"
               "  match --index INDEX QUERY --out OUT.svg\n"
               "                                   a query beside its top K "
               "matches\n"
               "  curves IN.jsonl --out OUT.svg    scaling curves from bench "
               "JSON lines\n"
               "  pareto IN.jsonl --out OUT.svg    time-recall Pareto frontier "
               "(bench query)\n\n"
               "`kinematch plot FIGURE --help` lists its options.\n");
}

}  // namespace

int RunPlot(const std::vector<std::string>& args) {
  if (args.empty()) {
    PrintPlotUsage(stderr);
    return kExitUsage;
  }
  const std::string& figure = args[0];
  if (figure == "--help" || figure == "-h" || figure == "help") {
    PrintPlotUsage(stdout);
    return kExitOk;
  }
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  if (figure == "intervals") return RunPlotIntervals(rest);
  if (figure == "match") return RunPlotMatch(rest);
  if (figure == "curves") return RunPlotCurves(rest);
  if (figure == "pareto") return RunPlotPareto(rest);
  std::fprintf(stderr, "error: unknown figure '%s'\n\n", figure.c_str());
  PrintPlotUsage(stderr);
  return kExitUsage;
}

}  // namespace kinematch::tools
