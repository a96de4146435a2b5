// tools/cli/live_flags.cc: see live_flags.h.

#include "tools/cli/live_flags.h"

namespace kinematch::tools {

// One registration per flag: a data table (long_functions.py).
void LiveFlags::Register(Flags* flags_ptr, ServiceOptions* o) {
  Flags& flags = *flags_ptr;
  flags.AddDouble("window", &o->sessions.analyzer.window_seconds,
                  "sliding window, seconds");
  o->sessions.analyzer.history_seconds = kServeAnchoredHistorySeconds;
  flags.AddDouble("anchored-max", &o->sessions.analyzer.history_seconds,
                  "anchored: the run from where the current motion began "
                  "is searched up to this many seconds back ("
                  "see --anchored-run; 0, the default: --window; 8 names "
                  "long takes better at more search, docs/design.md)");
  flags.AddDouble("rate", &o->match_rate_hz,
                  "periodic MatchSets per session per second between "
                  "interval closes (0: only on closes)");
  flags.AddDouble("min-window", &o->min_window_seconds,
                  "no match on less, seconds");
  flags.AddString("window-mode", &window_mode,
                  "fixed (the last --window s), suffixes (also windows from "
                  "recent motion boundaries; the best is published) or "
                  "anchored (from where the current motion began)");
  flags.AddInt("max-suffixes", &o->window.max_suffixes,
               "windows searched per MatchSet (suffixes, anchored)");
  flags.AddFloat("switch-rise", &o->window.switch_rise,
                 "anchored: the anchored window's score must have risen "
                 "this share over its best before the anchor moves");
  flags.AddInt("switch-exclusive", &o->window.switch_exclusive,
               "anchored: the current label must be absent from this many "
               "first hits of a suffix that moves the anchor");
  flags.AddInt("switch-confirm", &o->window.switch_confirm,
               "anchored: MatchSets in a row whose suffix proposes the same "
               "new label before the anchor moves");
  flags.AddFloat("switch-margin", &o->window.switch_margin,
                 "anchored: a suffix naming another label must score this "
                 "share better to move the anchor");
  flags.AddFloat("switch-distance", &o->window.switch_distance,
                 "anchored: or its top hit's cost per frame must be under "
                 "this share of the anchored window's (0: off)");
  flags.AddFloat("switch-distance-spread", &o->window.switch_distance_spread,
                 "anchored: the spread a suffix needs for --switch-distance");
  // The anchored window's whole-take answer and its gates.
  flags.AddFloat(
      "clip-answer", &o->window.clip_ratio,
      "anchored: also match the anchored window against whole "
      "database motions and publish that when its best scores at "
      "most this x the window match's (0: off; 1, the default, names "
      "more whole takes at their end; searched on about one in seven "
      "MatchSets, docs/design.md)");
  flags.AddFloat("clip-cover", &o->window.clip_cover,
                 "clip answer: search whole takes only when the window's top "
                 "hit covers less than this share of its take (> 1: always)");
  flags.AddFloat("clip-min-window", &o->window.clip_min_seconds,
                 "clip answer: at --clip-answer for windows at least this "
                 "long (shorter: --clip-short-window), s");
  flags.AddFloat("clip-short-window", &o->window.clip_short_seconds,
                 "clip answer: windows from this long up to --clip-min-window "
                 "are searched too, at --clip-short-answer (>= "
                 "--clip-min-window: off), s");
  flags.AddFloat("clip-short-answer", &o->window.clip_short_ratio,
                 "clip answer: on those shorter windows it wins when its best "
                 "scores at most this x the window match's");
  flags.AddFloat("clip-backoff", &o->window.clip_backoff,
                 "clip answer: a clip search losing by r x skips the next "
                 "floor((r - 1) / this) MatchSets' (at most 4; 0: none)");
  flags.AddInt("clip-candidates", &o->window.clip_sketch_candidates,
               "clip answer: clip-sketch candidates it matches (0: the "
               "search's own share of the library)");
  flags.AddInt("clip-sketch-reads", &o->window.clip_sketch_reads,
               "clip answer: its sketch scan stops after reading this many "
               "clips (0: exact; the default never binds on <= 8,192 clips)");
  flags.AddFloat("clip-warp", &o->window.clip_warp_penalty,
                 "clip answer: the clip search's frame warp penalty, its own "
                 "tempo (0: the live search's 0.2; docs/design.md)");
  flags.AddBool("clip-rescore", &o->window.clip_rescore,
                "clip answer: publish its hits scored at the live search's "
                "own penalty, so their confidence is calibrated (=false: the "
                "clip search's scores; one search fewer per won MatchSet)");
  flags.AddInt("anchored-run", &o->window.anchored_run,
               "with --anchored-max: 0 the anchored window grows past "
               "--window; 1 it stays clamped and the clip search reads "
               "the whole anchored run; 2 the run is also searched and "
               "published");
  flags.AddFloat("event-confidence", &o->recognition.min_confidence,
                 "recognition events: top-hit confidence a vote needs");
  flags.AddInt("event-agree-hits", &o->recognition.agree_hits,
               "recognition events: hits from the top of a MatchSet that "
               "must name its top hit's label for it to vote");
  flags.AddInt("event-confirm", &o->recognition.confirm,
               "recognition events: consecutive votes that start a label");
  flags.AddInt("event-release", &o->recognition.release,
               "recognition events: answers without its vote that end it");
  flags.AddFloat("event-max-spread", &o->recognition.max_spread,
                 "recognition events: the largest window spread a vote may "
                 "have (1e30: no limit; a window grown across a change of "
                 "motion)");
}

std::string LiveFlags::ToOptions(ServiceOptions* o) const {
  if (!ParseEnum(window_mode, &o->window.mode)) {
    return "--window-mode must be fixed, suffixes or anchored";
  }
  return "";
}

}  // namespace kinematch::tools
