// tests/tools/search_flags_test.cc: the CLI's flags read their defaults from
// the options structs they set (tools/cli/search_flags.h, AnalysisFlags in
// tools/cli/common.h), each flag sets the field it names, and the old
// spelling --warp-penalty keeps its old meaning.

#include "tools/cli/search_flags.h"

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include "core/search.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/live_flags.h"

namespace kinematch::tools {
namespace {

// The options `args` give on top of `defaults`, with the tuning flags and,
// when asked, the experiments; false on a usage error.
bool Parse(const std::vector<std::string>& args, SearchOptions* out,
           const SearchOptions& defaults = SearchOptions(),
           bool experiments = false) {
  SearchFlags search(defaults);
  Flags flags("test", "test");
  search.Register(&flags, /*tuning=*/true);
  if (experiments) search.RegisterExperiments(&flags);
  if (flags.Parse(args) >= 0) return false;
  return search.ToOptions(out).empty();
}

// The fields the flags set, compared one by one.
void ExpectSameFlagFields(const SearchOptions& a, const SearchOptions& b) {
  EXPECT_EQ(a.method, b.method);
  EXPECT_EQ(a.top_k, b.top_k);
  EXPECT_EQ(a.max_leaves, b.max_leaves);
  EXPECT_EQ(a.max_candidates, b.max_candidates);
  EXPECT_EQ(a.sketch_candidates, b.sketch_candidates);
  EXPECT_EQ(a.sketch_share, b.sketch_share);
  EXPECT_EQ(a.sketch_max, b.sketch_max);
  EXPECT_EQ(a.sketch_dtw, b.sketch_dtw);
  EXPECT_EQ(a.refine_top, b.refine_top);
  EXPECT_EQ(a.refine_max, b.refine_max);
  EXPECT_EQ(a.refine_share, b.refine_share);
  EXPECT_EQ(a.refine_w_d, b.refine_w_d);
  EXPECT_EQ(a.min_leaves, b.min_leaves);
  EXPECT_EQ(a.leaf_ratio, b.leaf_ratio);
  EXPECT_EQ(a.probe_intervals, b.probe_intervals);
  EXPECT_EQ(a.min_confidence, b.min_confidence);
  EXPECT_EQ(a.match_mode, b.match_mode);
  EXPECT_EQ(a.clip_max_ratio, b.clip_max_ratio);
  EXPECT_EQ(a.hub_weight, b.hub_weight);
  EXPECT_EQ(a.match.w_d, b.match.w_d);
  EXPECT_EQ(a.match.w_i, b.match.w_i);
  EXPECT_EQ(a.match.value_weight, b.match.value_weight);
  EXPECT_EQ(a.match.interval_warp_penalty, b.match.interval_warp_penalty);
  EXPECT_EQ(a.match.frame_warp_penalty, b.match.frame_warp_penalty);
  EXPECT_EQ(a.match.level2, b.match.level2);
  EXPECT_EQ(a.match.corridor_margin, b.match.corridor_margin);
  EXPECT_EQ(a.match.corridor_intervals, b.match.corridor_intervals);
}

TEST(SearchFlags, NoFlagsGiveTheDefaultsTheyWereMadeFrom) {
  for (const SearchOptions& defaults :
       {SearchOptions(), SearchOptions::Live()}) {
    SearchOptions o;
    o.top_k = 99;  // overwritten
    ASSERT_TRUE(Parse({}, &o, defaults, /*experiments=*/true));
    ExpectSameFlagFields(o, defaults);
  }
}

TEST(SearchFlags, EachWarpPenaltyFlagSetsTheFieldItNames) {
  const SearchOptions d;
  ASSERT_NE(d.match.frame_warp_penalty, 0.3f);
  ASSERT_NE(d.match.interval_warp_penalty, 0.7f);
  SearchOptions o;
  ASSERT_TRUE(Parse({"--frame-warp-penalty", "0.3"}, &o));
  EXPECT_EQ(o.match.frame_warp_penalty, 0.3f);
  EXPECT_EQ(o.match.interval_warp_penalty, d.match.interval_warp_penalty);
  // The old spelling keeps its old meaning: the frame step.
  o = SearchOptions();
  ASSERT_TRUE(Parse({"--warp-penalty=0.3"}, &o));
  EXPECT_EQ(o.match.frame_warp_penalty, 0.3f);
  EXPECT_EQ(o.match.interval_warp_penalty, d.match.interval_warp_penalty);
  o = SearchOptions();
  ASSERT_TRUE(Parse({"--interval-warp-penalty", "0.7"}, &o));
  EXPECT_EQ(o.match.interval_warp_penalty, 0.7f);
  EXPECT_EQ(o.match.frame_warp_penalty, d.match.frame_warp_penalty);
}

TEST(SearchFlags, FloatFlagsRoundLikeTheDoubleTheyWere) {
  SearchOptions o;
  ASSERT_TRUE(Parse({"--w-d", "0.1", "--hub-weight", "0.35"}, &o));
  EXPECT_EQ(o.match.w_d, static_cast<float>(0.1));
  EXPECT_EQ(o.hub_weight, static_cast<float>(0.35));
  EXPECT_FALSE(Parse({"--w-d", "x"}, &o));
  EXPECT_FALSE(Parse({"--w-d", "inf"}, &o));
}

TEST(SearchFlags, TheLostExperimentsAreOnlyOnTheBenchFlags) {
  SearchOptions o;
  for (const char* flag : {"--leaf-ratio", "--min-leaves", "--refine-w-d"}) {
    EXPECT_FALSE(Parse({flag, "2"}, &o)) << flag;
  }
  EXPECT_FALSE(Parse({"--probe-intervals"}, &o));
  ASSERT_TRUE(Parse({"--leaf-ratio", "1.5", "--min-leaves", "2",
                     "--probe-intervals", "--refine-w-d", "0.5"},
                    &o, SearchOptions(), /*experiments=*/true));
  EXPECT_EQ(o.leaf_ratio, 1.5f);
  EXPECT_EQ(o.min_leaves, 2);
  EXPECT_TRUE(o.probe_intervals);
  EXPECT_EQ(o.refine_w_d, 0.5f);
}

TEST(SearchFlags, OutOfRangeValuesAreUsageErrors) {
  SearchOptions o;
  EXPECT_FALSE(Parse({"--min-confidence", "1.5"}, &o));
  EXPECT_FALSE(Parse({"--top", "0"}, &o));
  EXPECT_FALSE(Parse({"--interval-warp-penalty", "-1"}, &o));
}

TEST(SearchFlags, AFigureCommandsTopRangeIsCheckedAfterTheRest) {
  // The range and note view and plot match pass, and their messages.
  struct Case {
    std::vector<std::string> args;
    int max_top;
    std::string note, error;
  };
  const std::vector<Case> cases = {
      {{"--top", "12"}, 12, " for view", ""},
      {{"--top", "1"}, 20, "", ""},
      {{"--top", "13"}, 12, " for view", "--top must be 1..12 for view"},
      {{"--top", "21"}, 20, "", "--top must be 1..20"},
      // The other flags' errors come first, as ToOptions gives them.
      {{"--top", "21", "--method", "x"},
       20,
       "",
       "--method must be two-level or exhaustive, got 'x'"},
  };
  for (const Case& c : cases) {
    SearchFlags search(SearchOptions{});
    Flags flags("test", "test");
    search.Register(&flags);
    ASSERT_LT(flags.Parse(c.args), 0);
    SearchOptions o;
    o.top_k = 99;  // left alone on an error
    EXPECT_EQ(search.ToOptions(&o, c.max_top, c.note), c.error);
    EXPECT_EQ(o.top_k, c.error.empty() ? std::stoi(c.args[1]) : 99);
  }
}

// serve's live flags (also the performance replay's): the defaults are
// ServiceOptions' with serve's history, and each flag sets the field it
// names.
TEST(LiveFlags, DefaultsAreTheOptionsAndEachFlagSetsItsField) {
  {
    ServiceOptions o;
    o.sessions.analyzer.history_seconds = 99;
    LiveFlags live;
    Flags flags("test", "test");
    live.Register(&flags, &o);
    ASSERT_EQ(flags.Parse({}), -1);
    ASSERT_EQ(live.ToOptions(&o), "");
    EXPECT_EQ(o.sessions.analyzer.history_seconds,
              kServeAnchoredHistorySeconds);
    EXPECT_EQ(o.window.mode, LiveWindowOptions().mode);
    EXPECT_EQ(o.window.clip_ratio, LiveWindowOptions().clip_ratio);
    EXPECT_EQ(o.recognition.confirm, ServiceOptions().recognition.confirm);
    EXPECT_EQ(o.recognition.agree_hits,
              ServiceOptions().recognition.agree_hits);
  }
  ServiceOptions o;
  LiveFlags live;
  Flags flags("test", "test");
  live.Register(&flags, &o);
  std::vector<std::string> args;
  std::istringstream words(
      "--window 3 --anchored-max 8 --rate 5 --min-window 0.75 "
      "--window-mode fixed --max-suffixes 5 --switch-rise 0.5 "
      "--switch-exclusive 4 --switch-confirm 2 --switch-margin 0.25 "
      "--switch-distance 0.625 --switch-distance-spread 0.125 "
      "--clip-answer 0.875 --clip-cover 0.375 --clip-min-window 2 "
      "--clip-backoff 3 --clip-candidates 12 --clip-warp 0.0625 "
      "--clip-sketch-reads 777 "
      "--clip-short-window 1.25 --clip-short-answer 1.75 "
      "--clip-rescore=false --anchored-run 1 --event-confidence "
      "0.4375 --event-confirm 3 --event-release 6 --event-agree-hits 4 "
      "--event-max-spread 2.5");
  for (std::string w; words >> w;) args.push_back(w);
  ASSERT_EQ(flags.Parse(args), -1);
  ASSERT_EQ(live.ToOptions(&o), "");
  EXPECT_EQ(o.sessions.analyzer.window_seconds, 3);
  EXPECT_EQ(o.sessions.analyzer.history_seconds, 8);
  EXPECT_EQ(o.match_rate_hz, 5);
  EXPECT_EQ(o.min_window_seconds, 0.75);
  EXPECT_EQ(o.window.mode, WindowMode::kFixed);
  EXPECT_EQ(o.window.max_suffixes, 5);
  EXPECT_EQ(o.window.switch_rise, 0.5f);
  EXPECT_EQ(o.window.switch_exclusive, 4);
  EXPECT_EQ(o.window.switch_confirm, 2);
  EXPECT_EQ(o.window.switch_margin, 0.25f);
  EXPECT_EQ(o.window.switch_distance, 0.625f);
  EXPECT_EQ(o.window.switch_distance_spread, 0.125f);
  EXPECT_EQ(o.window.clip_ratio, 0.875f);
  EXPECT_EQ(o.window.clip_cover, 0.375f);
  EXPECT_EQ(o.window.clip_min_seconds, 2.0f);
  EXPECT_EQ(o.window.clip_backoff, 3.0f);
  EXPECT_EQ(o.window.clip_short_seconds, 1.25f);
  EXPECT_EQ(o.window.clip_short_ratio, 1.75f);
  EXPECT_EQ(o.window.clip_sketch_candidates, 12);
  EXPECT_EQ(o.window.clip_sketch_reads, 777);
  EXPECT_EQ(o.window.clip_warp_penalty, 0.0625f);
  EXPECT_FALSE(o.window.clip_rescore);
  EXPECT_EQ(o.window.anchored_run, 1);
  EXPECT_EQ(o.recognition.min_confidence, 0.4375f);
  EXPECT_EQ(o.recognition.confirm, 3);
  EXPECT_EQ(o.recognition.release, 6);
  EXPECT_EQ(o.recognition.agree_hits, 4);
  EXPECT_EQ(o.recognition.max_spread, 2.5f);

  ServiceOptions bad;
  LiveFlags bad_live;
  Flags bad_flags("test", "test");
  bad_live.Register(&bad_flags, &bad);
  ASSERT_EQ(bad_flags.Parse({"--window-mode", "Fixed"}), -1);
  EXPECT_EQ(bad_live.ToOptions(&bad),
            "--window-mode must be fixed, suffixes or anchored");
}

TEST(AnalysisFlags, DefaultsAreDatabaseOptionsAndFlagsSetTheNestedFields) {
  const DatabaseOptions d;
  {
    AnalysisFlags a;
    Flags flags("test", "test");
    a.Register(&flags);
    ASSERT_LT(flags.Parse({}), 0);
    DatabaseOptions o;
    ASSERT_EQ(a.ToOptions(&o), "");
    EXPECT_EQ(o.tree.branching, d.tree.branching);
    EXPECT_EQ(o.tree.leaf_size, 16);  // the index's, not KMeansTreeOptions'
    EXPECT_EQ(o.segmenter.range, d.segmenter.range);
    EXPECT_EQ(o.segmenter.sigma_floor, 0.005);
    EXPECT_EQ(o.segment_min_seconds, d.segment_min_seconds);
    EXPECT_EQ(o.interval_max_seconds, d.interval_max_seconds);
    EXPECT_EQ(o.normalize.turn_weight, d.normalize.turn_weight);
    EXPECT_EQ(o.normalize.turn_rate_cap, d.normalize.turn_rate_cap);
    EXPECT_EQ(o.normalize.root_weight, d.normalize.root_weight);
    EXPECT_EQ(o.ki.tau, d.ki.tau);
    EXPECT_EQ(o.ki.refine_with_lm, d.ki.refine_with_lm);
  }
  AnalysisFlags a;
  Flags flags("test", "test");
  a.Register(&flags);
  ASSERT_LT(
      flags.Parse({"--leaf-size", "4", "--branching", "3", "--segment-range",
                   "1.5", "--ki-max-frames", "15", "--fps", "30", "--no-lm"}),
      0);
  DatabaseOptions o;
  ASSERT_EQ(a.ToOptions(&o), "");
  EXPECT_EQ(o.tree.leaf_size, 4);
  EXPECT_EQ(o.tree.branching, 3);
  EXPECT_EQ(o.segmenter.range, 1.5);
  EXPECT_EQ(o.interval_max_seconds, 0.5);  // 15 frames at 30 Hz
  EXPECT_FALSE(o.ki.refine_with_lm);
  AnalysisFlags bad;
  Flags bad_flags("test", "test");
  bad.Register(&bad_flags);
  ASSERT_LT(bad_flags.Parse({"--leaf-size", "0"}), 0);
  EXPECT_NE(bad.ToOptions(&o), "");
}

}  // namespace
}  // namespace kinematch::tools
