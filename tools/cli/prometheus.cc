// tools/cli/prometheus.cc
#include "tools/cli/prometheus.h"

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <utility>
#include <vector>

namespace kinematch::tools {

std::map<std::string, double> ParsePrometheus(const std::string& text) {
  std::map<std::string, double> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.rfind(' ');
    if (space == std::string::npos || space == 0) continue;
    out[line.substr(0, space)] = std::strtod(line.c_str() + space + 1, nullptr);
  }
  return out;
}

double HistogramQuantile(const std::map<std::string, double>& series,
                         const std::string& name, double q) {
  const std::string prefix = name + "_bucket{le=\"";
  std::vector<std::pair<double, double>> buckets;  // (edge, cumulative)
  double total = 0;
  for (auto it = series.lower_bound(prefix);
       it != series.end() && it->first.rfind(prefix, 0) == 0; ++it) {
    const std::string le = it->first.substr(prefix.size());
    if (le.rfind("+Inf", 0) == 0) {
      total = it->second;
    } else {
      buckets.emplace_back(std::strtod(le.c_str(), nullptr), it->second);
    }
  }
  std::sort(buckets.begin(), buckets.end());
  if (total <= 0 || buckets.empty()) return 0;
  const double rank = q * total;
  double lower = 0, below = 0;
  for (const auto& [edge, cumulative] : buckets) {
    if (cumulative >= rank) {
      const double in_bucket = cumulative - below;
      const double f = in_bucket > 0 ? (rank - below) / in_bucket : 1;
      return lower + (edge - lower) * f;
    }
    lower = edge;
    below = cumulative;
  }
  return buckets.back().first;
}

}  // namespace kinematch::tools
