// tools/cli/search_flags.cc: see search_flags.h.

#include "tools/cli/search_flags.h"

#include <cstdio>
#include <cstdlib>

#include "core/confidence.h"
#include "core/enum_names.h"
#include "tools/cli/common.h"

namespace kinematch::tools {

SearchFlags::SearchFlags(const SearchOptions& d)
    : options_(d),
      method_(EnumName(d.method)),
      level2_(EnumName(d.match.level2)),
      match_mode_(EnumName(d.match_mode)) {}

void SearchFlags::Register(Flags* flags, bool tuning) {
  SearchOptions& o = options_;
  flags->AddString("method", &method_, "two-level or exhaustive");
  flags->AddInt("top", &o.top_k, "number of matches");
  flags->AddInt("max-leaves", &o.max_leaves, "tree leaves per query segment");
  flags->AddInt("max-candidates", &o.max_candidates,
                "candidate motions matched, best by segment votes (0 = all)");
  flags->AddInt("sketch-candidates", &o.sketch_candidates,
                "also match the clips whose whole-clip sketch is closest to "
                "the query's, this many (0 = none)");
  flags->AddFloat("sketch-share", &o.sketch_share,
                  "... or this share of the clips, where more (0 = exactly "
                  "--sketch-candidates)");
  flags->AddInt("sketch-max", &o.sketch_max,
                "at most this many clips by sketch share (0 = no cap; at "
                "least --sketch-candidates)");
  flags->AddInt("refine-top", &o.refine_top,
                "best candidates re-ranked by frame-level DTW (at least)");
  flags->AddInt("refine-max", &o.refine_max,
                "the re-ranked head may grow to this many candidates");
  flags->AddFloat("refine-share", &o.refine_share,
                  "re-rank this share of the candidate motions, from "
                  "--refine-top up to --refine-max (0 = --refine-top)");
  flags->AddFloat("w-d", &o.match.w_d, "eq. 9 weight of the level-1 score");
  flags->AddFloat("w-i", &o.match.w_i, "eq. 9 weight of the level-2 score");
  flags->AddString("joint-weights", &joint_weights_,
                   "eq. 9 per-joint weights omega, comma-separated, in the "
                   "feature set's joint order (see `info INDEX`)");
  flags->AddString("match", &match_mode_,
                   "clip (whole database motions, both ends aligned), window "
                   "(best window of each) or auto (clip when a motion is no "
                   "longer than --clip-ratio x the query)");
  char threshold[128];
  std::snprintf(threshold, sizeof(threshold),
                "drop matches whose confidence (0-1) is below this (%g: "
                "nothing close)",
                kDefaultMinConfidence);
  flags->AddFloat("min-confidence", &o.min_confidence, threshold);
  flags->AddFloat("hub-weight", &o.hub_weight,
                  "rank by distance - this x the matched motion's "
                  "neighbourhood radius (0 = by distance; an index without "
                  "radii ranks by distance)");
  if (!tuning) return;
  flags->AddInt("match-threads", &o.match_threads,
                "threads that match each query's candidates, 1 to 64 (the "
                "same hits; `query --threads`)");
  flags->AddFloat("clip-ratio", &o.clip_max_ratio,
                  "--match auto: longest motion matched as a clip, in query "
                  "lengths");
  flags->AddBool("sketch-dtw", &o.sketch_dtw,
                 "rank the sketch route's clips by DTW over their sketch "
                 "rows, charged as exhaustive clip DTW is (default: the rows "
                 "laid linearly)");
  flags->AddFloat("short-clip-ratio", &o.short_clip_ratio,
                  "score candidate clips of at most this x the query's "
                  "frames by exhaustive clip DTW instead of level 2 (0 = "
                  "off)");
  flags->AddInt("short-clip-max", &o.short_clip_max,
                "... at most this many, the closest by their sketch (0 = "
                "all)");
  flags->AddInt("short-route", &o.short_route,
                "... from the tree's and the route's candidates and this "
                "many more short clips, closest by the route's sketch "
                "distance (0 = none)");
  flags->AddFloat("short-route-share", &o.short_route_share,
                  "... or, where more, this share of the clips sketched (0 = "
                  "exactly --short-route)");
  flags->AddInt("short-scale-clips", &o.short_scale_clips,
                "past this many clips sketched, the short-clip ratio grows "
                "with their square root, up to twice --short-clip-ratio (0 = "
                "fixed)");
  flags->AddFloat("value-weight", &o.match.value_weight,
                  "level-1 value term weight");
  flags->AddFloat("frame-warp-penalty", &o.match.frame_warp_penalty,
                  "non-diagonal frame step cost (exhaustive DTW, corridor; "
                  "the old spelling --warp-penalty sets this one too, not "
                  "--interval-warp-penalty)");
  flags->AddAlias("warp-penalty", "frame-warp-penalty");
  flags->AddFloat("interval-warp-penalty", &o.match.interval_warp_penalty,
                  "two-level level-1 non-diagonal (interval) step cost");
  flags->AddString("level2", &level2_,
                   "level 2: arcs (paper), frames (resampled) or corridor "
                   "(frame corridor for all)");
  flags->AddInt("corridor-margin", &o.match.corridor_margin,
                "frames around the matched intervals");
  flags->AddInt("corridor-intervals", &o.match.corridor_intervals,
                "neighbouring intervals in the corridor");
}

void SearchFlags::RegisterExperiments(Flags* flags) {
  SearchOptions& o = options_;
  flags->AddFloat("refine-w-d", &o.refine_w_d,
                  "experiment: level-1 weight in the re-ranked head");
  flags->AddInt("min-leaves", &o.min_leaves,
                "experiment: with --leaf-ratio, leaves always visited per "
                "query unit");
  flags->AddFloat("leaf-ratio", &o.leaf_ratio,
                  "experiment (lost recall, docs/design.md): adaptive leaves, "
                  "past --min-leaves visit branches within this ratio of the "
                  "first leaf's distance (0 = off)");
  flags->AddBool("probe-intervals", &o.probe_intervals,
                 "experiment: also probe the segment tree with the query's "
                 "interval means");
}

std::string SearchFlags::ToOptions(SearchOptions* out) const {
  SearchOptions o = options_;
  if (!ParseEnum(method_, &o.method)) {
    return "--method must be two-level or exhaustive, got '" + method_ + "'";
  }
  if (!ParseEnum(level2_, &o.match.level2)) {
    return "--level2 must be arcs, frames or corridor, got '" + level2_ + "'";
  }
  if (!ParseEnum(match_mode_, &o.match_mode)) {
    return "--match must be clip, window or auto, got '" + match_mode_ + "'";
  }
  if (!(o.min_confidence >= 0 && o.min_confidence <= 1)) {
    return "--min-confidence must be in [0, 1]";
  }
  o.match.joint_weights.clear();
  for (const std::string& item : SplitComma(joint_weights_, true)) {
    char* end = nullptr;
    const float w = std::strtof(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size()) {
      return "--joint-weights: not a number: '" + item + "'";
    }
    o.match.joint_weights.push_back(w);
  }
  std::string error;
  if (!o.IsValid(&error)) return error;
  *out = std::move(o);
  return "";
}

std::string SearchFlags::ToOptions(SearchOptions* out, int max_top,
                                   const std::string& note) const {
  SearchOptions o;
  if (std::string e = ToOptions(&o); !e.empty()) return e;
  if (o.top_k < 1 || o.top_k > max_top) {
    return "--top must be 1.." + std::to_string(max_top) + note;
  }
  *out = std::move(o);
  return "";
}

}  // namespace kinematch::tools
