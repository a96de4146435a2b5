// core/recognizer.h: recognition events from a session's stream of answers.
//
// A live session publishes a ranking several times a second; a client that
// wants "what is the performer doing" needs a stable answer instead. The
// Recognizer turns each MatchSet's top hit into events:
//   - a vote is the top hit's label when its confidence is at least
//     min_confidence, its first agree_hits hits all name that label (or
//     all of them, or all the index's motions of the label, if fewer: the
//     Agreement the caller passes) and the window moves (its QuerySpread,
//     core/confidence.h, at least min_spread) but not wildly (at most
//     max_spread); else no vote: "nothing close" names nothing, an answer
//     whose runner-up names another label is not sure of either (its top is
//     right about half as often), a performer standing still (whose frozen
//     pose lies at distance ~0 from the still start of many clips) is not
//     performing any of them, and a window whose spread is far above any
//     one motion's (one that has grown across a change of motion) names
//     the right label 14 % of the time;
//   - a label STARTS when it has been the vote of `confirm` consecutive
//     answers; the event's first_seq is where the recognised motion began:
//     the window start of the first of them, unless that window reaches
//     back over the whole run of the previously voted label, or starts
//     where the previous answer's window did (an anchored window whose
//     answer flipped; it holds the previous motion too): then where that
//     label was last named;
//     last_seq is the seq of the answer that confirmed it. If
//     another label was current it ENDS first;
//   - the current label ENDS after `release` consecutive answers that do not
//     vote for it (a different label, or no vote), with last_seq the seq of
//     the last answer that named it; Finish() ends it at the end of the
//     stream.
// So a label needs `confirm` answers (spanning confirm_seconds, where the
// rate is known) to start and `release` answers to end: the hysteresis.
// Defaults and their measurement: docs/design.md "Recognition events".
//
// Thread safety: not thread-safe; one Recognizer per session.

#ifndef KINEMATCH_CORE_RECOGNIZER_H_
#define KINEMATCH_CORE_RECOGNIZER_H_

#include <algorithm>
#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace kinematch {

class Database;

struct RecognizerOptions {
  // Top-hit confidence a vote needs, in [0, 1] (hits of an index without a
  // calibration have confidence -1 and never vote unless this is 0). 0.2
  // with agree_hits 2 (0.5 with 1 before): docs/design.md
  // "Recognition events".
  float min_confidence = 0.2f;
  // How many hits from the top must name the top hit's label for a vote
  // (capped by the hits there are and the index's motions of that label,
  // Agreement), >= 1 (1: the top alone). 2: in the performance replays a
  // top whose runner-up names another label is right 35 % of the time
  // against 68 % otherwise.
  int agree_hits = 2;
  // The window's spread a vote needs (squared feature units per frame; 0
  // for a frozen pose, >= 0.0136 for the 0.5 s windows of the real clips
  // in tests/stream/live_matcher_test.cc, ~0.1 for whole clips).
  float min_spread = 0.002f;
  // The largest spread a vote may have, >= min_spread (1e30 or more: no
  // limit). 1.0, ten times a whole clip's: in the performance replays the
  // MatchSets above it name the clip performed 14 % of the time (0.3-1:
  // 39 %, below 0.3: 71 %); events precision +0.04, recall -0.02
  // (docs/design.md "Recognition events").
  float max_spread = 1.0f;
  int confirm = 2;  // consecutive votes that start a label, >= 1
  int release = 2;  // consecutive answers without its vote that end it, >= 1
  // The votes that start a label must also span at least confirm_seconds
  // of the stream (seq difference / source_fps): two answers a frame or
  // two apart (an interval close beside a periodic slot) see nearly the
  // same window. Applied only when source_fps (the session's frame rate,
  // seq units per second) is known, > 0; 0 = unknown. 0.2 s: events
  // precision +0.03-0.06 at recall -0.00-0.04 over six replays
  // (docs/design.md "Recognition events"). >= 0.
  double confirm_seconds = 0.2;
  double source_fps = 0;

  bool IsValid(std::string* error) const;
};

struct Recognition {
  bool started = true;  // false: ended
  std::string label;
  std::string motion;     // the database motion of its latest answer
  float confidence = -1;  // the highest top-hit confidence of its run
  uint64_t first_seq = 0;
  uint64_t last_seq = 0;
};

class Recognizer {
 public:
  // REQUIRES: options.IsValid().
  explicit Recognizer(const RecognizerOptions& options = RecognizerOptions());

  // How far an answer's hits agree with its top: `leading` hits from the
  // top name its label, one after another, of the `could` that could (the
  // hits there are, or the index's motions of that label if fewer).
  struct Agreement {
    int leading = 1;
    int could = 1;
  };
  // The Agreement of `hits` (best first), label(hit) naming each, with
  // `possible` motions of the top's label in the index (LabelCounts(); <=
  // 0: unknown). {1, 1} when there are none.
  template <typename Hits, typename LabelOf>
  static Agreement AgreementOf(const Hits& hits, LabelOf label,
                               int possible = 0) {
    Agreement a;
    if (hits.empty()) return a;
    const auto& top = label(hits[0]);
    size_t leading = 1;
    while (leading < hits.size() && label(hits[leading]) == top) ++leading;
    size_t could = hits.size();
    if (possible > 0) could = std::min(could, static_cast<size_t>(possible));
    a.leading = static_cast<int>(leading);
    a.could = static_cast<int>(std::max<size_t>(1, could));
    return a;
  }

  // One answer: its top hit's label, motion and confidence (label empty
  // when the answer has no hit), how its other hits agree (AgreementOf),
  // its window's spread, the answer's newest seq and its window's first
  // seq. Appends the events it causes to *out (not cleared).
  void Observe(std::string_view label, std::string_view motion,
               float confidence, Agreement agreement, float spread,
               uint64_t seq, uint64_t window_first_seq,
               std::vector<Recognition>* out);
  // The same for an answer with one hit (agreement {1, 1}).
  void Observe(std::string_view label, std::string_view motion,
               float confidence, float spread, uint64_t seq,
               uint64_t window_first_seq, std::vector<Recognition>* out) {
    Observe(label, motion, confidence, Agreement(), spread, seq,
            window_first_seq, out);
  }
  // End of the stream: ends the current label, if any.
  void Finish(std::vector<Recognition>* out);

  // The current label ("" when none).
  const std::string& current() const { return current_.label; }

 private:
  void End(std::vector<Recognition>* out);

  RecognizerOptions options_;
  Recognition current_;  // label "" when none
  int misses_ = 0;       // consecutive answers without the current's vote
  Recognition candidate_;
  int votes_ = 0;                // consecutive votes for candidate_.label
  uint64_t first_vote_seq_ = 0;  // the seq of the first of them
  // Where a run of votes for `label` whose first window starts at
  // window_first_seq began (see the file comment).
  uint64_t RunStart(std::string_view label, uint64_t window_first_seq) const;
  std::string last_vote_label_;  // the latest answer that voted, its seq
  uint64_t last_vote_seq_ = 0;
  uint64_t last_run_first_ = 0;     // and where its run of votes began
  uint64_t last_window_first_ = 0;  // the previous answer's window start
  bool answered_ = false;           // whether there was one
};

// How many motions of `db` have each label (unlabelled ones are not
// counted): Recognizer::AgreementOf's `possible`.
std::unordered_map<std::string, int> LabelCounts(const Database& db);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_RECOGNIZER_H_
