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
//
// Each figure is in its own file (tools/plot/intervals.cc, plot_match.cc,
// plot_curves.cc), with what they share in tools/plot/plot.h.
#include "tools/plot/plot.h"

#include <cstdio>
#include <string>
#include <vector>

#include "tools/cli/flags.h"
#include "tools/commands/commands.h"
#include "tools/plot/pareto.h"

namespace kinematch::tools {

namespace {

using plot::RunPlotCurves;
using plot::RunPlotIntervals;
using plot::RunPlotMatch;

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
