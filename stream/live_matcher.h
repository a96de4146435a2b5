// stream/live_matcher.h: which window of a live session a MatchSet
// describes, and its search (docs/design.md "Live windows that start where
// the motion starts").
//
// A performer goes from one motion to the next without a pause; a window
// of the last `--window` seconds keeps naming the previous motion until it
// has left the window. The modes:
//   kFixed     the last window seconds from the first kinetic interval
//              starting in them (LiveAnalyzer::BuildWindow): the only mode
//              up to wire v1.3;
//   kSuffixes  that window and up to max_suffixes - 1 suffixes starting at
//              motion boundaries (LiveAnalyzer::Boundaries: kinetic-interval
//              and Gaussian-segment starts), at least min_window long, at
//              lengths spread geometrically between the two; the one whose
//              top hit has the lowest relative score (the score the
//              confidence is read from, core/confidence.h) is published;
//   kAnchored  the window starts at the session's anchor, where its current
//              motion began (the session's start at first; clamped to the
//              fixed window), and grows with the motion; up to
//              max_suffixes - 1 shorter suffixes from boundaries after the
//              anchor are searched beside it, and when the best of them
//              names another label (the current one absent from its
//              first switch_exclusive hits) and scores below (1 -
//              switch_margin) x the anchored window's relative score (or,
//              when it moves, its cost per frame below switch_distance x
//              the anchored window's), while the
//              anchored window scores above (1 + switch_rise) x its lowest
//              since the anchor was set, in switch_confirm consecutive
//              MatchSets, a new motion began: the anchor moves to the first
//              proposal's start and the suffix is published. The anchored
//              window is also searched as a clip (clip_ratio, at the clip
//              search's own warp penalty clip_warp_penalty), and that
//              answer published when it is as close (its hits scored at
//              the search's penalty, clip_rescore): the motion is
//              complete. With a history longer than the window (serve's
//              --anchored-max 8, opt-in), a motion longer than the window is
//              searched whole as well, and that run published
//              (anchored_run).
// The published window is the one searched: its start is what the MatchSet's
// window_first_seq says.
//
// Cost: one search per window tried (Matched::searches), so kSuffixes and
// kAnchored cost up to max_suffixes searches per MatchSet, kAnchored one
// more for the run (anchored_run 2, while the anchor is older than the
// window: 2.23-2.38 -> 2.54-2.68 searches per MatchSet in the replays) and
// one for the clip answer (which matches the search's clip-sketch
// candidates whole), and one more when it wins (its hits rescored at the
// search's own warp penalty, clip_rescore: 3.6-3.7 % of the MatchSets in
// the replays, +0.03-0.04 searches per MatchSet; it matches the clip
// search's candidates, SearchCandidates, without collecting them again:
// ~5 % of a clip search at 10 M frames); kAnchored's suffixes keep
// switch_exclusive hits, so they abandon fewer candidates; no allocation once
// the scratch has grown. The published hits are the caller's top_k. The clip
// answer's search ran on 13-17 % of the MatchSets at ae0d166 (its gates,
// LiveWindowOptions::clip_cover); the short windows' clip answer
// (clip_short_seconds) adds 0.13-0.15 searches per MatchSet.
//
// Thread safety: a LiveMatcher is one thread's scratch (a service worker
// keeps one); Match() reads the analyser and the database only.

#ifndef KINEMATCH_STREAM_LIVE_MATCHER_H_
#define KINEMATCH_STREAM_LIVE_MATCHER_H_

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/analysis.h"
#include "core/database.h"
#include "core/enum_names.h"
#include "core/live_analyzer.h"
#include "core/search.h"

namespace kinematch {

enum class WindowMode : int { kFixed = 0, kSuffixes = 1, kAnchored = 2 };
template <>
struct EnumNames<WindowMode> : EnumNamesBase<WindowMode> {
  static constexpr const char* kNames[] = {"fixed", "suffixes", "anchored"};
  static constexpr WindowMode kLast = WindowMode::kAnchored;
  static constexpr const char* kUnknown = "anchored";  // the default's
};

// The history `serve` gives a session's analyser by default
// (LiveAnalyzerOptions::history_seconds, --anchored-max): 0, the window is
// the limit. With 8 (`--anchored-max 8`) an anchored run longer than the
// window is also searched whole (LiveWindowOptions::anchored_run; replays,
// seeds 1-5, end-of-clip summed 3.924 -> 3.987), but lock step at 32
// sessions then adds 3.77-3.90 ms of p99 over the floor against 2.14-2.28
// (its searches of up to 8 s): opt-in, docs/design.md "Long takes: the
// anchored run".
inline constexpr double kServeAnchoredHistorySeconds = 0;

struct LiveWindowOptions {
  WindowMode mode = WindowMode::kAnchored;
  // Windows searched per MatchSet, [1, 16]. 3 (was 4): with
  // switch_exclusive 16 the same answers within a clip, 2.82 -> 2.23
  // searches per MatchSet (docs/design.md).
  int max_suffixes = 3;
  bool kinetic = true;         // candidate starts: kinetic-interval starts
  bool gaussian = true;        // and Gaussian-segment starts
  float switch_margin = 0.1f;  // kAnchored, in [0, 1)
  // kAnchored: a suffix also passes the score part of the switch test
  // when its top hit's score (the cost per query frame, not divided by
  // the window's spread) is below switch_distance x the anchored window's
  // top hit's score, in [0, 1]. The relative score rewards spread: a
  // window spanning two motions has more of it, so the mixed anchored
  // window's relative score looks as good as the new motion's pure
  // suffix (1.0-2.3x in the failed switches); the cost per frame does
  // not. 0.9 (0 before): replays, seeds 1-5, end-of-clip and second half
  // no worse on any seed, onset median 0.00-0.17 s earlier, single clips
  // no worse, fewer searches per MatchSet (docs/design.md "The switch
  // test's score"). 0: off (the relative score alone).
  float switch_distance = 0.9f;
  // ... but only for a suffix that moves: QuerySpread >= this. A near-still
  // suffix (the pose held at the end of a take) lies at a small cost per
  // frame from the still parts of many takes; it passes by the relative
  // score alone, whose spread floor is there for it. 0.02: a deposit's
  // held end (spread 0.012) split from the take at 0.01, not at 0.015-0.03
  // (tests/stream/live_matcher_test.cc); replays 0.015-0.02 equal, 0.03
  // one clip lower (docs/design.md).
  float switch_distance_spread = 0.02f;
  // kAnchored: a suffix moves the anchor (by either route) only when its
  // QuerySpread is at least this; 0 (the default): no floor. Measured and
  // lost (docs/design.md "Long takes"); eval's --switch-min-spread.
  float switch_min_spread = 0;
  // kAnchored: the anchored window's relative score must also have risen
  // past (1 + switch_rise) x its lowest since the anchor was set (the
  // current motion stopped explaining the window); >= 0, inf = never.
  float switch_rise = 0.25f;
  // kAnchored: consecutive MatchSets whose best suffix names the same other
  // label before the anchor moves (to the first one's start), >= 1.
  int switch_confirm = 1;
  // kAnchored: the anchored window's label must be absent from the first
  // switch_exclusive hits of the suffix (1: only its top hit differs); the
  // suffixes are searched that deep whatever the caller's top_k. 16, the
  // live preset's max_candidates: no candidate the suffix's search matched
  // may have the current label (against 3 before: end-of-clip 0.650 ->
  // 0.762, single clips 0.775 -> 0.863, docs/design.md). In a library of a
  // few motions per label, most candidates of any search share a label;
  // use a smaller depth there.
  int switch_exclusive = 16;
  // kAnchored: with clip_ratio > 0, the anchored window (while it starts
  // at its anchor, not clamped to the fixed window) is also searched
  // against whole takes (MatchMode::kAuto: each database motion no longer
  // than the search's clip_max_ratio x the window aligned whole, the
  // search's clip-sketch candidates among them; longer ones as windows
  // with auto's charge), and that search's hits are published (and its top
  // hit's score is the anchored window's) when its top hit scores at most
  // clip_ratio x the window search's: the motion is complete, it matches a
  // whole take as closely as a window of one. 1 (the default since the
  // gates below; 0 before): end-of-clip 0.762 -> 0.800, 0.800 -> 0.825,
  // 0.738 -> 0.750 on seeds 1-3 (replays), single clips no worse
  // (docs/design.md "Whole takes at the end of a motion"). 0: off, the
  // windows' searches alone.
  float clip_ratio = 1.0f;
  // The gates of that second search (it costs about three window
  // searches: it scans the clip sketches and matches its candidates
  // whole). It runs only when
  //   - the window search's top hit covers less than clip_cover of its
  //     take's frames (the window may be the start of a longer take, or
  //     the whole of a take the window search did not find; a window
  //     covering most of its take gets the same answer as a clip); > 1:
  //     whatever the cover;
  //   - the window is at least clip_min_seconds long (shorter windows'
  //     clip searches won in 10 of 768 MatchSets, seed 1, at ratio 1), or
  //     at least clip_short_seconds, at its own ratio (below);
  //   - the session's previous clip search did not lose by far: one whose
  //     top hit scored r x the window search's (r > 1) skips the next
  //     min(4, floor((r - 1) / clip_backoff)) MatchSets' clip searches
  //     (an anchor move ends the skip); 0: no skip.
  // Defaults 0.5 / 1.5 s / 1 (2 s since the short windows' ratio below):
  // 0.79 -> 0.13-0.17 clip searches per MatchSet,
  // search time per MatchSet p50 1.07-1.13x the windows' alone against
  // 1.9-2.1x ungated, the same end-of-clip as ungated over six replays.
  float clip_cover = 0.5f;
  float clip_min_seconds = 2.0f;
  float clip_backoff = 1.0f;
  // Shorter windows, from clip_short_seconds up to clip_min_seconds (the
  // other gates as above), run the clip search too, and its answer wins
  // there when its top hit scores at most clip_short_ratio x the window
  // search's. A window that short fits a part of many longer takes: a
  // raise-up of 1-1.7 s lies closer to the raise at a wave take's start
  // (14-23 % of it) than to any whole raise-up take, by a few per cent to
  // 1.3x at the clip search's penalty, and window matching names it wave
  // to its end; the whole raise-up takes are the clip search's top.
  // When such a win (ratio > 1) sets the anchored window's score for the
  // switch test, the test reads the window search's, the lower (a clip
  // answer won at ratio <= 1 gives its own, as before). 0.9 s, 1.5, with
  // clip_min_seconds 2 s (before: no short windows, clip_min_seconds
  // 1.5 s): replays, seeds 1-5, end-of-clip 0.800 / 0.850 / 0.787 / 0.787
  // / 0.738 -> 0.812 / 0.875 / 0.812 / 0.800 / 0.762, single clips no
  // lower on any seed (+1 / +2 / +1 / +1 / 0 clips), events precision
  // +0.02-0.05 on four seeds but recall 3 clips lower on seeds 2 and 4,
  // 2.34-2.48 -> 2.52-2.63 searches per MatchSet (docs/design.md "The clip
  // answer on short windows"). clip_short_seconds >= clip_min_seconds:
  // off (with clip_min_seconds 1.5: ae0d166's answers).
  float clip_short_seconds = 0.9f;
  float clip_short_ratio = 1.5f;
  // The clip search's frame_warp_penalty (SearchOptions::match; the
  // corridor's non-diagonal step and auto's window charge), in place of the
  // search's own (the live preset's 0.2); 0: the search's. A whole take
  // performed at another tempo pays for every held or skipped frame; the
  // best window of a take picks its own tempo. At 0.2 the clip search of a
  // whole raise-up played alone scored 1.4-3x the window search's (a wave's
  // raise) and lost the ratio test, while the same search named it right.
  // 0.01: replays, seeds 1-5, single clips end-of-clip 0.863 / 0.850 /
  // 0.850 / 0.838 / 0.850 -> 0.925 / 0.875 / 0.850 / 0.887 / 0.900,
  // performances' end-of-clip no lower on any seed, second half +0.004 to
  // +0.013 (docs/design.md "The clip answer at its own tempo").
  float clip_warp_penalty = 0.01f;
  // The clip search matches exactly this many clip-sketch candidates
  // (SearchOptions::sketch_candidates with sketch_share 0), not the
  // search's share of the library, so that its cost does not grow with the
  // library: on the 10 M-frame index the share's 400 candidates made its
  // p99 6.5 ms. 32 gives the same replays as the share on the index over
  // every real file. 0: the search's own sketch options.
  int clip_sketch_candidates = 32;
  // The clip search's read budget (SearchOptions::sketch_read_max): its
  // sketch route's ring scan stops once this many clips have been read, so
  // a live window far from every clip (whose exact 32 best lie among
  // thousands of near-equal distances) reads no more. 8,192 is above every
  // clip of the index over every real file (3,255 motions), so there it
  // never binds and the answers are the exact scan's; at 10 M frames the
  // far windows read up to 26 k. There, on 77 windows of performances,
  // 8,192 returned 99.1 % of the exact 32 and the same top label for 76;
  // 4,096, 92.7 % and 73 (docs/design.md "Rings around k-means cells").
  // 0: exact.
  int clip_sketch_reads = 8192;
  // What a won clip answer publishes: false, the clip search's hits with
  // their scores at clip_warp_penalty; true, each of those takes as the
  // same search scores it at the search's own penalty (one more clip
  // search, on the MatchSets it wins): the top hit chosen at
  // clip_warp_penalty first, the others best first after it (the wire's
  // order, by the rescored scores), less those that now score below the
  // top. The confidence calibration (core/confidence.h) was
  // drawn by the offline search (penalty 0.1), and every other live hit
  // is scored at the live preset's 0.2, so reads no higher than
  // calibrated; at 0.01 the clip answer's top scored 2.2-2.6x lower than
  // at 0.2 (mean confidence 0.62-0.65 against 0.36-0.37), and 21-30
  // MatchSets per replay read above the "nothing close" threshold only
  // because of it (docs/design.md "The clip answer at its own tempo").
  // The choice (the ratio test, the switch test, the top hit) reads the
  // scores at clip_warp_penalty either way.
  bool clip_rescore = true;
  // kAnchored, with the analyser holding more than the window
  // (LiveAnalyzerOptions::history_seconds, --anchored-max), an anchor
  // older than the window but still held:
  //   0  the anchored window grows past the window, from the anchor;
  //   1  the anchored window stays clamped to the fixed window (its search
  //      and the switch test as without the history), and only the clip
  //      answer's search reads the whole anchored run [anchor, now): when
  //      its top hit scores at most clip_ratio x the clamped window's, the
  //      run and its hits are published;
  //   2  as 1, but when the anchor did not move the run is also searched
  //      as a window (and its clip answer against that), and the run and
  //      its hits are published: the switch test sees the clamped window,
  //      the answer the whole motion.
  // The published window_first_seq is the anchor's under 1 and 2 when the
  // run is published. A long take clamped to the window is named by its
  // whole. 2 (with serve's history of 8 s; 0 and no history before): replays,
  // seeds 1-5, end-of-clip 0.800 / 0.825 / 0.787 / 0.787 / 0.725 -> 0.812 /
  // 0.838 / 0.800 / 0.787 / 0.750, single clips 2-3 clips higher on every
  // seed, search time per MatchSet p50 +25-40 % (one more search while the
  // anchor is older than the window); 0 (growth) and 1 lost
  // (docs/design.md "Long takes: the anchored run"). Without a history
  // longer than the window (the analyser's default) it changes nothing.
  int anchored_run = 2;

  // The published hits' order: with label_vote k >= 2, the label named
  // most often among the first k hits (ties: the one ranked first) leads:
  // its best hit moves to the front, the others keep their order. 0 or 1:
  // the search's order (the top hit names the answer). Measured and lost
  // (docs/design.md); `eval --protocol performance --perform-inprocess`
  // has it as --label-vote, serve does not.
  int label_vote = 0;

  bool IsValid(std::string* error) const;
};

// What a session's MatchSets remember (kAnchored); a new session starts
// with the default.
struct LiveMatchState {
  int anchor = 0;                 // feature frame where its motion began
  double anchor_best = HUGE_VAL;  // lowest relative score since then
  std::string proposed;    // the label a suffix proposed (switch_confirm)
  int proposed_start = 0;  // where it started the first time
  int proposals = 0;       // consecutive MatchSets that proposed it
  int clip_skip = 0;       // MatchSets whose clip search is skipped
};

// kAnchored diagnostics (LiveMatcher::set_trace): one row per suffix
// searched in the switch test.
struct SwitchTrial {
  int anchor = 0, start = 0;       // feature frames: the anchored window's, the
                                   // suffix's
  bool risen = false;              // the anchored window's score had risen
  bool exclusive = false;          // the current label absent from the suffix's
  bool passed = false;             // the suffix passed the whole test
  std::string label, current;      // the suffix's top label, the anchored's
  double score = 0, anchored = 0;  // relative scores
  double distance = 0, anchored_distance = 0;
  double spread = 0, anchored_spread = 0;
  double confidence = 0, anchored_confidence = 0;
  int frames = 0, anchored_frames = 0;
};

// What the last Match() did (LiveMatcher::last()), for diagnostics (the
// replay's clip log, tools/eval/performance.cc): which route published the
// window and what the clip answer did. Filled on every Match(), no
// allocation.
struct LastMatch {
  enum Route : int { kWindow = 0, kSuffix = 1, kRun = 2 };
  enum Clip : int {
    kClipOff = 0,      // clip_ratio 0, or the window not at its anchor
    kClipBackoff = 1,  // skipped: the previous clip search lost by far
    kClipCovered = 2,  // gate: the window search's top covers its take
    kClipShort = 3,    // gate: the window is under clip_min_seconds
    kClipLost = 4,     // searched, its top scored above clip_ratio x
    kClipWon = 5,      // searched and published
  };
  int route = kWindow;
  int clip = kClipOff;
  // The window search's top hit (motion -1: none), its score and the share
  // of its take it covers; the clip search's top hit and score (when it
  // ran).
  int window_motion = -1, clip_motion = -1;
  double window_score = 0, window_cover = 0, clip_score = 0;
  int clip_frames = 0;  // the window the clip answer was asked of
  // The clip search's top hit's confidence (at clip_warp_penalty); when
  // the clip answer won, the published top hit's score and confidence
  // (rescored at the search's penalty with clip_rescore) and the
  // published hits the rescore did not find, and those it dropped for
  // scoring below the choice's top (LiveWindowOptions::clip_rescore).
  double clip_confidence = 0;
  double published_score = 0, published_confidence = 0;
  int rescore_missing = 0, rescore_dropped = 0;
};

// Not copyable or movable: it owns a session's search scratch. Nothing it holds
// forbids a copy, so it deletes one (docs/design.md, Copying).
class LiveMatcher {
 public:
  // min_window_frames: the shortest window, feature frames (>= 1).
  LiveMatcher(const LiveWindowOptions& options, int min_window_frames);
  LiveMatcher(const LiveMatcher&) = delete;
  LiveMatcher& operator=(const LiveMatcher&) = delete;

  struct Matched {
    int start = 0;          // absolute feature frame of the window published
    uint64_t searches = 0;  // windows searched
    float spread = 0;       // QuerySpread of the window published (0: frozen)
  };
  // REQUIRES: *window is a.BuildWindow()'s window (built on this frame).
  // Sizes the searches' scratch for `db` (Database::PrepareScratch), so
  // that the first Match on it does not pay for it.
  void Prepare(const Database& db) { db.PrepareScratch(&scratch_); }
  // Searches with `search` (its min_confidence applies to the published
  // window's hits only, after the choice); leaves the published window in
  // *window and its hits, best first, in *hits. *state is the session's
  // (kAnchored; read and updated).
  Matched Match(const LiveAnalyzer& a, const Database& db,
                const SearchOptions& search, LiveMatchState* state,
                AnalyzedMotion* window, std::vector<Hit>* hits);

  // Diagnostics: every suffix the anchored mode searches is appended to
  // *trace (nullptr: none), and with `all` the suffixes are searched even
  // while the anchored window's score has not risen (the answers are
  // unchanged: such a suffix is never taken).
  void set_trace(std::vector<SwitchTrial>* trace, bool all) {
    trace_ = trace;
    trace_all_ = all;
  }

  // What the last Match() did.
  const LastMatch& last() const { return last_; }

  // The top hit's relative score: its Hit::score / (QuerySpread of the
  // window + the calibration's spread floor); +inf without a hit.
  double RelativeScore(const Database& db, const AnalyzedMotion& window,
                       const std::vector<Hit>& hits);

 private:
  void MatchAnchored(const LiveAnalyzer& a, const Database& db,
                     LiveMatchState* state, AnalyzedMotion* window,
                     std::vector<Hit>* hits, Matched* m);
  // kAnchored: builds the anchored window into *window (or leaves the
  // fixed one) and returns its start; *at_anchor: whether it starts at
  // the anchor (not clamped, not too short yet); *run_held: anchored_run > 0,
  // the anchor is older than the window and held (the clip answer reads the
  // run).
  int AnchoredWindow(const LiveAnalyzer& a, const LiveMatchState& state,
                     AnalyzedMotion* window, bool* at_anchor, bool* run_held);
  // anchored_run > 0: the answer of the anchored run [anchor, now) against
  // the clamped window's hits *hits; true when it is published (into
  // *window, *hits; m->start).
  bool RunAnswer(const LiveAnalyzer& a, const Database& db,
                 LiveMatchState* state, AnalyzedMotion* window,
                 std::vector<Hit>* hits, Matched* m);
  // kAnchored: the clip answer (clip_ratio and its gates) of the anchored
  // window whose window-search hits are *hits; true when it replaced them.
  bool ClipAnswer(const LiveAnalyzer& a, const Database& db,
                  LiveMatchState* state, const AnalyzedMotion& window,
                  std::vector<Hit>* hits, Matched* m);
  // kAnchored: the best suffix starting after `from` that passes the
  // switch test against the anchored window (its hits, its relative score
  // `anchored` and its top hit's score `anchored_distance`, both as
  // chosen), into best_window_ / best_hits_; returns its start, or -1.
  int BestSuffix(const LiveAnalyzer& a, const Database& db, int from,
                 const std::vector<Hit>& hits, double anchored,
                 double anchored_distance, double* best, Matched* m);
  // clip_rescore: clip_hits_ (the clip search's, at clip_warp_penalty)
  // replaced by the same takes' hits of that search at the search's own
  // penalty.
  void RescoreClipHits(const Database& db, const AnalyzedMotion& window,
                       Matched* m);
  void MatchSuffixes(const LiveAnalyzer& a, const Database& db,
                     AnalyzedMotion* window, std::vector<Hit>* hits,
                     Matched* m);
  // starts_ = `longest`, then up to max_suffixes - 1 later boundaries.
  void ChooseStarts(const LiveAnalyzer& a, int longest);
  // One search of `w` keeping top_k hits, laid against the database
  // motions as `mode` says; `candidates` (may be null) kept or reused as
  // Database::Search says.
  void Search(const Database& db, const AnalyzedMotion& w, int top_k,
              MatchMode mode, std::vector<Hit>* hits, Matched* m,
              SearchCandidates* candidates = nullptr);
  // The clip search (MatchMode::kAuto, whole takes) of `w` at
  // `warp_penalty`, with clip_sketch_candidates in place of the search's
  // sketch share and clip_sketch_reads as its sketch_read_max; search_ is
  // left as it was. `kept` as Search's `candidates`.
  void ClipSearch(const Database& db, const AnalyzedMotion& w, int top_k,
                  float warp_penalty, std::vector<Hit>* hits, Matched* m,
                  SearchCandidates* kept);
  // label_vote: the voted label's best hit to the front.
  void VoteLabel(const Database& db, std::vector<Hit>* hits);

  const LiveWindowOptions options_;
  const int min_window_frames_;
  SearchOptions search_;  // the caller's, less min_confidence
  int top_k_ = 0;         // the caller's top_k
  MatchMode match_mode_ = MatchMode::kWindow;  // the caller's
  std::vector<Hit> clip_hits_, run_hits_, rescore_hits_;
  double clip_choice_score_ = 0;  // a won clip search's top score
  SearchScratch scratch_;
  // The clip answer's candidates, for its rescore (the same window): valid
  // only between the two searches.
  SearchCandidates clip_candidates_;
  SearchStats stats_;
  std::vector<int> boundaries_, starts_;
  AnalyzedMotion suffix_, best_window_, run_window_;
  std::vector<Hit> suffix_hits_, best_hits_;
  std::vector<double> spread_sums_;
  std::vector<int> votes_;
  std::vector<SwitchTrial>* trace_ = nullptr;
  bool trace_all_ = false;
  LastMatch last_;
  bool risen_ = true;  // of the current MatchSet
  int anchored_frames_ = 0;
  // QuerySpread of RelativeScore's last window, the anchored window's and
  // the suffix's being tested.
  double last_spread_ = 0, anchored_spread_ = 0, suffix_spread_ = 0;
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_LIVE_MATCHER_H_
