// tools/plot/pareto.h: `kinematch plot pareto`, the time-recall trade-off of
// approximate search drawn the ANN-benchmarks way (Aumüller et al., 2018):
// one point per search setting (x = recall, y = queries per second or
// milliseconds per query, log scale), and per series the Pareto frontier,
// the settings no other setting beats on both recall and time.
//
// Input: `kinematch bench query --json` lines (one flat JSON object per line;
// rows without the recall and time fields, e.g. build rows, are skipped).
//
// Thread safety: pure functions; RunPlotPareto runs once per process.

#ifndef KINEMATCH_TOOLS_PLOT_PARETO_H_
#define KINEMATCH_TOOLS_PLOT_PARETO_H_

#include <string>
#include <vector>

namespace kinematch::tools {

struct ParetoPoint {
  double recall = 0;
  double ms = 0;  // per query
  std::string label;
};

// Indices of the points no other point dominates (recall >= and ms <=,
// one of them strict), by recall ascending then ms ascending. Of exact
// duplicates the first is kept.
std::vector<int> ParetoFrontier(const std::vector<ParetoPoint>& points);

int RunPlotPareto(const std::vector<std::string>& args);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_PLOT_PARETO_H_
