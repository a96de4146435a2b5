// tools/cli/search_flags.h: the search flags, declared once for every command
// that searches (query, eval, plot match, bench query, serve, bench stream).
//
// A command makes SearchFlags from its defaults (SearchOptions() offline,
// SearchOptions::Live() for the live service), registers them on its Flags
// and, after parsing, turns them into SearchOptions with ToOptions(), which
// also validates every field (SearchOptions::IsValid).
//
// Thread safety: none needed (used once per process).

#ifndef KINEMATCH_TOOLS_CLI_SEARCH_FLAGS_H_
#define KINEMATCH_TOOLS_CLI_SEARCH_FLAGS_H_

#include <string>

#include "core/search.h"
#include "tools/cli/flags.h"

namespace kinematch::tools {

class SearchFlags {
 public:
  explicit SearchFlags(const SearchOptions& defaults = SearchOptions());

  // The flags every searching command has: --method, --top, --max-leaves,
  // --max-candidates, --refine-top, --w-d, --w-i, --joint-weights,
  // --min-confidence, --match, --hub-weight; with
  // `tuning`, also the matcher's knobs for experiments (--value-weight,
  // --warp-penalty, --interval-warp-penalty, --level2, --corridor-margin,
  // --corridor-intervals, --refine-w-d, and the candidate stage's
  // --min-leaves, --leaf-ratio, --probe-intervals, and --clip-ratio).
  void Register(Flags* flags, bool tuning = false);

  // The options the parsed flags give, validated. Returns an error message
  // (for Flags::UsageError), or "" when fine.
  std::string ToOptions(SearchOptions* out) const;

 private:
  SearchOptions defaults_;
  std::string method_;
  int top_, max_leaves_, max_candidates_, sketch_candidates_, refine_top_;
  int refine_max_;
  double refine_share_;
  double sketch_share_;
  double w_d_, w_i_, value_weight_, warp_, interval_warp_, refine_w_d_;
  double min_confidence_;
  std::string level2_;
  int corridor_margin_, corridor_intervals_;
  int min_leaves_;
  double leaf_ratio_;
  bool probe_intervals_;
  std::string match_mode_;
  double clip_max_ratio_;
  double hub_weight_;
  std::string joint_weights_;
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_SEARCH_FLAGS_H_
