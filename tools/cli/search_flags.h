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
  // --max-candidates, --sketch-candidates, --sketch-share, --refine-top,
  // --refine-max, --refine-share, --w-d, --w-i, --joint-weights, --match,
  // --min-confidence, --hub-weight; with `tuning`, also the matcher's knobs
  // (--clip-ratio, --value-weight, --frame-warp-penalty,
  // --interval-warp-penalty, --level2, --corridor-margin,
  // --corridor-intervals). Each flag is bound to the SearchOptions field it
  // sets, so its default is the field's.
  //
  // --warp-penalty is the old spelling of --frame-warp-penalty (it set the
  // frame step's cost, not TwoLevelOptions' level-1 step), kept as an alias.
  void Register(Flags* flags, bool tuning = false);

  // The candidate stage's experiments that lost (docs/design.md, "Index"):
  // --min-leaves, --leaf-ratio, --probe-intervals, and the head's
  // --refine-w-d. Only `bench query|build|features` registers them, to
  // reproduce the measurements that rejected them.
  void RegisterExperiments(Flags* flags);

  // The options the parsed flags give, validated. Returns an error message
  // (for Flags::UsageError), or "" when fine.
  std::string ToOptions(SearchOptions* out) const;
  // The same for a command that draws its top K matches side by side (view,
  // plot match): also top_k in [1, max_top], else "--top must be
  // 1..MAX_TOP" followed by `note`.
  std::string ToOptions(SearchOptions* out, int max_top,
                        const std::string& note = "") const;

 private:
  // The numeric and boolean fields, bound to their flags directly.
  SearchOptions options_;
  // The fields that a flag spells as text, parsed by ToOptions.
  std::string method_;
  std::string level2_;
  std::string match_mode_;
  std::string joint_weights_;
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_SEARCH_FLAGS_H_
