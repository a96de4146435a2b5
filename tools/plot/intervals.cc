// tools/plot/intervals.cc: `kinematch plot intervals FILE`, the paper's
// Fig. 3: stick-figure poses over the feature matrix of one motion (track
// coordinates as a grey gradient, one row per joint axis), the arc plane of
// each joint in each kinetic interval, the kinetic-interval segmentation as
// alternating green blocks and the Gaussian segments as a second band, on a
// time axis.
//
// Build: RunPlotIntervals parses the flags, loads and analyses the motion.
// Lay out: LayOutIntervals places the panels from the motion's size. Draw:
// one function per panel, top to bottom.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/analysis.h"
#include "core/features.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/plot/plot.h"
#include "tools/plot/svg.h"

namespace kinematch::tools::plot {

namespace {

using svg::Attr;
using svg::Document;
using svg::Num;

// What the figure shows, from the build step.
struct IntervalsFigure {
  std::string path;
  const BodyMotion* body = nullptr;  // as loaded (source rate)
  const AnalyzedMotion* am = nullptr;
  DatabaseOptions options;
  int poses = 6;
  View view = View::kSide;
};

// The panels' positions (px), from top to bottom.
struct IntervalsLayout {
  double W = 1200, L = 118, R = 96, plot_w = 0;
  int n = 0;  // feature frames
  int tracks = 0, rows = 0;
  double rh = 0;  // feature-matrix row height
  double ph = 0;  // arc-plane row height
  double pose_top = 0, pose_h = 0;
  double mat_top = 0, mat_h = 0;
  double plane_top = 0, plane_h = 0;
  double ki_top = 0, band_h = 22, gs_top = 0;
  double axis_y = 0, H = 0;
  bool have_arcs = false;

  double X(double frame) const { return L + plot_w * frame / n; }
};

IntervalsLayout LayOutIntervals(const IntervalsFigure& fig) {
  const AnalyzedMotion& am = *fig.am;
  IntervalsLayout lay;
  lay.plot_w = lay.W - lay.L - lay.R;
  lay.n = am.seq.num_frames;
  lay.tracks = am.seq.num_tracks;
  lay.have_arcs = !am.intervals.empty() && !am.intervals[0].arcs.empty();
  lay.rows = lay.tracks * 3;
  lay.rh = std::clamp(std::floor(300.0 / lay.rows), 4.0, 14.0);
  lay.ph = std::clamp(std::floor(110.0 / lay.tracks), 5.0, 16.0);
  double y = 64;
  lay.pose_h = fig.poses > 0 ? 132 : 0;
  lay.pose_top = y;
  if (fig.poses > 0) y += lay.pose_h + 34;
  lay.mat_top = y + 18;
  lay.mat_h = lay.rows * lay.rh;
  y = lay.mat_top + lay.mat_h;
  lay.plane_top = y + 30;
  lay.plane_h = lay.have_arcs ? lay.tracks * lay.ph : 0;
  if (lay.have_arcs) y = lay.plane_top + lay.plane_h;
  lay.ki_top = y + 30;
  lay.gs_top = lay.ki_top + lay.band_h + 28;
  lay.axis_y = lay.gs_top + lay.band_h + 8;
  lay.H = lay.axis_y + 64;
  return lay;
}

void DrawIntervalsTitle(Document* doc, const IntervalsFigure& fig,
                        const IntervalsLayout& lay) {
  const AnalyzedMotion& am = *fig.am;
  const FeatureSequence& seq = am.seq;
  const int n = lay.n;
  doc->Text(lay.L, 28,
            "Kinetic-interval decomposition of " + Basename(fig.path),
            kTitleAttrs);
  char sub[512];
  std::snprintf(
      sub, sizeof(sub),
      "%d frames at %g Hz (%.2f s) · feature set %s · tau %g body "
      "sizes · %s · %d kinetic intervals · %zu Gaussian segments",
      n, seq.fps, n / seq.fps, EnumName(fig.options.normalize.feature_set),
      fig.options.ki.tau,
      EffectiveKiOptions(fig.options).max_frames > 0
          ? ("intervals capped at " +
             std::to_string(EffectiveKiOptions(fig.options).max_frames) +
             " frames")
                .c_str()
          : "no interval cap",
      am.num_intervals(), am.segments.size());
  doc->Text(lay.L, 47, sub, kSubAttrs);
}

// Fig. 3a: key poses, each at its own time, with a dashed line down to the
// matrix.
void DrawKeyPoses(Document* doc, const IntervalsFigure& fig,
                  const IntervalsLayout& lay) {
  if (fig.poses <= 0) return;
  const BodyMotion& body = *fig.body;
  const FeatureSequence& seq = fig.am->seq;
  const double L = lay.L, plot_w = lay.plot_w;
  const float ground = GroundY(body);
  const double size = std::max(seq.body_size, 1e-3f);
  const double scale = (lay.pose_h - 8) / (1.12 * size);
  const double base = lay.pose_top + lay.pose_h;
  doc->Line(L, base, L + plot_w, base, Attr("stroke", "#cccccc"));
  for (int f : SpreadFrames(lay.n, fig.poses)) {
    const int src =
        std::clamp(static_cast<int>(std::lround(f * body.fps / seq.fps)), 0,
                   body.num_frames - 1);
    const double x = lay.X(f + 0.5);
    const double cx = std::clamp(x, L + 30, L + plot_w - 30);
    doc->Open("g", " class=\"pose\"" + Attr("data-frame", f));
    DrawPose(doc, PoseFromBody(body, src, ground), cx, base, scale, size,
             fig.view);
    doc->Close("g");
    char label[64];
    std::snprintf(label, sizeof(label), "frame %d · %.2f s", f, f / seq.fps);
    doc->Text(
        cx, base + 15, label,
        " text-anchor=\"middle\" font-size=\"11\"" + Attr("fill", kMuted));
    doc->Line(x, base + 20, x, lay.mat_top,
              " stroke=\"#999999\" stroke-dasharray=\"2,3\"");
  }
}

// The matrix's grey for a coordinate / bone length v in [-1, 1], in 16 steps.
std::string Gray(double v) {
  const int levels = 16;
  const double q =
      std::round((std::clamp(v, -1.0, 1.0) + 1) / 2 * (levels - 1)) /
      (levels - 1);
  const double g = 0.10 + 0.85 * q;
  return svg::Rgb(g, g, g);
}

// The mean length of each track's vector over the motion (its bone length).
std::vector<double> TrackRadii(const FeatureSequence& seq) {
  std::vector<double> radius(seq.num_tracks, 0);
  for (int f = 0; f < seq.num_frames; ++f) {
    for (int t = 0; t < seq.num_tracks; ++t) {
      const float* p = seq.track(f) + 3 * t;
      radius[t] += std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    }
  }
  for (double& r : radius) r = std::max(r / seq.num_frames, 1e-6);
  return radius;
}

// The matrix cells: per track and axis, the mean coordinate / bone length
// over each column of frames, equal shades merged along the row.
void FeatureCells(const FeatureSequence& seq, const IntervalsLayout& lay,
                  svg::CellBatch* cells) {
  const int n = lay.n;
  const std::vector<double> radius = TrackRadii(seq);
  // Columns: at most one per pixel and about 9000 cells in all (the file
  // stays small for long motions and the 'all' set).
  const int bins = std::min(
      {n, static_cast<int>(lay.plot_w), std::max(120, 9000 / lay.rows)});
  for (int t = 0; t < lay.tracks; ++t) {
    for (int k = 0; k < 3; ++k) {
      const double ry = lay.mat_top + (3 * t + k) * lay.rh;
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
          fill = Gray(sum / (f1 - f0) / radius[t]);
        }
        if (b == bins || fill != run_fill) {
          if (b > 0) {
            const double xa = lay.L + lay.plot_w * run_start / bins;
            const double xb = lay.L + lay.plot_w * b / bins;
            cells->Add(xa, ry, xb - xa + 0.25, lay.rh, run_fill);
          }
          run_start = b;
          run_fill = fill;
        }
      }
    }
  }
}

void DrawGrayBar(Document* doc, const IntervalsLayout& lay) {
  const double cx = lay.L + lay.plot_w + 26, ch = std::min(lay.mat_h, 160.0);
  const double top = lay.mat_top;
  doc->Raw(
      "<defs><linearGradient id=\"graybar\" x1=\"0\" y1=\"1\" x2=\"0\" "
      "y2=\"0\"><stop offset=\"0\" stop-color=\"" +
      Gray(-1) + "\"/><stop offset=\"1\" stop-color=\"" + Gray(1) +
      "\"/></linearGradient></defs>\n");
  doc->Rect(cx, top, 12, ch, " fill=\"url(#graybar)\" stroke=\"#444444\"");
  doc->Text(cx + 16, top + 9, "+1", " font-size=\"10\"");
  doc->Text(cx + 16, top + ch / 2 + 3, "0", " font-size=\"10\"");
  doc->Text(cx + 16, top + ch, "−1", " font-size=\"10\"");
  doc->Text(cx - 4, top + ch + 14, "coordinate",
            " font-size=\"10\"" + Attr("fill", kMuted));
  doc->Text(cx - 4, top + ch + 26, "÷ bone",
            " font-size=\"10\"" + Attr("fill", kMuted));
}

// The feature matrix with its joint and axis labels and its colour bar.
void DrawFeatureMatrix(Document* doc, const IntervalsFigure& fig,
                       const IntervalsLayout& lay) {
  const double L = lay.L, plot_w = lay.plot_w, rh = lay.rh;
  const std::vector<int>& joints =
      FeatureJoints(fig.options.normalize.feature_set);
  doc->Text(L, lay.mat_top - 6,
            "Feature matrix: joint minus parent (heading frame) ÷ bone length",
            kPanelAttrs);
  svg::CellBatch cells;
  FeatureCells(fig.am->seq, lay, &cells);
  doc->Open("g", " class=\"feature-matrix\" shape-rendering=\"crispEdges\"");
  cells.Emit(doc);
  doc->Close("g");
  for (int t = 0; t < lay.tracks; ++t) {
    const double ry = lay.mat_top + 3 * t * rh;
    if (t > 0)
      doc->Line(L, ry, L + plot_w, ry,
                " stroke=\"#ffffff\" stroke-width=\"1\"");
    doc->Text(L - (rh >= 9 ? 22 : 8), ry + 1.5 * rh + 4,
              BodyJointName(joints[t]),
              " text-anchor=\"end\" font-size=\"11\"" + Attr("fill", kInk));
    if (rh >= 9) {
      for (int k = 0; k < 3; ++k) {
        doc->Text(
            L - 6, ry + (k + 0.5) * rh + 3.5, std::string(1, "xyz"[k]),
            " text-anchor=\"end\" font-size=\"9\"" + Attr("fill", kMuted));
      }
    }
  }
  doc->Rect(L, lay.mat_top, plot_w, lay.mat_h,
            " fill=\"none\" stroke=\"#444444\"");
  DrawGrayBar(doc, lay);
}

// The arc plane normal of each joint per kinetic interval, equal colours
// merged along the row.
void DrawArcPlanes(Document* doc, const IntervalsFigure& fig,
                   const IntervalsLayout& lay) {
  if (!lay.have_arcs) return;
  const AnalyzedMotion& am = *fig.am;
  const double ph = lay.ph;
  const std::vector<int>& joints =
      FeatureJoints(fig.options.normalize.feature_set);
  doc->Text(lay.L, lay.plane_top - 6,
            "Arc plane of each joint per kinetic interval (colour = |normal|: "
            "lateral x red, up y green, forward z blue)",
            kPanelAttrs);
  svg::CellBatch planes;
  auto color = [](const Eigen::Vector3f& normal) {
    const Eigen::Vector3f a = normal.cwiseAbs();
    auto q = [](float v) { return 0.3 + 0.62 * std::round(v * 4) / 4; };
    return svg::Rgb(q(a.x()), q(a.y()), q(a.z()));
  };
  for (int t = 0; t < lay.tracks; ++t) {
    int run = 0;
    for (int i = 1; i <= am.num_intervals(); ++i) {
      const std::string c = color(am.intervals[run].arcs[t].normal);
      if (i < am.num_intervals() &&
          color(am.intervals[i].arcs[t].normal) == c) {
        continue;
      }
      const double xa = lay.X(am.intervals[run].start);
      planes.Add(xa, lay.plane_top + t * ph,
                 lay.X(am.intervals[i - 1].end) - xa + 0.25, ph, c);
      run = i;
    }
  }
  doc->Open("g", " class=\"planes\" shape-rendering=\"crispEdges\"");
  planes.Emit(doc);
  doc->Close("g");
  for (int t = 0; t < lay.tracks; ++t) {
    if (ph >= 8) {
      doc->Text(lay.L - 8, lay.plane_top + (t + 0.5) * ph + 4,
                BodyJointName(joints[t]),
                " text-anchor=\"end\" font-size=\"10\"" + Attr("fill", kInk));
    }
  }
  doc->Rect(lay.L, lay.plane_top, lay.plot_w, lay.plane_h,
            " fill=\"none\" stroke=\"#444444\"");
}

// Interval boundaries across the matrix and the plane rows (when they are
// far enough apart to read).
void DrawBoundaries(Document* doc, const IntervalsFigure& fig,
                    const IntervalsLayout& lay) {
  const AnalyzedMotion& am = *fig.am;
  if (lay.plot_w / std::max(1, am.num_intervals()) < 6) return;
  std::string d;
  for (size_t i = 1; i < am.intervals.size(); ++i) {
    const double x = lay.X(am.intervals[i].start);
    d += "M" + Num(x) + " " + Num(lay.mat_top) + "v" + Num(lay.mat_h);
    if (lay.have_arcs)
      d += "M" + Num(x) + " " + Num(lay.plane_top) + "v" + Num(lay.plane_h);
  }
  doc->Raw(
      "<path class=\"boundaries\" stroke=\"#2ca02c\" stroke-opacity=\"0.55\" "
      "stroke-width=\"0.8\" fill=\"none\" d=\"" +
      d + "\"/>\n");
}

// One band of alternating blocks (kinetic intervals or Gaussian segments),
// each with a tooltip naming it and its frames.
struct Band {
  const char* panel;      // the panel title, before " (count)"
  const char* row_label;  // left of the band
  const char* css_class;
  const char* fills[2];  // even, odd blocks
  const char* item;      // the tooltip's name of one block
};

void DrawBand(Document* doc, const IntervalsLayout& lay, double fps, double top,
              const Band& band, const std::vector<FrameRange>& ranges) {
  doc->Text(
      lay.L, top - 6,
      std::string(band.panel) + " (" + std::to_string(ranges.size()) + ")",
      kPanelAttrs);
  for (size_t i = 0; i < ranges.size(); ++i) {
    const FrameRange& r = ranges[i];
    char title[128];
    std::snprintf(title, sizeof(title), "%s %zu: frames %d-%d (%.2f-%.2f s)",
                  band.item, i + 1, r.start, r.end - 1, r.start / fps,
                  r.end / fps);
    const double w = lay.X(r.end) - lay.X(r.start);
    doc->Rect(lay.X(r.start), top, w, lay.band_h,
              std::string(" class=\"") + band.css_class + "\" fill=\"" +
                  band.fills[i % 2] + "\"" +
                  (w >= 4 ? " stroke=\"#ffffff\" stroke-width=\"0.6\"" : ""),
              title);
  }
  doc->Text(lay.L - 8, top + 15, band.row_label,
            " text-anchor=\"end\" font-size=\"11\"" + Attr("fill", kInk));
}

void DrawBands(Document* doc, const IntervalsFigure& fig,
               const IntervalsLayout& lay) {
  const AnalyzedMotion& am = *fig.am;
  std::vector<FrameRange> intervals;
  for (const KineticInterval& ki : am.intervals) {
    intervals.push_back({ki.start, ki.end});
  }
  DrawBand(doc, lay, am.seq.fps, lay.ki_top,
           {"Kinetic intervals",
            "intervals",
            "ki",
            {"#2ca02c", "#98df8a"},
            "kinetic interval"},
           intervals);
  DrawBand(doc, lay, am.seq.fps, lay.gs_top,
           {"Gaussian segments of the body centroid",
            "segments",
            "gs",
            {"#4e79a7", "#aec7e8"},
            "Gaussian segment"},
           am.segments);
}

}  // namespace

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
  IntervalsFigure fig;
  std::string out;
  std::string view_name = "side";
  double amc_fps = kDefaultAmcFps;
  AnalysisFlags analysis;
  flags.AddString("out", &out, "output SVG file (required)");
  flags.AddInt("poses", &fig.poses, "stick figures drawn on top (0 = none)");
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
  if (fig.poses < 0 || fig.poses > 24) {
    return flags.UsageError("--poses must be 0..24");
  }
  if (!ParseEnum(view_name, &fig.view)) {
    return flags.UsageError("--view must be side, front or oblique");
  }
  if (std::string e = analysis.ToOptions(&fig.options); !e.empty()) {
    return flags.UsageError(e);
  }
  fig.path = flags.positional()[0];
  StatusOr<LoadedBody> loaded = LoadBody(fig.path, amc_fps, 0, joint_map.get());
  if (!loaded.ok()) return ReportLoadError(loaded.status());
  const AnalyzedMotion am = AnalyzeMotion(loaded->body, fig.options);
  fig.body = &loaded->body;
  fig.am = &am;
  const int n = am.seq.num_frames;
  if (n < 2) {
    std::fprintf(stderr, "error: %s: only %d feature frame(s) at %g Hz\n",
                 fig.path.c_str(), n, am.seq.fps);
    return kExitBadInput;
  }

  const IntervalsLayout lay = LayOutIntervals(fig);
  Document doc(lay.W, lay.H);
  DrawIntervalsTitle(&doc, fig, lay);
  DrawKeyPoses(&doc, fig, lay);
  DrawFeatureMatrix(&doc, fig, lay);
  DrawArcPlanes(&doc, fig, lay);
  DrawBoundaries(&doc, fig, lay);
  DrawBands(&doc, fig, lay);
  char axis_label[96];
  std::snprintf(axis_label, sizeof(axis_label),
                "time (s) — feature frames at %g Hz", am.seq.fps);
  TimeAxis(&doc, lay.L, lay.L + lay.plot_w, lay.axis_y, n / am.seq.fps,
           axis_label);

  if (int rc = WriteSvgOrFail(out, doc); rc != kExitOk) return rc;
  std::fprintf(stderr,
               "wrote %s: %d frames, %d kinetic intervals, %zu Gaussian "
               "segments\n",
               out.c_str(), n, am.num_intervals(), am.segments.size());
  return kExitOk;
}

}  // namespace kinematch::tools::plot
