// tools/eval/performance.h: the performance protocol (`kinematch eval
// --protocol performance`): continuous performances streamed through real
// `kinematch serve` processes, every MatchSet judged by the clip being
// performed at its seq (issue 21; docs/design.md "Live windows that start
// where the motion starts").
//
// Performances: one per performer, of the query clips of the offline
// protocols (tools/eval/eval.h):
//   hdm05    per HDM05 train actor (bd, bk, dg), that actor's clips, against
//            an index of the other actors' clips (hdm05-xsubject's folds);
//   bandai2  per Bandai-2 style, its first take of each content, against an
//            index of every other style's dataset-2 files (bandai2-content
//            with exclude_same_style).
// The clips of a performance come in a shuffled order (mt19937 of the
// seed, per performer), at most `clips` of them. Each clip is resampled to
// `hz` (linear; the Bandai takes are 30 Hz), moved on the floor so that its
// root starts where the performance's root is when it joins (horizontal
// translation only, no heading change), and joined by a `blend_seconds`
// overlap that fades linearly from the previous clip to it. The truth: a
// clip runs from the middle of its leading blend to the middle of the next.
//
// Streaming: one `kinematch serve` child per index (ephemeral loopback
// ports, `serve_args` appended), all sessions' frame k sent together every
// 1/hz s (lock step) from this process, MatchSets and recognition events
// received over ZeroMQ. With `single`, every clip is also played alone as a
// fresh session (raw, at hz), one after another, beside the performance.
//
// Figures, per source and overall (a MatchSet "names" a clip when its top
// match's label is the clip's label, as the offline protocols score):
//   end-of-clip    share of clips whose last MatchSet (seq inside the clip)
//                  names it;
//   second-half    share of MatchSets in the second half of each clip, at
//                  least 0.5 s into it, that name it;
//   onset          seconds from the clip's start to its first MatchSet that
//                  names it (median and 90th percentile; a clip never named
//                  counts as never, past every finite onset);
//   events         recall: share of clips with a Started event of their
//                  label whose first_seq lies between 0.5 s before the
//                  clip's start and its end; precision: share of Started
//                  events whose label is that of the clip performed 0.5 s
//                  after their first_seq.
//
// Thread safety: RunPerformance runs its own threads and processes; the
// scoring functions are pure.

#ifndef KINEMATCH_TOOLS_EVAL_PERFORMANCE_H_
#define KINEMATCH_TOOLS_EVAL_PERFORMANCE_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/database.h"
#include "core/motion.h"
#include "core/status.h"
#include "tools/cli/flags.h"

namespace kinematch::tools {

struct PerformanceConfig {
  std::string root;       // data folder holding labels.csv (unpacked)
  std::string serve_exe;  // the kinematch binary
  // Extra `serve` flags, one run per entry (e.g. {"--window-mode", "fixed"}).
  std::vector<std::vector<std::string>> runs = {{}};
  std::vector<std::string> run_names = {"default"};
  std::string sources = "hdm05,bandai2";
  uint64_t seed = 1;
  int clips = 8;       // per performance (0: every query clip)
  int performers = 0;  // per source (0: all)
  double blend_seconds = 0.25;
  double hz = 120;
  bool single = true;  // also play each clip alone
  // Replay each session in this process instead of streaming it through
  // serve: its frames fed to a LiveAnalyzer one by one, MatchSets on the
  // service's schedule on the stream's frame clock (interval closes and
  // periodic slots), a LiveMatcher and a Recognizer per session. The
  // runs' flags are serve's window, search and event flags. Deterministic
  // (no wall clock, no coalescing), faster than real time; search
  // quantiles are those of this process.
  bool inprocess = false;
  // With inprocess: append one line per performed clip (its last MatchSet:
  // label, right, window start and length; the nearest boundary, the first
  // window inside it, the onset) to this file ("" = none).
  std::string clip_log;
  // With inprocess: append one line per suffix the switch test searched
  // (searching them even while the anchored score has not risen; the
  // answers are unchanged), with the truth ("" = none).
  std::string switch_log;
  // With inprocess: append one line per recognition event started, with
  // the truth and its category (right, late, early, other; docs/design.md)
  // ("" = none).
  std::string event_log;
  // In-process: one line per MatchSet of the performances (its hits,
  // spread, window and the clip performed), the recogniser's input.
  std::string match_log;
  int threads = 1;  // analysis and index building
  // Where the fold indexes are written; an index already there (same file
  // name) is reused. Delete it when the analysis options change (the name
  // carries options.normalize.turn_rate_cap when it is on: "-cap8").
  std::string index_dir = "/tmp/kinematch-perform";
  DatabaseOptions options;
};

// A clip's place in a performance: frames [begin, end) at the stream rate.
struct ClipSpan {
  std::string name, label;
  int begin = 0, end = 0;
};

// One performance ready to stream: full-rig frames at `hz`.
struct PerformanceStream {
  Motion motion;
  std::vector<ClipSpan> spans;
};

// Joins clips as the file comment says (resample, floor translation,
// blend). InvalidArgument when the clips' rigs differ or a clip is shorter
// than two blends.
Status BuildPerformance(const std::vector<Motion>& clips,
                        const std::vector<std::string>& names,
                        const std::vector<std::string>& labels, double hz,
                        double blend_seconds, PerformanceStream* out);

// What the client received of one MatchSet / event (seq = stream frame + 1).
struct ReceivedMatch {
  uint64_t seq = 0;
  uint64_t window_first_seq = 0;
  uint32_t window_frames = 0;
  std::string label;  // the top match's ("" for none)
  float confidence = -1;
  // In-process replays only (PerformanceConfig::match_log): the window's
  // spread, its hits' labels and confidences, best first, and the
  // matcher's route and clip outcome (LastMatch).
  float spread = 0;
  std::vector<std::pair<std::string, float>> hits;
  int route = 0, clip = 0;
};
struct ReceivedEvent {
  bool started = true;
  std::string label;
  uint64_t first_seq = 0, last_seq = 0;
};

struct PerformanceScore {
  int clips = 0;
  int end_right = 0;
  int second_half = 0, second_half_right = 0;  // MatchSets
  std::vector<double> onsets;                  // seconds; +inf for never
  int events = 0, events_right = 0;            // Started events
  int clips_found = 0;
  // Per clip found, in clip order: seconds from its start to the last_seq
  // (for a Started event, the MatchSet that sent it) of the first event in
  // arrival order that found it: how late a client hears of it.
  std::vector<double> event_delays;
  int matchsets = 0;
  double window_seconds_sum = 0;  // of the MatchSets (mean window length)

  void Merge(const PerformanceScore& o);
  double end_of_clip() const;
  double second_half_accuracy() const;
  double onset_percentile(double p) const;  // +inf when beyond the finite
  double precision() const;
  double recall() const;
};

// Judges one session's MatchSets and events (each in arrival order)
// against its clips, frames at hz.
PerformanceScore ScorePerformance(const std::vector<ClipSpan>& spans,
                                  const std::vector<ReceivedMatch>& matches,
                                  const std::vector<ReceivedEvent>& events,
                                  double hz, bool score_events = true);

// A started event as ScorePerformance judges it, for the event log: "right"
// when its label is that of the clip performed 0.5 s after its start (frame
// first_seq - 1 + 0.5 hz), else "late" (the label of the clip before that
// one), "early" (the clip after it) or "other". *clip: that clip's index.
const char* EventCategory(const std::vector<ClipSpan>& spans,
                          const ReceivedEvent& event, double hz, int* clip);

// Runs the protocol (every run in config.runs) and prints its tables to
// stdout. NotFound when the data is absent, IoError when serve fails.
Status RunPerformance(const PerformanceConfig& config);

// The protocol's flags on `kinematch eval` (--perform-*), registered beside
// eval's own; ToConfig fills the rest of *config (root, threads, analysis
// options come from eval's flags). --perform-runs "NAME=FLAGS;NAME=FLAGS"
// gives each run's extra serve flags (default: "default=" and
// "fixed=--window-mode fixed", the baseline).
class PerformanceFlags {
 public:
  void Register(Flags* flags);
  // An error message for Flags::UsageError, or "".
  std::string ToConfig(PerformanceConfig* config) const;

 private:
  int seed_ = 1, clips_ = 8, performers_ = 0;
  double blend_ = 0.25, hz_ = 120;
  bool no_single_ = false, inprocess_ = false;
  std::string sources_ = "hdm05,bandai2";
  std::string runs_ = "default=;fixed=--window-mode fixed";
  std::string index_dir_ = "/tmp/kinematch-perform";
  std::string clip_log_, switch_log_, event_log_, match_log_;
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_EVAL_PERFORMANCE_H_
