// tools/plot/curves.cc: `kinematch plot curves IN.jsonl`: scaling curves
// from bench JSON lines: one polyline per series value, linear or log axes,
// ticks, legend.
//
// Build: ReadSeries reads the lines (nlohmann's SAX parser) into series of
// points. Lay out: MakeAxis per axis and CurvesLayout. Draw: the frame
// (title, grid, ticks, axis labels), the series, the legend.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/plot/plot.h"
#include "tools/plot/svg.h"

namespace kinematch::tools::plot {

namespace {

using svg::Attr;
using svg::Document;
using svg::Num;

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

// What the figure plots: the flags.
struct CurvesSpec {
  std::string in, out, xf = "db_frames", yf = "median_ms", sf = "method";
  std::string title, xlabel, ylabel;
  std::vector<std::pair<std::string, std::string>> filters;  // --where
  std::vector<std::string> series_fields;
  bool logx = false, logy = false;
};

struct Series {
  std::string name;
  svg::Points pts;  // data units, sorted by x
};

// The series of the lines that pass the filters, in order of first
// appearance; lines without numeric x and y are counted in *skipped, points
// <= 0 on a log axis in *nonpositive. Returns kExitOk, or kExitBadInput after
// printing why (the file cannot be read, a line is malformed).
int ReadSeries(const CurvesSpec& spec, std::vector<Series>* series,
               int* records, int* skipped, int* nonpositive) {
  std::ifstream f(spec.in);
  if (!f) {
    std::fprintf(stderr, "error: %s: cannot open\n", spec.in.c_str());
    return kExitBadInput;
  }
  std::map<std::string, int> series_index;
  int lineno = 0;
  for (std::string line; std::getline(f, line);) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    Record rec;
    rec.line = lineno;
    std::string error;
    if (!RecordReader::Read(line, &rec, &error)) {
      std::fprintf(stderr, "error: %s:%d: malformed JSON line: %s\n",
                   spec.in.c_str(), lineno, error.c_str());
      return kExitBadInput;
    }
    ++*records;
    bool keep = true;
    for (const auto& [k, v] : spec.filters) {
      bool found;
      keep = keep && FieldText(rec, k, &found) == v && found;
    }
    if (!keep) continue;
    const auto xi = rec.numbers.find(spec.xf), yi = rec.numbers.find(spec.yf);
    if (xi == rec.numbers.end() || yi == rec.numbers.end() ||
        !std::isfinite(xi->second) || !std::isfinite(yi->second)) {
      ++*skipped;
      continue;
    }
    if ((spec.logx && xi->second <= 0) || (spec.logy && yi->second <= 0)) {
      ++*nonpositive;
      continue;
    }
    std::string name;
    for (size_t i = 0; i < spec.series_fields.size(); ++i) {
      bool found;
      const std::string v = FieldText(rec, spec.series_fields[i], &found);
      if (i > 0) name += " / ";
      name += found ? v : "(no " + spec.series_fields[i] + ")";
    }
    if (spec.series_fields.empty()) name = spec.yf;
    auto [it, inserted] =
        series_index.emplace(name, static_cast<int>(series->size()));
    if (inserted) series->push_back({name, {}});
    (*series)[it->second].pts.emplace_back(xi->second, yi->second);
  }
  for (Series& s : *series) {
    std::stable_sort(
        s.pts.begin(), s.pts.end(),
        [](const auto& a, const auto& b) { return a.first < b.first; });
  }
  return kExitOk;
}

// An axis range (in transformed units for log axes) and its ticks.
struct Axis {
  bool log;
  double lo, hi;              // transformed
  std::vector<double> ticks;  // data units
  double T(double v) const { return log ? std::log10(v) : v; }
};

// The axis over data [lo, hi]; from_zero: a linear axis starts at 0 when
// the data starts below half its maximum.
Axis MakeAxis(bool log, double lo, double hi, bool from_zero) {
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
}

// The plot area (px) and the data-to-pixel maps.
struct CurvesLayout {
  Axis ax, ay;
  double legend_w = 0, W = 0, H = 540, L = 84, T = 64, plot_w = 0, plot_h = 0;

  double PX(double v) const {
    return L + plot_w * (ax.T(v) - ax.lo) / (ax.hi - ax.lo);
  }
  double PY(double v) const {
    return T + plot_h * (1 - (ay.T(v) - ay.lo) / (ay.hi - ay.lo));
  }
};

CurvesLayout LayOutCurves(const CurvesSpec& spec,
                          const std::vector<Series>& series) {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const Series& s : series) {
    for (const auto& [x, y] : s.pts) {
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  }
  CurvesLayout lay{MakeAxis(spec.logx, x0, x1, false),
                   MakeAxis(spec.logy, y0, y1, true)};
  size_t longest = 0;
  for (const Series& s : series) longest = std::max(longest, s.name.size());
  lay.legend_w = std::clamp(40.0 + 6.6 * (longest + 6), 150.0, 360.0);
  lay.W = 760 + lay.legend_w;
  lay.plot_w = lay.W - lay.L - lay.legend_w - 24;
  lay.plot_h = lay.H - lay.T - 70;
  return lay;
}

// Title, subtitle, grid, ticks and axis labels.
void DrawCurvesFrame(Document* doc, const CurvesSpec& spec,
                     const CurvesLayout& lay, size_t num_series) {
  const double L = lay.L, T = lay.T, plot_w = lay.plot_w, plot_h = lay.plot_h;
  const Axis &ax = lay.ax, &ay = lay.ay;
  doc->Text(L, 30,
            spec.title.empty()
                ? PrettyField(spec.yf) + " vs " + PrettyField(spec.xf)
                : spec.title,
            kTitleAttrs);
  std::string sub = Basename(spec.in) + " · " + std::to_string(num_series) +
                    " series by " + spec.sf;
  for (const auto& [k, v] : spec.filters) sub += " · " + k + " = " + v;
  if (spec.logx || spec.logy) {
    sub += std::string(" · log ") + (spec.logx && spec.logy ? "x and y"
                                     : spec.logx            ? "x"
                                                            : "y");
  }
  doc->Text(L, 49, sub, kSubAttrs);
  doc->Rect(L, T, plot_w, plot_h, " fill=\"#fbfbfb\" stroke=\"none\"");
  // Grid and ticks (minor grid lines on log axes).
  if (ax.log) {
    for (double t :
         svg::LogMinorTicks(std::pow(10, ax.lo), std::pow(10, ax.hi))) {
      doc->Line(lay.PX(t), T, lay.PX(t), T + plot_h, " stroke=\"#f0f0f0\"");
    }
  }
  if (ay.log) {
    for (double t :
         svg::LogMinorTicks(std::pow(10, ay.lo), std::pow(10, ay.hi))) {
      doc->Line(L, lay.PY(t), L + plot_w, lay.PY(t), " stroke=\"#f0f0f0\"");
    }
  }
  const PlotArea area{L, T, plot_w, plot_h};
  DrawTicks(doc, area, TickAxis::kX, ax.ticks,
            [&](double t) { return lay.PX(t); });
  DrawTicks(doc, area, TickAxis::kY, ay.ticks,
            [&](double t) { return lay.PY(t); });
  DrawAxisLines(doc, area);
  doc->Text(L + plot_w / 2, lay.H - 22,
            spec.xlabel.empty() ? PrettyField(spec.xf) : spec.xlabel,
            " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk));
  const std::string yl =
      spec.ylabel.empty() ? PrettyField(spec.yf) : spec.ylabel;
  doc->Text(0, 0, yl,
            " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk) +
                " transform=\"translate(" + Num(24) + "," +
                Num(T + plot_h / 2) + ") rotate(-90)\"");
}

// Each series: a polyline and its points (with tooltips).
void DrawSeries(Document* doc, const CurvesSpec& spec, const CurvesLayout& lay,
                const std::vector<Series>& series) {
  for (size_t si = 0; si < series.size(); ++si) {
    const Series& s = series[si];
    const char* color = svg::Palette(static_cast<int>(si));
    svg::Points px;
    for (const auto& [x, y] : s.pts) px.emplace_back(lay.PX(x), lay.PY(y));
    doc->Open("g", " class=\"curve\"" + Attr("data-series", s.name));
    doc->Polyline(px, " class=\"series\"" + Attr("data-series", s.name) +
                          " fill=\"none\"" + Attr("stroke", color) +
                          " stroke-width=\"2.2\" stroke-linejoin=\"round\"");
    for (size_t i = 0; i < px.size(); ++i) {
      doc->Circle(
          px[i].first, px[i].second, 3.6,
          " fill=\"#ffffff\"" + Attr("stroke", color) + " stroke-width=\"2\"",
          s.name + ": " + spec.xf + " = " + Num(s.pts[i].first, 6) + ", " +
              spec.yf + " = " + Num(s.pts[i].second, 6));
    }
    doc->Close("g");
  }
}

void DrawLegend(Document* doc, const CurvesSpec& spec, const CurvesLayout& lay,
                const std::vector<Series>& series) {
  std::vector<LegendEntry> entries;
  for (const Series& s : series) entries.push_back({s.name, s.pts.size()});
  DrawSeriesLegend(doc, lay.L + lay.plot_w + 24, lay.T, PrettyField(spec.sf),
                   entries, /*markers=*/true);
}

}  // namespace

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
  CurvesSpec spec;
  std::vector<std::string> where;
  flags.AddString("out", &spec.out, "output SVG file (required)");
  flags.AddString("x", &spec.xf, "numeric field on the x axis");
  flags.AddString("y", &spec.yf, "numeric field on the y axis");
  flags.AddString("series", &spec.sf,
                  "field(s) naming the series, comma separated");
  flags.AddList("where", &where, "keep lines whose FIELD=VALUE (repeatable)");
  flags.AddBool("logx", &spec.logx, "logarithmic x axis");
  flags.AddBool("logy", &spec.logy, "logarithmic y axis");
  flags.AddString("title", &spec.title, "figure title (default: y vs x)");
  flags.AddString("xlabel", &spec.xlabel,
                  "x axis label (default from the field)");
  flags.AddString("ylabel", &spec.ylabel,
                  "y axis label (default from the field)");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().size() != 1) {
    return flags.UsageError("expected one IN.jsonl file");
  }
  if (spec.out.empty()) return flags.UsageError("--out is required");
  for (const std::string& w : where) {
    const size_t eq = w.find('=');
    if (eq == std::string::npos || eq == 0) {
      return flags.UsageError("--where must be FIELD=VALUE, got '" + w + "'");
    }
    spec.filters.emplace_back(w.substr(0, eq), w.substr(eq + 1));
  }
  spec.series_fields = SplitComma(spec.sf);
  spec.in = flags.positional()[0];
  std::vector<Series> series;
  int records = 0, skipped = 0, nonpositive = 0;
  if (int rc = ReadSeries(spec, &series, &records, &skipped, &nonpositive);
      rc != kExitOk) {
    return rc;
  }
  if (series.empty()) {
    std::fprintf(stderr,
                 "error: %s: no line (of %d) has numeric \"%s\" and \"%s\"%s\n",
                 spec.in.c_str(), records, spec.xf.c_str(), spec.yf.c_str(),
                 spec.filters.empty() ? "" : " after --where");
    return kExitBadInput;
  }
  if (skipped > 0) {
    std::fprintf(stderr,
                 "note: skipped %d line(s) without numeric \"%s\" and "
                 "\"%s\"\n",
                 skipped, spec.xf.c_str(), spec.yf.c_str());
  }
  if (nonpositive > 0) {
    std::fprintf(stderr, "note: skipped %d point(s) <= 0 on a log axis\n",
                 nonpositive);
  }
  const CurvesLayout lay = LayOutCurves(spec, series);
  Document doc(lay.W, lay.H);
  DrawCurvesFrame(&doc, spec, lay, series.size());
  DrawSeries(&doc, spec, lay, series);
  DrawLegend(&doc, spec, lay, series);
  if (int rc = WriteSvgOrFail(spec.out, doc); rc != kExitOk) return rc;
  std::fprintf(stderr, "wrote %s: %zu series from %d lines\n", spec.out.c_str(),
               series.size(), records);
  return kExitOk;
}

}  // namespace kinematch::tools::plot
