// tools/cli/stats.h: the one Median and Percentile of the tools (bench,
// eval, the performance protocol).
//
// Thread safety: plain functions.

#ifndef KINEMATCH_TOOLS_CLI_STATS_H_
#define KINEMATCH_TOOLS_CLI_STATS_H_

#include <vector>

namespace kinematch::tools {

// Median of v (mean of the middle two for an even count); 0 if empty.
double Median(std::vector<double> v);

// The nearest-rank p-th percentile (0 <= p <= 100) of v: the element at
// index floor(p / 100 * n), clamped to the last; 0 if empty.
double Percentile(std::vector<double> v, double p);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_STATS_H_
