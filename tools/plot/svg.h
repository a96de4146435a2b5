// tools/plot/svg.h: a small SVG text writer for `kinematch plot`: shapes, text,
// groups, compact number formatting, XML escaping, axis ticks and colours.
// No dependency: the document is a string, written out by the caller.
//
// Attributes are passed as ready-made text (`fill="#fff" stroke="#000"`);
// use Attr() to build one attribute with its value escaped.
//
// Thread safety: plain values.

#ifndef KINEMATCH_TOOLS_PLOT_SVG_H_
#define KINEMATCH_TOOLS_PLOT_SVG_H_

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace kinematch::tools::svg {

// XML text / attribute escaping (& < > " ').
std::string Escape(const std::string& text);
// Compact decimal: at most `decimals` decimals, trailing zeros dropped.
std::string Num(double v, int decimals = 2);
// name="escaped value" with a leading space.
std::string Attr(const std::string& name, const std::string& value);
std::string Attr(const std::string& name, double value);

// "#rrggbb" from 0..1 channels (clamped).
std::string Rgb(double r, double g, double b);
// Categorical palette (Tableau 10), cycling.
const char* Palette(int i);

using Points = std::vector<std::pair<double, double>>;

class Document {
 public:
  Document(double width, double height);

  double width() const { return width_; }
  double height() const { return height_; }

  // Appends raw markup (must be well-formed).
  void Raw(const std::string& markup);
  // A <title> child makes a hover tooltip; empty `title` adds none.
  void Rect(double x, double y, double w, double h, const std::string& attrs,
            const std::string& title = "");
  void Line(double x1, double y1, double x2, double y2,
            const std::string& attrs);
  void Polyline(const Points& points, const std::string& attrs);
  void Circle(double cx, double cy, double r, const std::string& attrs,
              const std::string& title = "");
  // Text anchored at (x, y) (baseline); attrs may set text-anchor etc.
  void Text(double x, double y, const std::string& text,
            const std::string& attrs = "");
  void Open(const std::string& tag, const std::string& attrs = "");
  void Close(const std::string& tag);

  // The whole document: XML declaration, <svg> root with width, height and
  // viewBox, a white background, the body.
  std::string Finish() const;

 private:
  double width_, height_;
  std::string body_;
};

// Many axis-aligned cells drawn as one <path> per fill colour (a heat map of
// thousands of cells stays small).
class CellBatch {
 public:
  void Add(double x, double y, double w, double h, const std::string& fill);
  void Emit(Document* doc, const std::string& attrs = "") const;

 private:
  std::map<std::string, std::string> paths_;  // fill -> path data
};

// About `target` round ticks covering [lo, hi] (1, 2, 5 x 10^k steps).
std::vector<double> NiceTicks(double lo, double hi, int target);
// Ticks for a log axis over [lo, hi] (lo > 0): decades, or 1-2-5 within
// decades when the range is under three decades.
std::vector<double> LogTicks(double lo, double hi);
// Every m x 10^k (m = 1..9) within [lo, hi]: minor grid of a log axis.
std::vector<double> LogMinorTicks(double lo, double hi);
// Short tick label: 0.001, 25, 1.5k, 2M, 1e-05.
std::string TickLabel(double v);

}  // namespace kinematch::tools::svg

#endif  // KINEMATCH_TOOLS_PLOT_SVG_H_
