// tools/cli/prometheus.h: reading a service's /metrics (the Prometheus
// text exposition of stream/metrics.h), as `bench stream --client-process`
// and any scraper do.
//
// Thread safety: plain functions.

#ifndef KINEMATCH_TOOLS_CLI_PROMETHEUS_H_
#define KINEMATCH_TOOLS_CLI_PROMETHEUS_H_

#include <map>
#include <string>

namespace kinematch::tools {

// The samples of a text exposition: series (the name with its labels, as
// written) -> value. Comment lines and lines without a value are skipped.
std::map<std::string, double> ParsePrometheus(const std::string& text);

// The q-quantile (0 <= q <= 1) of histogram `name` (its `name_bucket{le=..}`
// series), interpolated linearly inside the bucket that holds rank q x count,
// with 0 as the lowest bucket's lower edge, as PromQL's histogram_quantile
// does; the highest finite edge when the rank lies in the +Inf bucket; 0 for
// an empty or absent histogram. In the histogram's unit (seconds here).
double HistogramQuantile(const std::map<std::string, double>& series,
                         const std::string& name, double q);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_PROMETHEUS_H_
