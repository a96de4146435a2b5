// tools/cli/search_flags.cc: see search_flags.h.

#include "tools/cli/search_flags.h"

#include <cstdio>
#include <cstdlib>

#include "core/confidence.h"
#include "tools/cli/common.h"

namespace kinematch::tools {

namespace {

// "0"/"arcs", "1"/"frames", "2"/"corridor" (the numbers: the flag's old
// spelling).
bool ParseLevel2(const std::string& text, Level2* out) {
  if (text == "0" || text == "arcs") {
    *out = Level2::kArcs;
  } else if (text == "1" || text == "frames") {
    *out = Level2::kFrames;
  } else if (text == "2" || text == "corridor") {
    *out = Level2::kCorridor;
  } else {
    return false;
  }
  return true;
}

const char* Level2Name(Level2 level2) {
  switch (level2) {
    case Level2::kFrames:
      return "frames";
    case Level2::kCorridor:
      return "corridor";
    case Level2::kArcs:
      break;
  }
  return "arcs";
}

}  // namespace

SearchFlags::SearchFlags(const SearchOptions& d)
    : defaults_(d),
      method_(SearchMethodName(d.method)),
      top_(d.top_k),
      max_leaves_(d.max_leaves),
      max_candidates_(d.max_candidates),
      sketch_candidates_(d.sketch_candidates),
      refine_top_(d.refine_top),
      refine_max_(d.refine_max),
      refine_share_(d.refine_share),
      sketch_share_(d.sketch_share),
      w_d_(d.match.w_d),
      w_i_(d.match.w_i),
      value_weight_(d.match.value_weight),
      warp_(d.match.frame_warp_penalty),
      interval_warp_(d.match.warp_penalty),
      refine_w_d_(d.refine_w_d),
      min_confidence_(d.min_confidence),
      level2_(Level2Name(d.match.level2)),
      corridor_margin_(d.match.corridor_margin),
      corridor_intervals_(d.match.corridor_intervals),
      min_leaves_(d.min_leaves),
      leaf_ratio_(d.leaf_ratio),
      probe_intervals_(d.probe_intervals),
      match_mode_(MatchModeName(d.match_mode)),
      clip_max_ratio_(d.clip_max_ratio),
      hub_weight_(d.hub_weight) {}

void SearchFlags::Register(Flags* flags, bool tuning) {
  flags->AddString("method", &method_, "two-level or exhaustive");
  flags->AddInt("top", &top_, "number of matches");
  flags->AddInt("max-leaves", &max_leaves_, "tree leaves per query segment");
  flags->AddInt("max-candidates", &max_candidates_,
                "candidate motions matched, best by segment votes (0 = all)");
  flags->AddInt("sketch-candidates", &sketch_candidates_,
                "also match the clips whose whole-clip sketch is closest to "
                "the query's, this many (0 = none)");
  flags->AddDouble("sketch-share", &sketch_share_,
                   "... or this share of the clips, where more (0 = exactly "
                   "--sketch-candidates)");
  flags->AddInt("refine-top", &refine_top_,
                "best candidates re-ranked by frame-level DTW (at least)");
  flags->AddInt("refine-max", &refine_max_,
                "the re-ranked head may grow to this many candidates");
  flags->AddDouble("refine-share", &refine_share_,
                   "re-rank this share of the candidate motions, from "
                   "--refine-top up to --refine-max (0 = --refine-top)");
  flags->AddDouble("w-d", &w_d_, "eq. 9 weight of the level-1 score");
  flags->AddDouble("w-i", &w_i_, "eq. 9 weight of the level-2 score");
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
  flags->AddDouble("min-confidence", &min_confidence_, threshold);
  flags->AddDouble("hub-weight", &hub_weight_,
                   "rank by distance - this x the matched motion's "
                   "neighbourhood radius (0 = by distance; an index without "
                   "radii ranks by distance)");
  if (!tuning) return;
  flags->AddDouble("clip-ratio", &clip_max_ratio_,
                   "--match auto: longest motion matched as a clip, in query "
                   "lengths");
  flags->AddDouble("value-weight", &value_weight_, "level-1 value term weight");
  flags->AddDouble("warp-penalty", &warp_,
                   "non-diagonal frame step cost (exhaustive DTW, corridor)");
  flags->AddDouble("interval-warp-penalty", &interval_warp_,
                   "two-level level-1 non-diagonal step cost");
  flags->AddString("level2", &level2_,
                   "level 2: arcs (paper), frames (resampled) or corridor "
                   "(frame corridor for all)");
  flags->AddInt("corridor-margin", &corridor_margin_,
                "frames around the matched intervals");
  flags->AddInt("corridor-intervals", &corridor_intervals_,
                "neighbouring intervals in the corridor");
  flags->AddDouble("refine-w-d", &refine_w_d_,
                   "level-1 weight in the re-ranked head");
  flags->AddInt("min-leaves", &min_leaves_,
                "with --leaf-ratio: leaves always visited per query unit");
  flags->AddDouble("leaf-ratio", &leaf_ratio_,
                   "adaptive leaves: past --min-leaves, visit branches within "
                   "this ratio of the first leaf's distance (0 = off)");
  flags->AddBool("probe-intervals", &probe_intervals_,
                 "also probe the segment tree with the query's interval means");
}

std::string SearchFlags::ToOptions(SearchOptions* out) const {
  SearchOptions o = defaults_;
  if (!ParseSearchMethod(method_, &o.method)) {
    return "--method must be two-level or exhaustive, got '" + method_ + "'";
  }
  if (!ParseLevel2(level2_, &o.match.level2)) {
    return "--level2 must be arcs, frames or corridor, got '" + level2_ + "'";
  }
  if (!ParseMatchMode(match_mode_, &o.match_mode)) {
    return "--match must be clip, window or auto, got '" + match_mode_ + "'";
  }
  o.clip_max_ratio = static_cast<float>(clip_max_ratio_);
  o.top_k = top_;
  o.max_leaves = max_leaves_;
  o.max_candidates = max_candidates_;
  o.sketch_candidates = sketch_candidates_;
  o.sketch_share = static_cast<float>(sketch_share_);
  o.refine_top = refine_top_;
  o.refine_max = refine_max_;
  o.refine_share = static_cast<float>(refine_share_);
  o.match.w_d = static_cast<float>(w_d_);
  o.match.w_i = static_cast<float>(w_i_);
  o.match.value_weight = static_cast<float>(value_weight_);
  o.match.frame_warp_penalty = static_cast<float>(warp_);
  o.match.warp_penalty = static_cast<float>(interval_warp_);
  o.match.corridor_margin = corridor_margin_;
  o.match.corridor_intervals = corridor_intervals_;
  o.refine_w_d = static_cast<float>(refine_w_d_);
  o.min_leaves = min_leaves_;
  o.leaf_ratio = static_cast<float>(leaf_ratio_);
  o.probe_intervals = probe_intervals_;
  o.hub_weight = static_cast<float>(hub_weight_);
  if (!(min_confidence_ >= 0 && min_confidence_ <= 1)) {
    return "--min-confidence must be in [0, 1]";
  }
  o.min_confidence = static_cast<float>(min_confidence_);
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

}  // namespace kinematch::tools
