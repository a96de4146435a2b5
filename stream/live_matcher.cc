// stream/live_matcher.cc
#include "stream/live_matcher.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/confidence.h"

namespace kinematch {

namespace {

// False, with "NAME must be in [lo, hi]" in *error, unless lo <= v <= hi.
bool IntIn(int v, int lo, int hi, const char* name, std::string* error) {
  if (v >= lo && v <= hi) return true;
  if (error) {
    *error = std::string(name) + " must be in [" + std::to_string(lo) + ", " +
             std::to_string(hi) + "]";
  }
  return false;
}

// False, with "NAME must be finite and >= 0" in *error, unless it is.
bool FiniteNonNegative(double v, const char* name, std::string* error) {
  if (v >= 0 && std::isfinite(v)) return true;
  if (error) *error = std::string(name) + " must be finite and >= 0";
  return false;
}

}  // namespace

bool LiveWindowOptions::IsValid(std::string* error) const {
  if (!IntIn(max_suffixes, 1, 16, "max suffixes", error) ||
      !IntIn(switch_exclusive, 1, 100, "switch exclusive", error) ||
      !IntIn(switch_confirm, 1, 100, "switch confirm", error)) {
    return false;
  }
  if (!(switch_rise >= 0)) {
    if (error) *error = "switch rise must be >= 0";
    return false;
  }
  if (!IntIn(label_vote, 0, 100, "label vote", error) ||
      !FiniteNonNegative(clip_ratio, "clip answer ratio", error)) {
    return false;
  }
  if (!(clip_cover >= 0) || !(clip_min_seconds >= 0) ||
      !(clip_backoff >= 0 && std::isfinite(clip_backoff))) {
    if (error) {
      *error = "clip answer cover, min seconds and backoff must be >= 0";
    }
    return false;
  }
  if (!FiniteNonNegative(clip_short_seconds, "clip short window", error) ||
      !FiniteNonNegative(clip_short_ratio, "clip short answer ratio", error)) {
    return false;
  }
  if (!FiniteNonNegative(clip_warp_penalty, "clip warp penalty", error) ||
      !IntIn(anchored_run, 0, 2, "anchored run", error) ||
      !IntIn(clip_sketch_candidates, 0, 100000, "clip sketch candidates",
             error) ||
      !IntIn(clip_sketch_reads, 0, 1 << 30, "clip sketch reads", error)) {
    return false;
  }
  if (!(switch_distance >= 0 && switch_distance <= 1)) {
    if (error) *error = "switch distance must be in [0, 1]";
    return false;
  }
  if (!FiniteNonNegative(switch_min_spread, "switch min spread", error) ||
      !FiniteNonNegative(switch_distance_spread, "switch distance spread",
                         error)) {
    return false;
  }
  if (!(switch_margin >= 0 && switch_margin < 1)) {
    if (error) *error = "switch margin must be in [0, 1)";
    return false;
  }
  return true;
}

LiveMatcher::LiveMatcher(const LiveWindowOptions& options,
                         int min_window_frames)
    : options_(options), min_window_frames_(std::max(1, min_window_frames)) {}

double LiveMatcher::RelativeScore(const Database& db,
                                  const AnalyzedMotion& window,
                                  const std::vector<Hit>& hits) {
  if (hits.empty()) return HUGE_VAL;
  const ConfidenceCalibration* cal = db.calibration();
  const float floor =
      cal != nullptr ? cal->spread_floor() : kDefaultSpreadFloor;
  const float spread =
      QuerySpread(SeqView{window.seq.features.data(), window.seq.num_frames,
                          window.seq.dims},
                  &spread_sums_);
  last_spread_ = spread;
  return hits[0].score / (static_cast<double>(spread) + floor);
}

void LiveMatcher::ChooseStarts(const LiveAnalyzer& a, int longest) {
  starts_.clear();
  starts_.push_back(longest);
  const int now = a.feature_frames();
  const int k = options_.max_suffixes;
  const int lo_len = min_window_frames_;
  if (k <= 1 || now - longest <= lo_len) return;
  a.Boundaries(longest + 1, now - lo_len, options_.kinetic, options_.gaussian,
               &boundaries_);
  // Targets spread geometrically from the longest window down to the
  // shortest: the boundary nearest each (in log length), each used once.
  const double top = now - longest;
  const double ratio = std::pow(lo_len / top, 1.0 / (k - 1));
  for (int t = 1; t < k && !boundaries_.empty(); ++t) {
    const double target = std::log(top * std::pow(ratio, t));
    size_t best = 0;
    double best_d = HUGE_VAL;
    for (size_t i = 0; i < boundaries_.size(); ++i) {
      const double d = std::abs(std::log(now - boundaries_[i]) - target);
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    starts_.push_back(boundaries_[best]);
    boundaries_.erase(boundaries_.begin() + static_cast<long>(best));
  }
}

void LiveMatcher::Search(const Database& db, const AnalyzedMotion& w, int top_k,
                         MatchMode mode, std::vector<Hit>* hits, Matched* m,
                         SearchCandidates* candidates) {
  search_.top_k = top_k;
  search_.match_mode = mode;
  db.Search(ViewOf(w), search_, &scratch_, &stats_, hits, candidates);
  ++m->searches;
}

void LiveMatcher::ClipSearch(const Database& db, const AnalyzedMotion& w,
                             int top_k, float warp_penalty,
                             std::vector<Hit>* hits, Matched* m,
                             SearchCandidates* kept) {
  const int candidates = search_.sketch_candidates;
  const float share = search_.sketch_share;
  const float warp = search_.match.frame_warp_penalty;
  const int reads = search_.sketch_read_max;
  search_.sketch_read_max = options_.clip_sketch_reads;
  if (options_.clip_sketch_candidates > 0 && candidates > 0) {
    search_.sketch_candidates = options_.clip_sketch_candidates;
    search_.sketch_share = 0;
  }
  search_.match.frame_warp_penalty = warp_penalty;
  Search(db, w, top_k, MatchMode::kAuto, hits, m, kept);
  search_.match.frame_warp_penalty = warp;
  search_.sketch_candidates = candidates;
  search_.sketch_share = share;
  search_.sketch_read_max = reads;
}

int LiveMatcher::AnchoredWindow(const LiveAnalyzer& a,
                                const LiveMatchState& state,
                                AnalyzedMotion* window, bool* at_anchor,
                                bool* run_held) {
  const int fixed = a.window_start();
  // From the anchor; an anchor older than the window is clamped to the
  // fixed window, unless the analyser still holds it (a history longer
  // than the window, LiveAnalyzerOptions::history_seconds): the anchored
  // window of a long motion grows past the window.
  const double window_frames =
      a.options().window_seconds * a.options().analysis.normalize.fps;
  const bool older = a.options().window_seconds > 0 &&
                     a.feature_frames() - state.anchor > window_frames;
  const bool held = state.anchor >= a.HistoryStart();
  *run_held = options_.anchored_run > 0 && older && held;
  const bool grow = older && held && options_.anchored_run == 0;
  int from = grow ? state.anchor : std::max(state.anchor, fixed);
  *at_anchor = !older || grow;
  if (from != fixed) {
    // The anchored window replaces the fixed one.
    if (a.BuildWindowFrom(from, &suffix_, min_window_frames_)) {
      from = a.window_start();
      std::swap(*window, suffix_);
    } else {
      from = fixed;  // too short yet: the fixed window
      *at_anchor = false;
    }
  }
  return from;
}

bool LiveMatcher::RunAnswer(const LiveAnalyzer& a, const Database& db,
                            LiveMatchState* state, AnalyzedMotion* window,
                            std::vector<Hit>* hits, Matched* m) {
  if (!a.BuildWindowFrom(state->anchor, &run_window_, min_window_frames_)) {
    return false;
  }
  const int start = a.window_start();
  if (options_.anchored_run == 2) {
    Search(db, run_window_, top_k_, match_mode_, &run_hits_, m);
    if (run_hits_.empty()) return false;
    if (options_.clip_ratio > 0) {
      ClipAnswer(a, db, state, run_window_, &run_hits_, m);
    }
    hits->swap(run_hits_);
  } else if (!ClipAnswer(a, db, state, run_window_, hits, m)) {
    return false;
  }
  std::swap(*window, run_window_);
  m->start = start;
  last_.route = LastMatch::kRun;
  return true;
}

bool LiveMatcher::ClipAnswer(const LiveAnalyzer& a, const Database& db,
                             LiveMatchState* state,
                             const AnalyzedMotion& window,
                             std::vector<Hit>* hits, Matched* m) {
  const Hit& top = (*hits)[0];
  const double take = db.info(top.motion).source_frames;
  last_.window_motion = top.motion;
  last_.window_score = top.score;
  last_.window_cover = (top.end_frame - top.start_frame) / take;
  last_.clip_frames = window.seq.num_frames;
  if (state->clip_skip > 0) {  // the last clip search lost by far
    --state->clip_skip;
    last_.clip = LastMatch::kClipBackoff;
    return false;
  }
  const double min_frames =
      options_.clip_min_seconds * a.options().analysis.normalize.fps;
  if (!(top.end_frame - top.start_frame < options_.clip_cover * take)) {
    last_.clip = LastMatch::kClipCovered;
    return false;
  }
  // From clip_short_seconds, a window under clip_min_seconds is searched
  // too, at its own ratio.
  const double fps = a.options().analysis.normalize.fps;
  const bool short_window = window.seq.num_frames < min_frames;
  if (short_window &&
      !(options_.clip_short_seconds < options_.clip_min_seconds &&
        window.seq.num_frames >= options_.clip_short_seconds * fps)) {
    last_.clip = LastMatch::kClipShort;
    return false;
  }
  const double ratio =
      short_window ? options_.clip_short_ratio : options_.clip_ratio;
  // Is the motion complete? The same window against whole takes: those
  // no longer than the search's clip_max_ratio x the window matched
  // whole (the clip-sketch candidates among them), longer ones as
  // windows with their charge (MatchMode::kAuto), at the clip search's
  // own warp penalty (clip_warp_penalty).
  const float warp = search_.match.frame_warp_penalty;
  const bool rescore = options_.clip_rescore &&
                       options_.clip_warp_penalty > 0 &&
                       options_.clip_warp_penalty != warp;
  // A rescore matches the same candidates (SearchCandidates): kept from
  // this search, for this window only.
  clip_candidates_.Clear();
  ClipSearch(db, window, top_k_,
             options_.clip_warp_penalty > 0 ? options_.clip_warp_penalty : warp,
             &clip_hits_, m, rescore ? &clip_candidates_ : nullptr);
  last_.clip = LastMatch::kClipLost;
  if (clip_hits_.empty()) return false;
  last_.clip_motion = clip_hits_[0].motion;
  last_.clip_score = clip_hits_[0].score;
  last_.clip_confidence = clip_hits_[0].confidence;
  const double r = clip_hits_[0].score / static_cast<double>(top.score);
  if (options_.clip_backoff > 0 && r > 1) {
    state->clip_skip = static_cast<int>(
        std::min(4.0, std::floor((r - 1) / options_.clip_backoff)));
  }
  if (clip_hits_[0].score <= ratio * top.score) {
    // The switch test reads the lower of the two searches' scores: a win
    // at a ratio over 1 (clip_short_ratio) does not make the anchored
    // window look worse than its window search found it.
    clip_choice_score_ = std::min(clip_hits_[0].score, top.score);
    if (rescore) {
      RescoreClipHits(db, window, m);
    }
    last_.published_score = clip_hits_[0].score;
    last_.published_confidence = clip_hits_[0].confidence;
    hits->swap(clip_hits_);
    last_.clip = LastMatch::kClipWon;
    return true;
  }
  return false;
}

void LiveMatcher::RescoreClipHits(const Database& db,
                                  const AnalyzedMotion& window, Matched* m) {
  // The clip search again at the search's own warp penalty: the same
  // candidates (the tree and the sketches do not read the penalty, nor the
  // depth; the clip search's, clip_candidates_, not collected again), its
  // head re-ranked by the corridor at that penalty. Deeper than the
  // published hits, so that a hit the penalty pushes down is still found.
  ClipSearch(db, window, std::max(top_k_, options_.switch_exclusive),
             search_.match.frame_warp_penalty, &rescore_hits_, m,
             &clip_candidates_);
  clip_candidates_.Clear();
  // Each published hit takes the same take's hit of that search (its
  // window, distance, score and confidence); one that search did not keep
  // (it scored above its deepest hit) goes, but the top hit stays, at
  // confidence 0 (nothing close at the window's penalty). The choice's top
  // stays first; the others follow it best first (HitBefore, the wire's
  // order), and those that now score below it go.
  size_t kept = 0;
  for (size_t i = 0; i < clip_hits_.size(); ++i) {
    const Hit& h = clip_hits_[i];
    const Hit* found = nullptr;
    for (const Hit& r : rescore_hits_) {
      if (r.motion == h.motion) {
        found = &r;
        break;
      }
    }
    if (found != nullptr) {
      clip_hits_[kept++] = *found;
    } else if (i == 0) {
      ++last_.rescore_missing;
      clip_hits_[kept] = h;
      clip_hits_[kept].score = HUGE_VALF;
      clip_hits_[kept].distance = HUGE_VALF;
      clip_hits_[kept++].confidence = 0;
    } else {
      ++last_.rescore_missing;
    }
  }
  clip_hits_.resize(kept);
  if (kept < 2) return;
  const Hit top = clip_hits_[0];
  auto below = std::remove_if(clip_hits_.begin() + 1, clip_hits_.end(),
                              [&](const Hit& h) { return HitBefore(h, top); });
  last_.rescore_dropped = static_cast<int>(clip_hits_.end() - below);
  clip_hits_.erase(below, clip_hits_.end());
  std::sort(clip_hits_.begin() + 1, clip_hits_.end(), HitBefore);
}

int LiveMatcher::BestSuffix(const LiveAnalyzer& a, const Database& db, int from,
                            const std::vector<Hit>& hits, double anchored,
                            double anchored_distance, double* best,
                            Matched* m) {
  *best = HUGE_VAL;
  int best_start = -1;
  for (size_t i = 1; i < starts_.size(); ++i) {
    if (!a.BuildWindowFrom(starts_[i], &suffix_, min_window_frames_)) {
      continue;
    }
    const int start = a.window_start();
    if (start <= from) continue;
    // As deep as the switch test looks (the first hits of a deeper search
    // are those of a shallower one, core/search.h).
    Search(db, suffix_, std::max(top_k_, options_.switch_exclusive),
           match_mode_, &suffix_hits_, m);
    const double score = RelativeScore(db, suffix_, suffix_hits_);
    suffix_spread_ = last_spread_;
    bool other_label = !suffix_hits_.empty();
    if (other_label && !hits.empty()) {
      const std::string& current = db.info(hits[0].motion).label;
      const size_t top = std::min<size_t>(
          suffix_hits_.size(), std::max(1, options_.switch_exclusive));
      for (size_t h = 0; h < top && other_label; ++h) {
        other_label = db.info(suffix_hits_[h].motion).label != current;
      }
    }
    const bool closer =
        score < (1.0 - options_.switch_margin) * anchored ||
        (!suffix_hits_.empty() && !hits.empty() &&
         suffix_hits_[0].score < options_.switch_distance * anchored_distance &&
         suffix_spread_ >= options_.switch_distance_spread);
    const bool passed = risen_ && other_label && score < *best && closer &&
                        suffix_spread_ >= options_.switch_min_spread;
    if (trace_ != nullptr && !suffix_hits_.empty()) {
      SwitchTrial t;
      t.anchor = from;
      t.start = start;
      t.risen = risen_;
      t.exclusive = other_label;
      t.passed = passed;
      t.label = db.info(suffix_hits_[0].motion).label;
      t.score = score;
      t.distance = suffix_hits_[0].score;
      t.confidence = suffix_hits_[0].confidence;
      t.frames = suffix_.seq.num_frames;
      t.spread = suffix_spread_;
      if (!hits.empty()) {
        t.current = db.info(hits[0].motion).label;
        t.anchored = anchored;
        t.anchored_distance = anchored_distance;
        t.anchored_confidence = hits[0].confidence;
        t.anchored_spread = anchored_spread_;
      }
      t.anchored_frames = anchored_frames_;
      trace_->push_back(t);
    }
    if (passed) {
      *best = score;
      best_start = start;
      std::swap(best_window_, suffix_);
      best_hits_.swap(suffix_hits_);
    }
  }
  return best_start;
}

// Anchored mode: the window from the anchor (where the current motion
// began), and the anchor moved to a suffix's start when a suffix names
// another motion clearly better, confirmed (see LiveWindowOptions).
void LiveMatcher::MatchAnchored(const LiveAnalyzer& a, const Database& db,
                                LiveMatchState* state, AnalyzedMotion* window,
                                std::vector<Hit>* hits, Matched* out) {
  Matched& m = *out;
  bool at_anchor = false, run_held = false;
  const int from = AnchoredWindow(a, *state, window, &at_anchor, &run_held);
  m.start = from;
  Search(db, *window, top_k_, match_mode_, hits, &m);
  bool clip_won = false;
  if (at_anchor && options_.clip_ratio > 0 && !hits->empty()) {
    clip_won = ClipAnswer(a, db, state, *window, hits, &m);
  }
  // The switch test reads the scores the answer was chosen by: a won clip
  // answer's at its own penalty (its published ones are rescored).
  const double anchored_distance =
      clip_won ? clip_choice_score_
               : (hits->empty() ? HUGE_VAL : (*hits)[0].score);
  double anchored = RelativeScore(db, *window, *hits);
  if (clip_won) {
    anchored = anchored_distance /
               (last_spread_ + (db.calibration() != nullptr
                                    ? db.calibration()->spread_floor()
                                    : kDefaultSpreadFloor));
  }
  anchored_spread_ = last_spread_;
  const bool risen =
      !(anchored <= (1.0 + options_.switch_rise) * state->anchor_best);
  risen_ = risen;
  anchored_frames_ = window->seq.num_frames;
  if (risen || (trace_ != nullptr && trace_all_))
    ChooseStarts(a, from);
  else
    starts_.assign(1, from);
  double best = HUGE_VAL;
  const int best_start =
      BestSuffix(a, db, from, *hits, anchored, anchored_distance, &best, &m);
  bool moved = false;
  if (best_start >= 0) {
    const std::string& label = db.info(best_hits_[0].motion).label;
    if (state->proposals > 0 && label == state->proposed) {
      ++state->proposals;
    } else {
      state->proposed = label;
      state->proposed_start = best_start;
      state->proposals = 1;
    }
    moved = state->proposals >= options_.switch_confirm;
  } else {
    state->proposals = 0;
  }
  if (moved) {  // a new motion began at the first proposal's start
    std::swap(*window, best_window_);
    hits->swap(best_hits_);
    state->anchor_best = best;
    state->anchor = std::min(state->proposed_start, best_start);
    state->proposals = 0;
    state->clip_skip = 0;
    m.start = best_start;
    last_.route = LastMatch::kSuffix;
  } else {
    state->anchor_best = std::min(state->anchor_best, anchored);
    m.start = from;
    // anchored_run keeps the held anchor (the run's start) past the window.
    if (!run_held) state->anchor = from;
    if (run_held && !hits->empty() &&
        (options_.clip_ratio > 0 || options_.anchored_run == 2)) {
      RunAnswer(a, db, state, window, hits, &m);
    }
  }
}

// Fixed and suffixes modes: the fixed window, and in suffixes mode the
// best-scoring of the suffixes from recent boundaries.
void LiveMatcher::MatchSuffixes(const LiveAnalyzer& a, const Database& db,
                                AnalyzedMotion* window, std::vector<Hit>* hits,
                                Matched* out) {
  Matched& m = *out;
  const int fixed = a.window_start();
  Search(db, *window, top_k_, match_mode_, hits, &m);
  if (options_.mode == WindowMode::kSuffixes) {
    ChooseStarts(a, fixed);
    double best = RelativeScore(db, *window, *hits);
    for (size_t i = 1; i < starts_.size(); ++i) {
      if (!a.BuildWindowFrom(starts_[i], &suffix_, min_window_frames_)) {
        continue;
      }
      const int start = a.window_start();
      Search(db, suffix_, top_k_, match_mode_, &suffix_hits_, &m);
      const double score = RelativeScore(db, suffix_, suffix_hits_);
      if (score < best) {
        best = score;
        m.start = start;
        std::swap(*window, suffix_);
        hits->swap(suffix_hits_);
      }
    }
  }
}

void LiveMatcher::VoteLabel(const Database& db, std::vector<Hit>* hits) {
  const size_t k = std::min<size_t>(hits->size(), options_.label_vote);
  if (k < 2) return;
  votes_.assign(k, 0);
  size_t best = 0;
  for (size_t i = 0; i < k; ++i) {
    const std::string& label = db.info((*hits)[i].motion).label;
    size_t first = i;  // the first hit of this label
    for (size_t j = 0; j < i; ++j) {
      if (db.info((*hits)[j].motion).label == label) {
        first = j;
        break;
      }
    }
    if (++votes_[first] > votes_[best] ||
        (votes_[first] == votes_[best] && first < best)) {
      best = first;
    }
  }
  std::rotate(hits->begin(), hits->begin() + static_cast<long>(best),
              hits->begin() + static_cast<long>(best) + 1);
}

LiveMatcher::Matched LiveMatcher::Match(
    const LiveAnalyzer& a, const Database& db, const SearchOptions& search,
    LiveMatchState* state, AnalyzedMotion* window, std::vector<Hit>* hits) {
  search_ = search;
  search_.min_confidence = 0;  // every hit; the threshold applies below
  top_k_ = search.top_k;       // the suffixes of kAnchored go deeper
  match_mode_ = search.match_mode;
  Matched m;
  last_ = LastMatch();
  const int fixed = a.window_start();  // BuildWindow's, on this frame
  m.start = fixed;
  if (options_.mode == WindowMode::kAnchored) {
    MatchAnchored(a, db, state, window, hits, &m);
  } else {
    MatchSuffixes(a, db, window, hits, &m);
  }
  VoteLabel(db, hits);
  if (hits->size() > static_cast<size_t>(search.top_k)) {
    hits->resize(static_cast<size_t>(search.top_k));
  }
  m.spread = QuerySpread(SeqView{window->seq.features.data(),
                                 window->seq.num_frames, window->seq.dims},
                         &spread_sums_);
  if (search.min_confidence > 0) {
    // "Nothing close": the published window's hits below the threshold go,
    // so its MatchSet may carry none (docs/wire.md).
    size_t kept = 0;
    for (const Hit& h : *hits) {
      if (h.confidence >= search.min_confidence) (*hits)[kept++] = h;
    }
    hits->resize(kept);
  }
  return m;
}

}  // namespace kinematch
