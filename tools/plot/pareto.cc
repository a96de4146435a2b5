// tools/plot/pareto.cc: see plot_pareto.h.

#include "tools/plot/pareto.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "tools/cli/flags.h"
#include "tools/plot/plot.h"
#include "tools/plot/svg.h"

namespace kinematch::tools {

std::vector<int> ParetoFrontier(const std::vector<ParetoPoint>& points) {
  std::vector<int> order(points.size());
  for (size_t i = 0; i < points.size(); ++i) order[i] = static_cast<int>(i);
  // Best recall first, then fastest, then input order: a point is on the
  // frontier iff it is faster than every point before it.
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    if (points[a].recall != points[b].recall) {
      return points[a].recall > points[b].recall;
    }
    return points[a].ms < points[b].ms;
  });
  std::vector<int> frontier;
  double fastest = INFINITY;
  for (int i : order) {
    if (points[i].ms < fastest) {
      frontier.push_back(i);
      fastest = points[i].ms;
    }
  }
  std::reverse(frontier.begin(), frontier.end());
  return frontier;
}

namespace {

using svg::Attr;
using svg::Num;

using plot::DrawAxisLines;
using plot::DrawTicks;
using plot::kGrid;
using plot::kInk;
using plot::PlotArea;
using plot::TickAxis;

// A field as text: strings as they are, numbers compactly; "" if absent.
std::string FieldText(const nlohmann::json& row, const std::string& key) {
  const auto it = row.find(key);
  if (it == row.end()) return "";
  if (it->is_string()) return it->get<std::string>();
  if (it->is_number()) return Num(it->get<double>(), 6);
  if (it->is_boolean()) return it->get<bool>() ? "true" : "false";
  return "";
}

bool Number(const nlohmann::json& row, const std::string& key, double* out) {
  const auto it = row.find(key);
  if (it == row.end() || !it->is_number()) return false;
  *out = it->get<double>();
  return std::isfinite(*out);
}

struct Series {
  std::string name;
  std::vector<ParetoPoint> points;
};

}  // namespace

namespace {

// The figure's flags.
struct ParetoFlags {
  std::string out, recall_field = "recall10_eps1", time_field = "median_ms";
  std::string series_field = "method", label_field = "setting", title;
  std::vector<std::string> where;
  bool ms_axis = false;
  double mark_recall = 0, mark_ms = 0;
  std::vector<std::pair<std::string, std::string>> filters;  // from --where
};

void RegisterParetoFlags(Flags* flags, ParetoFlags* f) {
  flags->AddString("out", &f->out, "output SVG file (required)");
  flags->AddString("recall", &f->recall_field,
                   "recall field (x axis), in [0, 1]");
  flags->AddString("time", &f->time_field, "milliseconds-per-query field");
  flags->AddBool("ms", &f->ms_axis,
                 "y = the --time field itself (ms, or e.g. cells_per_query) "
                 "instead of queries/s");
  flags->AddString("series", &f->series_field, "field naming the series");
  flags->AddString("label", &f->label_field, "field labelling each point");
  flags->AddList("where", &f->where,
                 "keep rows whose FIELD=VALUE (repeatable)");
  flags->AddDouble("mark-recall", &f->mark_recall,
                   "dashed vertical line at this recall (a goal; 0 = none)");
  flags->AddDouble("mark-ms", &f->mark_ms,
                   "dashed horizontal line at this time (a goal; 0 = none)");
  flags->AddString("title", &f->title, "figure title");
}

// The rows of the input files, grouped by series.
struct ParetoRows {
  std::vector<Series> series;
  int rows = 0, skipped = 0;
};

// One parsed line into `rows` (if it passes the filters and has both
// numbers).
void AddParetoRow(const ParetoFlags& f, const nlohmann::json& row,
                  std::map<std::string, int>* index, ParetoRows* rows) {
  ++rows->rows;
  bool keep = true;
  for (const auto& [k, v] : f.filters) keep = keep && FieldText(row, k) == v;
  if (!keep) return;
  ParetoPoint p;
  if (!Number(row, f.recall_field, &p.recall) ||
      !Number(row, f.time_field, &p.ms) || !(p.ms > 0)) {
    ++rows->skipped;
    return;
  }
  p.label = FieldText(row, f.label_field);
  if (p.label.empty()) p.label = "(base flags)";
  const std::string name = FieldText(row, f.series_field);
  auto [it, inserted] =
      index->emplace(name, static_cast<int>(rows->series.size()));
  if (inserted) rows->series.push_back({name, {}});
  rows->series[it->second].points.push_back(p);
}

// Reads every file's lines into `rows`: an exit code, or -1 when fine.
int ReadParetoRows(const ParetoFlags& f, const std::vector<std::string>& files,
                   ParetoRows* rows) {
  std::map<std::string, int> index;
  for (const std::string& in : files) {
    std::ifstream file(in);
    if (!file) {
      std::fprintf(stderr, "error: %s: cannot open: %s\n", in.c_str(),
                   std::strerror(errno));
      return kExitBadInput;
    }
    int lineno = 0;
    for (std::string line; std::getline(file, line);) {
      ++lineno;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      nlohmann::json row;
      try {
        row = nlohmann::json::parse(line);
      } catch (const nlohmann::json::exception& e) {
        std::fprintf(stderr, "error: %s:%d: malformed JSON line: %s\n",
                     in.c_str(), lineno, e.what());
        return kExitBadInput;
      }
      if (!row.is_object()) {
        std::fprintf(stderr, "error: %s:%d: not a JSON object\n", in.c_str(),
                     lineno);
        return kExitBadInput;
      }
      AddParetoRow(f, row, &index, rows);
    }
  }
  if (rows->series.empty()) {
    std::fprintf(stderr,
                 "error: no row (of %d) has numeric \"%s\" and a positive "
                 "\"%s\"%s\n",
                 rows->rows, f.recall_field.c_str(), f.time_field.c_str(),
                 f.filters.empty() ? "" : " after --where");
    return kExitBadInput;
  }
  if (rows->skipped > 0) {
    std::fprintf(stderr, "note: skipped %d row(s) without \"%s\" and \"%s\"\n",
                 rows->skipped, f.recall_field.c_str(), f.time_field.c_str());
  }
  return -1;
}

// The plot area and its axes: x = recall (linear, clipped to [0, 1]),
// y = queries/s (1000 / ms) or ms, log10.
struct ParetoLayout {
  bool ms_axis = false;
  double xlo = 0, xhi = 1, ylo = 0, yhi = 1;
  double W = 980, H = 560, L = 84, T = 64, legend_w = 220;
  double plot_w = 0, plot_h = 0;
  double Y(double ms) const { return ms_axis ? ms : 1000.0 / ms; }
  double PX(double r) const { return L + plot_w * (r - xlo) / (xhi - xlo); }
  double PY(double y) const {
    return T + plot_h * (1 - (std::log10(y) - ylo) / (yhi - ylo));
  }
};

ParetoLayout LayOutPareto(const ParetoFlags& f,
                          const std::vector<Series>& series) {
  ParetoLayout a;
  a.ms_axis = f.ms_axis;
  double r0 = 1, r1 = 0, y0 = INFINITY, y1 = 0;
  for (const Series& s : series) {
    for (const ParetoPoint& p : s.points) {
      r0 = std::min(r0, p.recall);
      r1 = std::max(r1, p.recall);
      y0 = std::min(y0, a.Y(p.ms));
      y1 = std::max(y1, a.Y(p.ms));
    }
  }
  if (f.mark_recall > 0) {
    r0 = std::min(r0, f.mark_recall);
    r1 = std::max(r1, f.mark_recall);
  }
  if (f.mark_ms > 0) {
    y0 = std::min(y0, a.Y(f.mark_ms));
    y1 = std::max(y1, a.Y(f.mark_ms));
  }
  // x: padded and clipped to [0, 1].
  const double span = std::max(0.02, r1 - r0);
  a.xlo = std::max(0.0, r0 - 0.06 * span);
  a.xhi = std::min(1.0, r1 + 0.06 * span) + 1e-9;
  // y: log10, padded.
  a.ylo = std::log10(y0);
  a.yhi = std::log10(y1);
  if (a.yhi - a.ylo < 0.3) {
    a.ylo -= 0.15;
    a.yhi += 0.15;
  }
  const double ypad = 0.05 * (a.yhi - a.ylo);
  a.ylo -= ypad;
  a.yhi += ypad;
  a.plot_w = a.W - a.L - a.legend_w - 24;
  a.plot_h = a.H - a.T - 70;
  return a;
}

// Title, grid, ticks, axis labels and the goal lines.
void DrawParetoFrame(const ParetoFlags& f, const ParetoLayout& a,
                     svg::Document* doc) {
  const double L = a.L, T = a.T, plot_w = a.plot_w, plot_h = a.plot_h;
  // --ms plots the field itself (ms, or a cost such as cells_per_query).
  const std::string ylabel = f.ms_axis ? f.time_field + " per query (log)"
                                       : "queries per second (log)";
  const std::string title =
      f.title.empty() ? "Time-recall trade-off (Pareto frontier)" : f.title;
  doc->Text(L, 30, title,
            " font-size=\"17\" font-weight=\"bold\"" +
                std::string(" fill=\"#222222\""));
  std::string sub = "x = " + f.recall_field + ", y = " +
                    (f.ms_axis ? f.time_field : "1000 / " + f.time_field);
  for (const auto& [k, v] : f.filters) sub += " · " + k + " = " + v;
  doc->Text(L, 49, sub, " font-size=\"12\" fill=\"#555555\"");
  doc->Rect(L, T, plot_w, plot_h, " fill=\"#fbfbfb\" stroke=\"none\"");
  for (double t :
       svg::LogMinorTicks(std::pow(10, a.ylo), std::pow(10, a.yhi))) {
    doc->Line(L, a.PY(t), L + plot_w, a.PY(t), " stroke=\"#f0f0f0\"");
  }
  const PlotArea area{L, T, plot_w, plot_h};
  DrawTicks(doc, area, TickAxis::kY,
            svg::LogTicks(std::pow(10, a.ylo), std::pow(10, a.yhi)),
            [&](double t) { return a.PY(t); });
  DrawTicks(doc, area, TickAxis::kX, svg::NiceTicks(a.xlo, a.xhi, 6),
            [&](double t) { return a.PX(t); });
  DrawAxisLines(doc, area);
  doc->Text(L + plot_w / 2, a.H - 22, f.recall_field + " (recall)",
            " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk));
  doc->Text(0, 0, ylabel,
            " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk) +
                " transform=\"translate(24," + Num(T + plot_h / 2) +
                ") rotate(-90)\"");
  const char kGoal[] =
      " stroke=\"#b03030\" stroke-width=\"1.2\" stroke-dasharray=\"5,4\"";
  if (f.mark_recall > 0) {
    doc->Line(a.PX(f.mark_recall), T, a.PX(f.mark_recall), T + plot_h, kGoal);
  }
  if (f.mark_ms > 0) {
    doc->Line(L, a.PY(a.Y(f.mark_ms)), L + plot_w, a.PY(a.Y(f.mark_ms)), kGoal);
  }
}

// One series: its frontier line and points, and its rows of the table on
// stdout (by recall, then time).
void DrawParetoSeries(const ParetoFlags& f, const ParetoLayout& a,
                      const Series& s, const char* color, svg::Document* doc) {
  const std::vector<int> frontier = ParetoFrontier(s.points);
  std::vector<char> on(s.points.size(), 0);
  for (int i : frontier) on[i] = 1;
  doc->Open("g", " class=\"series\"" + Attr("data-series", s.name));
  svg::Points line;
  for (int i : frontier) {
    line.emplace_back(a.PX(s.points[i].recall), a.PY(a.Y(s.points[i].ms)));
  }
  doc->Polyline(line, " class=\"frontier\" fill=\"none\"" +
                          Attr("stroke", color) +
                          " stroke-width=\"2.2\" stroke-linejoin=\"round\"");
  for (size_t i = 0; i < s.points.size(); ++i) {
    const ParetoPoint& p = s.points[i];
    const std::string tip = s.name + " " + p.label + ": " + f.recall_field +
                            " = " + Num(p.recall, 4) + ", " + Num(p.ms, 3) +
                            " ms";
    doc->Circle(a.PX(p.recall), a.PY(a.Y(p.ms)), on[i] ? 4.0 : 3.0,
                (on[i] ? " class=\"point frontier\" fill=\"#ffffff\""
                       : " class=\"point\" fill=\"#ffffff\" opacity=\"0.45\"") +
                    Attr("stroke", color) + " stroke-width=\"2\"",
                tip);
  }
  doc->Close("g");
  std::vector<int> order(s.points.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
    return s.points[x].recall != s.points[y].recall
               ? s.points[x].recall < s.points[y].recall
               : s.points[x].ms < s.points[y].ms;
  });
  for (int i : order) {
    const ParetoPoint& p = s.points[i];
    std::printf("| %s | %s | %.3f | %.3f | %.1f | %s |\n", s.name.c_str(),
                p.label.c_str(), p.recall, p.ms, 1000.0 / p.ms,
                on[i] ? "yes" : "");
  }
}

void DrawParetoLegend(const ParetoFlags& f, const ParetoLayout& a,
                      const std::vector<Series>& series, svg::Document* doc) {
  std::vector<plot::LegendEntry> entries;
  for (const Series& s : series) entries.push_back({s.name, s.points.size()});
  plot::DrawSeriesLegend(doc, a.L + a.plot_w + 24, a.T, f.series_field, entries,
                         /*markers=*/false);
}

}  // namespace

int RunPlotPareto(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch plot pareto IN.jsonl [IN.jsonl...] --out OUT.svg "
      "[--recall FIELD] [--time FIELD] [--ms] [--series FIELD] [--label "
      "FIELD] [--where FIELD=VALUE]",
      "Draws the time-recall trade-off of `kinematch bench query --json` "
      "rows,\nANN-benchmarks style: one point per row (x = --recall, y = "
      "queries per\nsecond from --time, log scale; --ms: milliseconds per "
      "query instead), and\nper --series value the Pareto frontier (the rows "
      "no other row beats on\nboth). Prints the points as a Markdown table "
      "(frontier marked). Rows\nwithout numeric recall and time are "
      "skipped; a malformed line is an error\nnaming it.");
  ParetoFlags f;
  RegisterParetoFlags(&flags, &f);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().empty()) {
    return flags.UsageError("expected at least one IN.jsonl file");
  }
  if (f.out.empty()) return flags.UsageError("--out is required");
  for (const std::string& w : f.where) {
    const size_t eq = w.find('=');
    if (eq == std::string::npos || eq == 0) {
      return flags.UsageError("--where must be FIELD=VALUE, got '" + w + "'");
    }
    f.filters.emplace_back(w.substr(0, eq), w.substr(eq + 1));
  }
  ParetoRows rows;
  if (int rc = ReadParetoRows(f, flags.positional(), &rows); rc >= 0) {
    return rc;
  }
  const ParetoLayout layout = LayOutPareto(f, rows.series);
  svg::Document doc(layout.W, layout.H);
  DrawParetoFrame(f, layout, &doc);
  std::printf("| series | setting | %s | %s | queries/s | frontier |\n",
              f.recall_field.c_str(), f.time_field.c_str());
  std::printf("|---|---|---|---|---|---|\n");
  for (size_t si = 0; si < rows.series.size(); ++si) {
    DrawParetoSeries(f, layout, rows.series[si],
                     svg::Palette(static_cast<int>(si)), &doc);
  }
  DrawParetoLegend(f, layout, rows.series, &doc);
  {
    std::ofstream file(f.out, std::ios::binary);
    file << doc.Finish();
    if (!file.good()) {
      std::fprintf(stderr, "error: cannot write %s: %s\n", f.out.c_str(),
                   std::strerror(errno));
      return kExitBadInput;
    }
  }
  std::fprintf(stderr, "wrote %s: %zu series, %d rows\n", f.out.c_str(),
               rows.series.size(), rows.rows);
  return kExitOk;
}

}  // namespace kinematch::tools
