// tools/plot/plot.h: what the `kinematch plot` figures share
// (tools/commands/plot.cc dispatches to plot_intervals.cc, plot_match.cc and
// plot_curves.cc): the house colours, stick figures, a time axis, writing the
// SVG file.
//
// Each figure is three steps: build (parse the flags, load and analyse),
// lay out (sizes and positions from the data), draw (one function per
// panel, appending to an svg::Document in a fixed order).
//
// Thread safety: plain functions.

#ifndef KINEMATCH_TOOLS_PLOT_PLOT_H_
#define KINEMATCH_TOOLS_PLOT_PLOT_H_

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "core/analysis.h"
#include "core/enum_names.h"
#include "core/features.h"
#include "core/motion.h"
#include "core/status.h"
#include "tools/plot/svg.h"

namespace kinematch::tools::plot {

inline constexpr char kInk[] = "#222222";
inline constexpr char kMuted[] = "#666666";
inline constexpr char kGrid[] = "#e3e3e3";
inline constexpr char kTitleAttrs[] =
    " font-size=\"17\" font-weight=\"bold\" fill=\"#222222\"";
inline constexpr char kSubAttrs[] = " font-size=\"12\" fill=\"#555555\"";
inline constexpr char kPanelAttrs[] =
    " font-size=\"12\" font-weight=\"bold\" fill=\"#333333\"";

// The figures (`kinematch plot FIGURE ARGS`).
int RunPlotIntervals(const std::vector<std::string>& args);
int RunPlotMatch(const std::vector<std::string>& args);
int RunPlotCurves(const std::vector<std::string>& args);

// Writes the document to `path`; kExitOk, or kExitBadInput after printing
// why it could not.
int WriteSvgOrFail(const std::string& path, const svg::Document& doc);
// Prints the error; kExitBadInput.
int ReportLoadError(const Status& s);

std::string Basename(const std::string& path);
// The end of s in at most max_chars characters ("..." + tail).
std::string Ellipsize(const std::string& s, size_t max_chars);

// A pose in the body's heading frame: x to the body's left, y up (above the
// ground), z forward. Units are the caller's (metres or body sizes).
struct Pose {
  std::array<Eigen::Vector3f, kBodyJointCount> p;
  std::array<bool, kBodyJointCount> valid{};
};

// Lowest y over the motion (the ground).
float GroundY(const BodyMotion& body);
Pose PoseFromBody(const BodyMotion& body, int frame, float ground_y);
// The normalised features of a frame (feature-set joints relative to the
// pelvis, heading frame, body sizes); the pelvis stands at the stored root
// height.
Pose PoseFromFeatures(const MotionView& seq, FeatureSet set, float root_weight,
                      int frame);

enum class View { kSide, kFront, kOblique };

}  // namespace kinematch::tools::plot

namespace kinematch {
template <>
struct EnumNames<tools::plot::View> : EnumNamesBase<tools::plot::View> {
  static constexpr const char* kNames[] = {"side", "front", "oblique"};
  static constexpr tools::plot::View kLast = tools::plot::View::kOblique;
};
}  // namespace kinematch

namespace kinematch::tools::plot {

// Draws `pose` with its ground point at (cx, base_y); `scale` px per unit;
// `size` is the body size in pose units (line widths and head).
void DrawPose(svg::Document* doc, const Pose& pose, double cx, double base_y,
              double scale, double size, View view);

// `count` frames spread evenly over [0, n).
std::vector<int> SpreadFrames(int n, int count);

// Bottom time axis from 0 to t1 seconds over [x0, x1] at y.
void TimeAxis(svg::Document* doc, double x0, double x1, double y, double t1,
              const std::string& label);

// The plot area's left edge L, top T and size: what the tick helpers draw
// around.
struct PlotArea {
  double L, T, w, h;
};

enum class TickAxis { kX, kY };

// The grid and labelled ticks of one axis, for each t of ticks whose
// position pos(t) is inside the area (half a pixel of slack): on the x axis
// a vertical grid line over the area and a tick under it at x = pos(t); on
// the y axis a horizontal grid line and a tick left of the area at y =
// pos(t).
template <typename Pos>
void DrawTicks(svg::Document* doc, const PlotArea& a, TickAxis axis,
               const std::vector<double>& ticks, Pos pos) {
  const bool x = axis == TickAxis::kX;
  const double lo = x ? a.L : a.T, len = x ? a.w : a.h;
  const std::string grid = svg::Attr("stroke", kGrid);
  const std::string ink = svg::Attr("stroke", kInk);
  const std::string label_ink = svg::Attr("fill", kInk);
  for (double t : ticks) {
    const double p = pos(t);
    if (p < lo - 0.5 || p > lo + len + 0.5) continue;
    const std::string label = svg::TickLabel(t);
    if (x) {
      doc->Line(p, a.T, p, a.T + a.h, grid);
      doc->Line(p, a.T + a.h, p, a.T + a.h + 5, ink);
      doc->Text(p, a.T + a.h + 19, label,
                " text-anchor=\"middle\" font-size=\"11\"" + label_ink);
    } else {
      doc->Line(a.L, p, a.L + a.w, p, grid);
      doc->Line(a.L - 5, p, a.L, p, ink);
      doc->Text(a.L - 8, p + 4, label,
                " text-anchor=\"end\" font-size=\"11\"" + label_ink);
    }
  }
}

// The x axis (bottom) and y axis (left) lines of the area.
inline void DrawAxisLines(svg::Document* doc, const PlotArea& a) {
  doc->Line(a.L, a.T + a.h, a.L + a.w, a.T + a.h, svg::Attr("stroke", kInk));
  doc->Line(a.L, a.T, a.L, a.T + a.h, svg::Attr("stroke", kInk));
}

// One row of a legend: a series' name and its number of points.
struct LegendEntry {
  std::string name;
  size_t points = 0;
};
// The legend right of a plot (curves, pareto): `title` in bold at
// (x, top + 4), then row i at y = top + 24 + 20 i: a line in
// svg::Palette(i) (with `markers`, the open circle the series draws on its
// points) and "NAME  (POINTS)".
void DrawSeriesLegend(svg::Document* doc, double x, double top,
                      const std::string& title,
                      const std::vector<LegendEntry>& entries, bool markers);

}  // namespace kinematch::tools::plot

#endif  // KINEMATCH_TOOLS_PLOT_PLOT_H_
