// tools/plot_pareto.cc: see plot_pareto.h.

#include "tools/plot_pareto.h"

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

#include "tools/flags.h"
#include "tools/svg.h"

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

const char kInk[] = "#222222";
const char kGrid[] = "#e3e3e3";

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
  std::string out, recall_field = "recall10_eps1", time_field = "median_ms";
  std::string series_field = "method", label_field = "setting", title;
  std::vector<std::string> where;
  bool ms_axis = false;
  double mark_recall = 0, mark_ms = 0;
  flags.AddString("out", &out, "output SVG file (required)");
  flags.AddString("recall", &recall_field, "recall field (x axis), in [0, 1]");
  flags.AddString("time", &time_field, "milliseconds-per-query field");
  flags.AddBool("ms", &ms_axis,
                "y = the --time field itself (ms, or e.g. cells_per_query) "
                "instead of queries/s");
  flags.AddString("series", &series_field, "field naming the series");
  flags.AddString("label", &label_field, "field labelling each point");
  flags.AddList("where", &where, "keep rows whose FIELD=VALUE (repeatable)");
  flags.AddDouble("mark-recall", &mark_recall,
                  "dashed vertical line at this recall (a goal; 0 = none)");
  flags.AddDouble("mark-ms", &mark_ms,
                  "dashed horizontal line at this time (a goal; 0 = none)");
  flags.AddString("title", &title, "figure title");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().empty()) {
    return flags.UsageError("expected at least one IN.jsonl file");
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
  std::vector<Series> series;
  std::map<std::string, int> index;
  int rows = 0, skipped = 0;
  for (const std::string& in : flags.positional()) {
    std::ifstream f(in);
    if (!f) {
      std::fprintf(stderr, "error: %s: cannot open: %s\n", in.c_str(),
                   std::strerror(errno));
      return kExitBadInput;
    }
    int lineno = 0;
    for (std::string line; std::getline(f, line);) {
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
      ++rows;
      bool keep = true;
      for (const auto& [k, v] : filters) keep = keep && FieldText(row, k) == v;
      if (!keep) continue;
      ParetoPoint p;
      if (!Number(row, recall_field, &p.recall) ||
          !Number(row, time_field, &p.ms) || !(p.ms > 0)) {
        ++skipped;
        continue;
      }
      p.label = FieldText(row, label_field);
      if (p.label.empty()) p.label = "(base flags)";
      const std::string name = FieldText(row, series_field);
      auto [it, inserted] =
          index.emplace(name, static_cast<int>(series.size()));
      if (inserted) series.push_back({name, {}});
      series[it->second].points.push_back(p);
    }
  }
  if (series.empty()) {
    std::fprintf(stderr,
                 "error: no row (of %d) has numeric \"%s\" and a positive "
                 "\"%s\"%s\n",
                 rows, recall_field.c_str(), time_field.c_str(),
                 filters.empty() ? "" : " after --where");
    return kExitBadInput;
  }
  if (skipped > 0) {
    std::fprintf(stderr, "note: skipped %d row(s) without \"%s\" and \"%s\"\n",
                 skipped, recall_field.c_str(), time_field.c_str());
  }
  // y in plotted units: queries/s (1000 / ms) or ms.
  auto Y = [&](double ms) { return ms_axis ? ms : 1000.0 / ms; };
  double r0 = 1, r1 = 0, y0 = INFINITY, y1 = 0;
  for (const Series& s : series) {
    for (const ParetoPoint& p : s.points) {
      r0 = std::min(r0, p.recall);
      r1 = std::max(r1, p.recall);
      y0 = std::min(y0, Y(p.ms));
      y1 = std::max(y1, Y(p.ms));
    }
  }
  if (mark_recall > 0) {
    r0 = std::min(r0, mark_recall);
    r1 = std::max(r1, mark_recall);
  }
  if (mark_ms > 0) {
    y0 = std::min(y0, Y(mark_ms));
    y1 = std::max(y1, Y(mark_ms));
  }
  // x: recall, linear, padded and clipped to [0, 1].
  const double span = std::max(0.02, r1 - r0);
  const double xlo = std::max(0.0, r0 - 0.06 * span);
  const double xhi = std::min(1.0, r1 + 0.06 * span) + 1e-9;
  // y: log10, padded.
  double ylo = std::log10(y0), yhi = std::log10(y1);
  if (yhi - ylo < 0.3) {
    ylo -= 0.15;
    yhi += 0.15;
  }
  const double ypad = 0.05 * (yhi - ylo);
  ylo -= ypad;
  yhi += ypad;

  const double W = 980, H = 560, L = 84, T = 64, legend_w = 220;
  const double plot_w = W - L - legend_w - 24, plot_h = H - T - 70;
  auto PX = [&](double r) { return L + plot_w * (r - xlo) / (xhi - xlo); };
  auto PY = [&](double y) {
    return T + plot_h * (1 - (std::log10(y) - ylo) / (yhi - ylo));
  };
  svg::Document doc(W, H);
  // --ms plots the field itself (ms, or a cost such as cells_per_query).
  const std::string ylabel =
      ms_axis ? time_field + " per query (log)" : "queries per second (log)";
  if (title.empty()) title = "Time-recall trade-off (Pareto frontier)";
  doc.Text(L, 30, title,
           " font-size=\"17\" font-weight=\"bold\"" +
               std::string(" fill=\"#222222\""));
  std::string sub = "x = " + recall_field +
                    ", y = " + (ms_axis ? time_field : "1000 / " + time_field);
  for (const auto& [k, v] : filters) sub += " · " + k + " = " + v;
  doc.Text(L, 49, sub, " font-size=\"12\" fill=\"#555555\"");
  doc.Rect(L, T, plot_w, plot_h, " fill=\"#fbfbfb\" stroke=\"none\"");
  for (double t : svg::LogMinorTicks(std::pow(10, ylo), std::pow(10, yhi))) {
    doc.Line(L, PY(t), L + plot_w, PY(t), " stroke=\"#f0f0f0\"");
  }
  for (double t : svg::LogTicks(std::pow(10, ylo), std::pow(10, yhi))) {
    const double yy = PY(t);
    if (yy < T - 0.5 || yy > T + plot_h + 0.5) continue;
    doc.Line(L, yy, L + plot_w, yy, Attr("stroke", kGrid));
    doc.Line(L - 5, yy, L, yy, Attr("stroke", kInk));
    doc.Text(L - 8, yy + 4, svg::TickLabel(t),
             " text-anchor=\"end\" font-size=\"11\"" + Attr("fill", kInk));
  }
  for (double t : svg::NiceTicks(xlo, xhi, 6)) {
    const double x = PX(t);
    if (x < L - 0.5 || x > L + plot_w + 0.5) continue;
    doc.Line(x, T, x, T + plot_h, Attr("stroke", kGrid));
    doc.Line(x, T + plot_h, x, T + plot_h + 5, Attr("stroke", kInk));
    doc.Text(x, T + plot_h + 19, svg::TickLabel(t),
             " text-anchor=\"middle\" font-size=\"11\"" + Attr("fill", kInk));
  }
  doc.Line(L, T + plot_h, L + plot_w, T + plot_h, Attr("stroke", kInk));
  doc.Line(L, T, L, T + plot_h, Attr("stroke", kInk));
  doc.Text(L + plot_w / 2, H - 22, recall_field + " (recall)",
           " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk));
  doc.Text(0, 0, ylabel,
           " text-anchor=\"middle\" font-size=\"13\"" + Attr("fill", kInk) +
               " transform=\"translate(24," + Num(T + plot_h / 2) +
               ") rotate(-90)\"");
  const char kGoal[] =
      " stroke=\"#b03030\" stroke-width=\"1.2\" stroke-dasharray=\"5,4\"";
  if (mark_recall > 0) {
    doc.Line(PX(mark_recall), T, PX(mark_recall), T + plot_h, kGoal);
  }
  if (mark_ms > 0) {
    doc.Line(L, PY(Y(mark_ms)), L + plot_w, PY(Y(mark_ms)), kGoal);
  }
  std::printf("| series | setting | %s | %s | queries/s | frontier |\n",
              recall_field.c_str(), time_field.c_str());
  std::printf("|---|---|---|---|---|---|\n");
  for (size_t si = 0; si < series.size(); ++si) {
    const Series& s = series[si];
    const char* color = svg::Palette(static_cast<int>(si));
    const std::vector<int> frontier = ParetoFrontier(s.points);
    std::vector<char> on(s.points.size(), 0);
    for (int i : frontier) on[i] = 1;
    doc.Open("g", " class=\"series\"" + Attr("data-series", s.name));
    svg::Points line;
    for (int i : frontier) {
      line.emplace_back(PX(s.points[i].recall), PY(Y(s.points[i].ms)));
    }
    doc.Polyline(line, " class=\"frontier\" fill=\"none\"" +
                           Attr("stroke", color) +
                           " stroke-width=\"2.2\" stroke-linejoin=\"round\"");
    for (size_t i = 0; i < s.points.size(); ++i) {
      const ParetoPoint& p = s.points[i];
      const std::string tip = s.name + " " + p.label + ": " + recall_field +
                              " = " + Num(p.recall, 4) + ", " + Num(p.ms, 3) +
                              " ms";
      doc.Circle(
          PX(p.recall), PY(Y(p.ms)), on[i] ? 4.0 : 3.0,
          (on[i] ? " class=\"point frontier\" fill=\"#ffffff\""
                 : " class=\"point\" fill=\"#ffffff\" opacity=\"0.45\"") +
              Attr("stroke", color) + " stroke-width=\"2\"",
          tip);
    }
    doc.Close("g");
    // The table: by recall, then time.
    std::vector<int> order(s.points.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return s.points[a].recall != s.points[b].recall
                 ? s.points[a].recall < s.points[b].recall
                 : s.points[a].ms < s.points[b].ms;
    });
    for (int i : order) {
      const ParetoPoint& p = s.points[i];
      std::printf("| %s | %s | %.3f | %.3f | %.1f | %s |\n", s.name.c_str(),
                  p.label.c_str(), p.recall, p.ms, 1000.0 / p.ms,
                  on[i] ? "yes" : "");
    }
  }
  const double lx = L + plot_w + 24;
  doc.Text(lx, T + 4, series_field,
           " font-size=\"12\" font-weight=\"bold\"" + Attr("fill", kInk));
  for (size_t si = 0; si < series.size(); ++si) {
    const double ly = T + 24 + 20 * si;
    const char* color = svg::Palette(static_cast<int>(si));
    doc.Line(lx, ly, lx + 22, ly,
             Attr("stroke", color) + " stroke-width=\"2.2\"");
    doc.Text(lx + 30, ly + 4,
             series[si].name + "  (" +
                 std::to_string(series[si].points.size()) + ")",
             " font-size=\"12\"" + Attr("fill", kInk));
  }
  {
    std::ofstream f(out, std::ios::binary);
    f << doc.Finish();
    if (!f.good()) {
      std::fprintf(stderr, "error: cannot write %s: %s\n", out.c_str(),
                   std::strerror(errno));
      return kExitBadInput;
    }
  }
  std::fprintf(stderr, "wrote %s: %zu series, %d rows\n", out.c_str(),
               series.size(), rows);
  return kExitOk;
}

}  // namespace kinematch::tools
