// tests/stream/live_matcher_test.cc: live windows that start where the
// motion starts (stream/live_matcher.h) and the recognition events built on
// them, on real HDM05 clips of actor bd against an index of actors bk and dg
// (the hdm05-xsubject hold-out). The performance is built here, independently
// of tools/eval/performance.cc: the second clip moved on the floor to start
// where the first is at the join, a 0.25 s linear blend, the true boundary
// the blend's middle. Frames are fed one by one and a MatchSet is made every
// 30 frames (4 Hz at 120 Hz), so every run sees the same windows.
#include "stream/live_matcher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/wire/wire_codec.h"
#include "core/confidence.h"
#include "core/live_analyzer.h"
#include "core/recognizer.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"
#include "stream/service.h"
#include "tests/stream/stream_test_util.h"

namespace kinematch {
namespace {

constexpr char kDir[] = "hdm05/train/";
constexpr int kHz = 120;
constexpr int kBlend = 30;      // 0.25 s
constexpr int kEvery = 30;      // a MatchSet every 30 frames
constexpr int kMinWindow = 15;  // 0.5 s of 30 Hz feature frames

// "6/HDM_bk_kickLFront1Reps_013_120.amc" -> "kickLFront1Reps".
std::string ClassOf(const std::string& name) {
  const size_t a = name.find("HDM_") + 7;
  return name.substr(a, name.find('_', a) - a);
}

const std::vector<std::string>& LibraryFiles() {
  static const std::vector<std::string> files = {
      "6/HDM_bk_kickLFront1Reps_007_120.amc",
      "6/HDM_bk_kickLFront1Reps_008_120.amc",
      "6/HDM_dg_kickLFront1Reps_013_120.amc",
      "6/HDM_dg_kickLFront1Reps_014_120.amc",
      "10/HDM_bk_squat1Reps_013_120.amc",
      "10/HDM_bk_squat1Reps_014_120.amc",
      "10/HDM_dg_squat1Reps_025_120.amc",
      "10/HDM_dg_squat1Reps_026_120.amc",
      "3/HDM_bk_grabHighR_005_120.amc",
      "3/HDM_dg_grabHighR_011_120.amc",
      "4/HDM_bk_hopBothLegs1hops_013_120.amc",
      "4/HDM_dg_hopBothLegs1hops_022_120.amc",
      "11/HDM_bk_throwBasketball_004_120.amc",
      "11/HDM_dg_throwBasketball_007_120.amc",
      "2/HDM_bk_elbowToKnee1RepsLelbowStart_007_120.amc",
      "2/HDM_dg_elbowToKnee1RepsLelbowStart_013_120.amc",
      "1/HDM_bk_depositFloorR_007_120.amc",
      "1/HDM_bk_depositFloorR_008_120.amc",
      "1/HDM_dg_depositFloorR_013_120.amc",
      "1/HDM_dg_depositFloorR_014_120.amc",
  };
  return files;
}

// The library, labelled by class, indexed and calibrated as `build` does.
const Database& Library() {
  static const Database* db = [] {
    auto* d = new Database(DatabaseOptions());
    for (const std::string& name : LibraryFiles()) {
      const Motion m = testing::LoadDataMotion(kDir + name);
      StatusOr<std::vector<int>> map = MapToBody(m.skeleton);
      EXPECT_TRUE(map.ok()) << name;
      if (!map.ok()) continue;
      MotionInfo info;
      info.name = name;
      info.label = ClassOf(name);
      info.source_fps = m.fps;
      info.source_frames = m.num_frames;
      d->Add(info, AnalyzeMotion(ExtractBody(m, *map), d->options()));
    }
    EXPECT_TRUE(d->BuildIndex().ok());
    StatusOr<ConfidenceCalibration> cal =
        CalibrateConfidence(*d, CalibrationOptions());
    EXPECT_TRUE(cal.ok()) << cal.status().ToString();
    if (cal.ok()) {
      d->SetCalibration(
          std::make_shared<const ConfidenceCalibration>(std::move(*cal)));
    }
    return d;
  }();
  return *db;
}

BodyMotion Body(const std::string& name) {
  const Motion m = testing::LoadDataMotion(kDir + name);
  StatusOr<std::vector<int>> map = MapToBody(m.skeleton);
  EXPECT_TRUE(map.ok()) << name;
  return map.ok() ? ExtractBody(m, *map) : BodyMotion();
}

// a then b: b moved on the floor (x, z) so its pelvis starts where a's is at
// the join, a kBlend-frame linear fade. *boundary = the blend's middle.
BodyMotion Join(const BodyMotion& a, const BodyMotion& b, int* boundary) {
  BodyMotion out = a;
  const int n = kBodyJointCount * 3;
  const int join = a.num_frames - kBlend;
  const float dx = a.positions[static_cast<size_t>(join) * n] - b.positions[0];
  const float dz =
      a.positions[static_cast<size_t>(join) * n + 2] - b.positions[2];
  std::vector<float> moved = b.positions;
  for (size_t i = 0; i < moved.size(); i += 3) {
    moved[i] += dx;
    moved[i + 2] += dz;
  }
  for (int k = 0; k < kBlend; ++k) {
    const float w = static_cast<float>(k + 1) / (kBlend + 1);
    for (int i = 0; i < n; ++i) {
      float& p = out.positions[static_cast<size_t>(join + k) * n + i];
      p += w * (moved[static_cast<size_t>(k) * n + i] - p);
    }
  }
  out.positions.insert(out.positions.end(),
                       moved.begin() + static_cast<long>(kBlend) * n,
                       moved.end());
  out.num_frames = a.num_frames + b.num_frames - kBlend;
  *boundary = join + kBlend / 2;
  return out;
}

struct Answer {
  int frame = 0;        // newest source frame
  int first_frame = 0;  // the window's first source frame
  std::string label;    // top hit's ("" for none)
  float confidence = -1;
};

// Plays `body` frame by frame; a MatchSet every kEvery frames; recognition
// events (seq = source frame + 1) into *events when not null.
std::vector<Answer> Play(const BodyMotion& body, const LiveWindowOptions& wo,
                         std::vector<Recognition>* events = nullptr) {
  const Database& db = Library();
  LiveAnalyzerOptions ao;
  ao.analysis = db.options();
  LiveAnalyzer live(ao, body.fps);
  LiveMatcher matcher(wo, kMinWindow);
  Recognizer recognizer;
  AnalyzedMotion window;
  std::vector<Hit> hits;
  std::vector<Answer> answers;
  LiveMatchState state;
  const SearchOptions search = SearchOptions::Live();
  for (int f = 0; f < body.num_frames; ++f) {
    live.AddFrame(body.positions.data() +
                  static_cast<size_t>(f) * kBodyJointCount * 3);
    if ((f + 1) % kEvery != 0 || !live.BuildWindow(&window, kMinWindow)) {
      continue;
    }
    const LiveMatcher::Matched m =
        matcher.Match(live, db, search, &state, &window, &hits);
    Answer a;
    a.frame = f;
    a.first_frame = static_cast<int>(live.SourceFrame(m.start));
    if (!hits.empty()) {
      a.label = db.info(hits[0].motion).label;
      a.confidence = hits[0].confidence;
    }
    // The window published is the one searched: it starts at m.start.
    EXPECT_EQ(window.seq.num_frames, live.feature_frames() - m.start);
    if (events != nullptr) {
      recognizer.Observe(a.label, "", a.confidence, m.spread, f + 1,
                         a.first_frame + 1, events);
    }
    answers.push_back(a);
  }
  if (events != nullptr) recognizer.Finish(events);
  return answers;
}

// The default window options for this 20-motion library: a suffix's 16
// candidates hold nearly every motion of it, so the switch test looks at
// the first 3 hits (LiveWindowOptions::switch_exclusive's note).
LiveWindowOptions SmallLibraryWindow() {
  LiveWindowOptions o;
  o.switch_exclusive = 3;
  return o;
}

const char kKick[] = "6/HDM_bd_kickLFront1Reps_001_120.amc";
const char kSquat[] = "10/HDM_bd_squat1Reps_001_120.amc";
const char kDeposit[] = "1/HDM_bd_depositFloorR_001_120.amc";  // 2.5 s
// Five takes of five classes, 1.5-4 s: the clip answer's gate tests play
// each through a live matcher.
const char* const kClipAnswerTakes[] = {
    kKick, kSquat, kDeposit, "3/HDM_bd_grabHighR_001_120.amc",
    "11/HDM_bd_throwBasketball_001_120.amc"};

TEST(LiveMatcher, WindowModeNamesParseBackExactly) {
  const EnumAlias<WindowMode> expected[] = {
      {WindowMode::kFixed, "fixed"},
      {WindowMode::kSuffixes, "suffixes"},
      {WindowMode::kAnchored, "anchored"}};
  for (const EnumAlias<WindowMode>& row : expected) {
    EXPECT_STREQ(EnumName(row.value), row.name);
    WindowMode parsed = WindowMode::kSuffixes;
    ASSERT_TRUE(ParseEnum(row.name, &parsed)) << row.name;
    EXPECT_EQ(parsed, row.value) << row.name;
  }
  WindowMode parsed = WindowMode::kSuffixes;
  EXPECT_FALSE(ParseEnum("Fixed", &parsed));
  EXPECT_EQ(parsed, WindowMode::kSuffixes);
  EXPECT_STREQ(EnumName(static_cast<WindowMode>(3)), "anchored");
}

TEST(LiveMatcher, WindowStartsAtTheSecondClipOnceItIsOneSecondIn) {
  int boundary = 0;
  const BodyMotion joined = Join(Body(kKick), Body(kDeposit), &boundary);
  ASSERT_GT(joined.num_frames, boundary + 2 * kHz);
  int checked = 0;
  for (const Answer& a : Play(joined, SmallLibraryWindow())) {
    if (a.frame < boundary + kHz) continue;
    ++checked;
    EXPECT_NEAR(a.first_frame, boundary, kHz / 4) << "frame " << a.frame;
    EXPECT_EQ(a.label, "depositFloorR") << "frame " << a.frame;
  }
  EXPECT_GE(checked, 3);
  // The fixed window (the baseline) still starts in the kick there.
  LiveWindowOptions fixed;
  fixed.mode = WindowMode::kFixed;
  bool before = false;
  for (const Answer& a : Play(joined, fixed)) {
    if (a.frame >= boundary + kHz && a.first_frame < boundary - kHz / 4) {
      before = true;
    }
  }
  EXPECT_TRUE(before);
}

TEST(LiveMatcher, SingleClipEndsOnTheTopHitOfAWindowCoveringIt) {
  for (const char* name : {kKick, kSquat, kDeposit}) {
    const BodyMotion body = Body(name);
    // The oracle: the whole clip analysed as one motion and searched.
    const AnalyzedMotion whole = AnalyzeMotion(body, Library().options());
    std::vector<Hit> exact;
    SearchScratch scratch;
    SearchStats stats;
    Library().Search(ViewOf(whole), SearchOptions::Live(), &scratch, &stats,
                     &exact);
    ASSERT_FALSE(exact.empty());
    const std::vector<Answer> answers = Play(body, SmallLibraryWindow());
    ASSERT_FALSE(answers.empty());
    EXPECT_EQ(answers.back().first_frame, 0) << name;
    EXPECT_EQ(answers.back().label, Library().info(exact[0].motion).label)
        << name;
  }
}

TEST(LiveMatcher, EventsBracketEachClip) {
  int boundary = 0;
  const BodyMotion joined = Join(Body(kKick), Body(kDeposit), &boundary);
  std::vector<Recognition> events;
  Play(joined, SmallLibraryWindow(), &events);
  // Documented tolerance (docs/wire.md "Recognition"): a Started event's
  // first_seq within 0.5 s of its clip's start, an Ended event's last_seq
  // within 1 s after its clip's end (the release answers).
  const int end = joined.num_frames;
  ASSERT_EQ(events.size(), 4u);
  EXPECT_TRUE(events[0].started);
  EXPECT_EQ(events[0].label, "kickLFront1Reps");
  EXPECT_LE(events[0].first_seq, static_cast<uint64_t>(kHz / 2 + 1));
  EXPECT_FALSE(events[1].started);
  EXPECT_EQ(events[1].label, "kickLFront1Reps");
  EXPECT_NEAR(static_cast<double>(events[1].last_seq), boundary, kHz);
  EXPECT_TRUE(events[2].started);
  EXPECT_EQ(events[2].label, "depositFloorR");
  EXPECT_NEAR(static_cast<double>(events[2].first_seq), boundary, kHz / 2);
  EXPECT_FALSE(events[3].started);
  EXPECT_EQ(events[3].label, "depositFloorR");
  EXPECT_LE(events[3].last_seq, static_cast<uint64_t>(end));
  EXPECT_GE(events[3].last_seq, static_cast<uint64_t>(end - kHz));
}

TEST(LiveMatcher, StandingStillStartsNoEvent) {
  const BodyMotion kick = Body(kKick);
  BodyMotion still;
  still.fps = kick.fps;
  still.num_frames = 5 * kHz;
  for (int f = 0; f < still.num_frames; ++f) {
    still.positions.insert(still.positions.end(), kick.positions.begin(),
                           kick.positions.begin() + kBodyJointCount * 3);
  }
  std::vector<Recognition> events;
  Play(still, SmallLibraryWindow(), &events);
  EXPECT_TRUE(events.empty());
}

// Plays `body` with `wo` and the live preset at `top_k`; calls check(window
// searched, hits published) at every MatchSet.
template <typename Check>
void PlayChecked(const BodyMotion& body, const LiveWindowOptions& wo, int top_k,
                 Check check, SearchOptions search = SearchOptions::Live()) {
  const Database& db = Library();
  LiveAnalyzerOptions ao;
  ao.analysis = db.options();
  LiveAnalyzer live(ao, body.fps);
  LiveMatcher matcher(wo, kMinWindow);
  LiveMatchState state;
  AnalyzedMotion window;
  std::vector<Hit> hits;
  search.top_k = top_k;
  for (int f = 0; f < body.num_frames; ++f) {
    live.AddFrame(body.positions.data() +
                  static_cast<size_t>(f) * kBodyJointCount * 3);
    if ((f + 1) % kEvery != 0 || !live.BuildWindow(&window, kMinWindow)) {
      continue;
    }
    matcher.Match(live, db, search, &state, &window, &hits);
    if constexpr (std::is_invocable_v<Check, const AnalyzedMotion&,
                                      const std::vector<Hit>&,
                                      const LastMatch&>) {
      check(window, hits, matcher.last());
    } else {
      check(window, hits);
    }
  }
}

// The anchored mode searches its windows switch_exclusive deep, but
// publishes the caller's top_k: the first top_k hits of the published
// window's own search (the oracle: Database::Search of that window at
// top_k).
TEST(LiveMatcher, AnchoredPublishesTheCallersTopKOfTheWindowSearched) {
  int boundary = 0;
  const BodyMotion joined = Join(Body(kKick), Body(kDeposit), &boundary);
  LiveWindowOptions wo;  // switch_exclusive 16
  ASSERT_GT(wo.switch_exclusive, 2);
  wo.clip_ratio = 0;  // the window search's hits (the clip answer: below)
  int checked = 0;
  PlayChecked(joined, wo, 2,
              [&](const AnalyzedMotion& w, const std::vector<Hit>& hits) {
                SearchOptions direct = SearchOptions::Live();
                direct.top_k = 2;
                SearchScratch scratch;
                SearchStats stats;
                std::vector<Hit> exact;
                Library().Search(ViewOf(w), direct, &scratch, &stats, &exact);
                ASSERT_EQ(hits.size(), exact.size());
                for (size_t i = 0; i < hits.size(); ++i) {
                  EXPECT_EQ(hits[i].motion, exact[i].motion);
                  EXPECT_EQ(hits[i].score, exact[i].score);
                }
                ++checked;
              });
  EXPECT_GT(checked, 5);
}

// clip_ratio: the anchored window's hits are those of its search against
// whole takes (MatchMode::kAuto) when that search's top hit scores at most
// clip_ratio x the window search's, else the window search's (the oracle:
// both Database::Search calls of the published window). One window per
// MatchSet (max_suffixes 1), so the anchor stays at the clip's start; the
// deposit (2.5 s) ends on a whole take, its first second on windows.
TEST(LiveMatcher, ClipAnswerPublishesTheWholeTakeMatchWhenItIsAsClose) {
  EXPECT_EQ(LiveWindowOptions().clip_warp_penalty, 0.01f);
  EXPECT_TRUE(LiveWindowOptions().clip_rescore);
  struct Case {
    float ratio, warp;
    bool rescore;
  };
  // warp 0: the clip search at the live preset's own penalty. rescore: the
  // published hits are the clip search's takes, in its order, each with the
  // hit the same search at the live preset's penalty gives it (16 deep).
  for (const Case c : {Case{1.0f, 0.0f, true}, Case{1.5f, 0.0f, true},
                       Case{1.0f, 0.01f, false}, Case{1.0f, 0.01f, true}}) {
    const float ratio = c.ratio;
    LiveWindowOptions wo;
    wo.max_suffixes = 1;
    wo.clip_ratio = ratio;
    wo.clip_warp_penalty = c.warp;
    wo.clip_rescore = c.rescore;
    wo.clip_cover = 2;  // ungated: a clip search every MatchSet (gates below)
    wo.clip_min_seconds = 0;
    wo.clip_backoff = 0;
    int as_clip = 0, as_window = 0, cheaper = 0;
    for (const char* name : {kKick, kSquat, kDeposit}) {
      PlayChecked(
          Body(name), wo, 3,
          [&](const AnalyzedMotion& w, const std::vector<Hit>& hits) {
            SearchOptions direct = SearchOptions::Live();
            direct.top_k = 3;
            SearchScratch scratch;
            std::vector<Hit> window, clip, deep;
            Library().Search(ViewOf(w), direct, &scratch, nullptr, &window);
            direct.match_mode = MatchMode::kAuto;  // whole takes
            if (c.warp > 0) {
              SearchOptions rescore = direct;
              rescore.top_k = 16;
              Library().Search(ViewOf(w), rescore, &scratch, nullptr, &deep);
              // A cheaper step: no whole take costs more than at the live
              // preset's 0.2 (the same candidates, a corridor DP whose
              // steps cost less, a smaller window charge).
              std::vector<Hit> at_live;
              Library().Search(ViewOf(w), direct, &scratch, nullptr, &at_live);
              direct.match.frame_warp_penalty = c.warp;
              Library().Search(ViewOf(w), direct, &scratch, nullptr, &clip);
              ASSERT_FALSE(at_live.empty());
              ASSERT_FALSE(clip.empty());
              EXPECT_LE(clip[0].score, at_live[0].score + 1e-6f) << name;
              if (clip[0].score < at_live[0].score) ++cheaper;
            } else {
              Library().Search(ViewOf(w), direct, &scratch, nullptr, &clip);
            }
            ASSERT_FALSE(window.empty());
            ASSERT_FALSE(clip.empty());
            const bool take = clip[0].score <= ratio * window[0].score;
            // rescore: the chosen top first, then the others that score
            // no lower than it at 0.2, best first.
            std::vector<Hit> rescored;
            if (take && c.warp > 0 && c.rescore) {
              for (const Hit& h : clip) {
                auto it = std::find_if(
                    deep.begin(), deep.end(),
                    [&](const Hit& d) { return d.motion == h.motion; });
                ASSERT_TRUE(it != deep.end()) << name;  // 16 deep finds them
                if (rescored.empty() || !HitBefore(*it, rescored[0])) {
                  rescored.push_back(*it);
                }
              }
              std::sort(rescored.begin() + 1, rescored.end(), HitBefore);
            }
            const std::vector<Hit>& want = !rescored.empty() ? rescored
                                           : take            ? clip
                                                             : window;
            (take ? as_clip : as_window)++;
            ASSERT_EQ(hits.size(), want.size());
            for (size_t i = 0; i < hits.size(); ++i) {
              EXPECT_EQ(hits[i].motion, want[i].motion) << name;
              EXPECT_EQ(hits[i].score, want[i].score) << name;
              EXPECT_EQ(hits[i].start_frame, want[i].start_frame) << name;
            }
          });
    }
    EXPECT_GT(as_clip, 0) << ratio << " " << c.warp;
    EXPECT_GT(as_window, 0) << ratio << " " << c.warp;
    if (c.warp > 0) {
      EXPECT_GT(cheaper, 0);
    }
  }
  // 0 turns it off: the window search's hits, and one search a MatchSet.
  LiveWindowOptions off;
  off.max_suffixes = 1;
  off.clip_ratio = 0;
  PlayChecked(Body(kDeposit), off, 3,
              [&](const AnalyzedMotion& w, const std::vector<Hit>& hits) {
                SearchOptions direct = SearchOptions::Live();
                direct.top_k = 3;
                std::vector<Hit> window;
                Library().Search(ViewOf(w), direct, nullptr, nullptr, &window);
                ASSERT_EQ(hits.size(), window.size());
                for (size_t i = 0; i < hits.size(); ++i) {
                  EXPECT_EQ(hits[i].motion, window[i].motion);
                }
              });
  std::string error;
  off.clip_ratio = -1;
  EXPECT_FALSE(off.IsValid(&error));
  EXPECT_NE(error.find("clip"), std::string::npos);
  off.clip_ratio = 1;
  off.clip_sketch_candidates = -1;
  error.clear();
  EXPECT_FALSE(off.IsValid(&error));
  EXPECT_NE(error.find("clip sketch candidates"), std::string::npos);
  off.clip_sketch_candidates = 32;
  off.clip_sketch_reads = -1;
  error.clear();
  EXPECT_FALSE(off.IsValid(&error));
  EXPECT_NE(error.find("clip sketch reads"), std::string::npos);
  off.clip_sketch_reads = 0;
  EXPECT_TRUE(off.IsValid(&error)) << error;
}

// clip_rescore against an oracle outside the top-k search: under
// exhaustive search (SearchMethod::kExhaustive, every take's own DTW), a
// won clip answer publishes the takes the clip search chose at
// clip_warp_penalty, in that order, each with the score
// Database::ExhaustiveHit gives that take at the live preset's penalty
// (0.2) and the calibration's confidence of that score, so its "nothing
// close" threshold reads the scores it was drawn at. The choice's own top
// (LastMatch::clip_score) scores lower than what is published. Ratio 2 so
// that whole takes win against exhaustive window matching.
TEST(LiveMatcher, ClipAnswerPublishesEachTakeScoredAtTheWindowsPenalty) {
  const Database& db = Library();
  const ConfidenceCalibration* cal = db.calibration();
  ASSERT_NE(cal, nullptr);
  SearchOptions search = SearchOptions::Live();
  search.method = SearchMethod::kExhaustive;
  ASSERT_EQ(search.match.frame_warp_penalty, 0.2f);
  LiveWindowOptions wo;
  wo.max_suffixes = 1;
  wo.clip_ratio = 2;
  wo.clip_cover = 2;  // ungated
  wo.clip_min_seconds = 0;
  wo.clip_backoff = 0;
  int won = 0, higher = 0;
  for (const char* name : {kKick, kSquat, kDeposit}) {
    PlayChecked(
        Body(name), wo, 3,
        [&](const AnalyzedMotion& w, const std::vector<Hit>& hits,
            const LastMatch& last) {
          if (last.clip != LastMatch::kClipWon) return;
          ++won;
          SearchOptions choice = search;
          choice.top_k = 3;
          choice.match_mode = MatchMode::kAuto;
          choice.match.frame_warp_penalty = wo.clip_warp_penalty;
          const std::vector<Hit> chosen = db.Search(ViewOf(w), choice, nullptr);
          SearchOptions at_window = choice;
          at_window.match.frame_warp_penalty = 0.2f;
          std::vector<double> sums;
          const float spread = QuerySpread(
              SeqView{w.seq.features.data(), w.seq.num_frames, w.seq.dims},
              &sums);
          // The chosen top first; then, best first, every other chosen
          // take that scores no lower than it at 0.2.
          ASSERT_FALSE(hits.empty());
          EXPECT_EQ(hits[0].motion, chosen[0].motion) << name;
          const float top =
              db.ExhaustiveHit(ViewOf(w), chosen[0].motion, at_window).score;
          size_t want = 1;
          for (size_t i = 1; i < chosen.size(); ++i) {
            const Hit e =
                db.ExhaustiveHit(ViewOf(w), chosen[i].motion, at_window);
            if (e.score < top) continue;
            ++want;
            EXPECT_TRUE(
                std::any_of(hits.begin(), hits.end(),
                            [&](const Hit& h) { return h.motion == e.motion; }))
                << name;
          }
          EXPECT_EQ(hits.size(), want) << name;
          for (size_t i = 1; i < hits.size(); ++i) {
            EXPECT_LE(hits[i - 1].score, hits[i].score) << name;
          }
          for (size_t i = 0; i < hits.size(); ++i) {
            const Hit e =
                db.ExhaustiveHit(ViewOf(w), hits[i].motion, at_window);
            EXPECT_NEAR(hits[i].score, e.score, 1e-5f * std::max(1.0f, e.score))
                << name << " " << i;
            EXPECT_EQ(hits[i].start_frame, e.start_frame) << name;
            EXPECT_EQ(hits[i].end_frame, e.end_frame) << name;
            EXPECT_NEAR(hits[i].confidence, cal->Confidence(e.score, spread),
                        1e-5f)
                << name << " " << i;
          }
          EXPECT_EQ(last.clip_score, chosen[0].score);
          EXPECT_EQ(last.published_score, hits[0].score);
          EXPECT_LE(hits[0].confidence, chosen[0].confidence);
          if (hits[0].score > chosen[0].score) ++higher;
        },
        search);
  }
  EXPECT_GT(won, 0);
  EXPECT_GT(higher, 0);
}

// anchored_run: with a history longer than the window, an anchor older
// than the window but held. 2 publishes the whole run from the anchor (the
// window [SnapStart(anchor), now), longer than the window) with the hits
// of its own search; 1 (the clip answer off) publishes the clamped fixed
// window; 0 grows the window to the same run. The oracle: a second
// analyser fed the same frames, its BuildWindow / BuildWindowFrom(0), and
// Database::Search of that window. One window per MatchSet, so the anchor
// stays at the clip's start: the deposit (2.5 s) against a 1.5 s window
// and a 3 s history.
TEST(LiveMatcher, AnchoredRunPublishesTheWholeRunPastTheWindow) {
  LiveWindowOptions defaults;
  EXPECT_EQ(defaults.anchored_run, 2);
  EXPECT_EQ(kServeAnchoredHistorySeconds, 0.0);  // opt-in: --anchored-max
  EXPECT_EQ(LiveAnalyzerOptions().history_seconds, 0.0);
  const Database& db = Library();
  const BodyMotion body = Body(kDeposit);
  for (int mode : {0, 1, 2}) {
    LiveWindowOptions wo;
    wo.max_suffixes = 1;
    wo.clip_ratio = 0;
    wo.anchored_run = mode;
    LiveAnalyzerOptions ao;
    ao.analysis = db.options();
    ao.window_seconds = 1.5;
    ao.history_seconds = 3;
    const int window_frames = static_cast<int>(1.5 * ao.analysis.normalize.fps);
    LiveAnalyzer live(ao, body.fps), oracle(ao, body.fps);
    LiveMatcher matcher(wo, kMinWindow);
    LiveMatchState state;
    AnalyzedMotion window, want;
    std::vector<Hit> hits, direct;
    const SearchOptions search = SearchOptions::Live();
    int past = 0;
    for (int f = 0; f < body.num_frames; ++f) {
      const float* frame =
          body.positions.data() + static_cast<size_t>(f) * kBodyJointCount * 3;
      live.AddFrame(frame);
      oracle.AddFrame(frame);
      if ((f + 1) % kEvery != 0 || !live.BuildWindow(&window, kMinWindow)) {
        continue;
      }
      const int now = live.feature_frames();
      const LiveMatcher::Matched m =
          matcher.Match(live, db, search, &state, &window, &hits);
      const bool run = now > window_frames && mode != 1;
      if (run) {
        ASSERT_TRUE(oracle.BuildWindowFrom(0, &want, kMinWindow));
        EXPECT_EQ(m.start, oracle.window_start()) << mode << " " << f;
        EXPECT_GT(window.seq.num_frames, window_frames) << mode << " " << f;
        ++past;
      } else {
        ASSERT_TRUE(oracle.BuildWindow(&want, kMinWindow));
        if (now > window_frames) {
          EXPECT_EQ(m.start, oracle.FixedWindowStart()) << mode << " " << f;
          EXPECT_LE(window.seq.num_frames, window_frames + 1) << f;
        }
      }
      ASSERT_EQ(window.seq.num_frames, want.seq.num_frames) << mode << " " << f;
      db.Search(ViewOf(want), search, nullptr, nullptr, &direct);
      ASSERT_EQ(hits.size(), direct.size()) << mode << " " << f;
      for (size_t i = 0; i < hits.size(); ++i) {
        EXPECT_EQ(hits[i].motion, direct[i].motion) << mode << " " << f;
        EXPECT_EQ(hits[i].score, direct[i].score) << mode << " " << f;
      }
    }
    if (mode != 1) {
      EXPECT_GT(past, 0) << mode;
    }
  }
  std::string error;
  LiveWindowOptions bad;
  bad.anchored_run = 3;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("anchored run"), std::string::npos);
}

// The clip answer's gates: the clip search runs only when the window
// search's top hit covers less than clip_cover of its take, the window is
// at least clip_min_seconds long (or clip_short_seconds, where it wins at
// clip_short_ratio instead of clip_ratio) and no earlier loss by r x skips
// this MatchSet (floor((r - 1) / clip_backoff) MatchSets, at most 4). The
// oracle replays the rule from both Database::Search calls of the
// published window and its own skip count, at the defaults (0.5, 2 s, 1;
// short windows from 0.9 s at 1.5) and at settings that make each gate
// fire on these short clips; one window per MatchSet, so the anchor stays
// at the clip's start.
TEST(LiveMatcher, ClipAnswerGatesSkipCoveredShortAndFarBehindWindows) {
  const LiveWindowOptions defaults;
  ASSERT_EQ(defaults.clip_ratio, 1.0f);
  ASSERT_EQ(defaults.clip_cover, 0.5f);
  ASSERT_EQ(defaults.clip_min_seconds, 2.0f);
  ASSERT_EQ(defaults.clip_backoff, 1.0f);
  ASSERT_EQ(defaults.clip_short_seconds, 0.9f);
  ASSERT_EQ(defaults.clip_short_ratio, 1.5f);
  struct Gates {
    float cover, min_seconds, backoff, short_seconds, short_ratio;
  };
  const Database& db = Library();
  for (const Gates g :
       {Gates{0.5f, 2.0f, 1.0f, 0.9f, 1.5f}, Gates{2.0f, 1.0f, 0.25f, 1.0f, 1},
        Gates{0.9f, 1.0f, 0.0f, 0.75f, 3.0f}}) {
    LiveWindowOptions wo;
    wo.max_suffixes = 1;
    wo.clip_cover = g.cover;
    wo.clip_min_seconds = g.min_seconds;
    wo.clip_backoff = g.backoff;
    wo.clip_short_seconds = g.short_seconds;
    wo.clip_short_ratio = g.short_ratio;
    int ran = 0, covered = 0, short_windows = 0, backed_off = 0;
    int short_ran = 0, short_won = 0;
    for (const char* name : kClipAnswerTakes) {
      const BodyMotion body = Body(name);
      LiveAnalyzerOptions ao;
      ao.analysis = db.options();
      LiveAnalyzer live(ao, body.fps);
      LiveMatcher matcher(wo, kMinWindow);
      LiveMatchState state;
      AnalyzedMotion window;
      std::vector<Hit> hits;
      const SearchOptions search = SearchOptions::Live();
      int skip = 0;  // the oracle's
      for (int f = 0; f < body.num_frames; ++f) {
        live.AddFrame(body.positions.data() +
                      static_cast<size_t>(f) * kBodyJointCount * 3);
        if ((f + 1) % kEvery != 0 || !live.BuildWindow(&window, kMinWindow)) {
          continue;
        }
        const LiveMatcher::Matched m =
            matcher.Match(live, db, search, &state, &window, &hits);
        std::vector<Hit> win, clip;
        db.Search(ViewOf(window), search, nullptr, nullptr, &win);
        ASSERT_FALSE(win.empty());
        const Hit& top = win[0];
        bool run = false;
        if (skip > 0) {
          --skip;
          ++backed_off;
        } else if (top.end_frame - top.start_frame >=
                   g.cover * db.info(top.motion).source_frames) {
          ++covered;
        } else if (window.seq.num_frames < g.min_seconds * 30 &&
                   !(g.short_seconds < g.min_seconds &&
                     window.seq.num_frames >= g.short_seconds * 30)) {
          ++short_windows;
        } else {
          run = true;
          ++ran;
        }
        const bool short_run =
            run && window.seq.num_frames < g.min_seconds * 30;
        short_ran += short_run;
        const std::vector<Hit>* want = &win;
        if (run) {
          SearchOptions whole = search;
          whole.match_mode = MatchMode::kAuto;
          whole.match.frame_warp_penalty = defaults.clip_warp_penalty;
          db.Search(ViewOf(window), whole, nullptr, nullptr, &clip);
          ASSERT_FALSE(clip.empty());
          const double r = clip[0].score / static_cast<double>(top.score);
          if (g.backoff > 0 && r > 1) {
            skip = static_cast<int>(
                std::min(4.0, std::floor((r - 1) / g.backoff)));
          }
          const float ratio = short_run ? g.short_ratio : 1.0f;
          if (clip[0].score <= ratio * top.score) want = &clip;
          short_won += short_run && want == &clip;
        }
        // A won clip answer costs one more search: its hits rescored at
        // the window's penalty (their scores:
        // ClipAnswerPublishesEachTakeScoredAtTheWindowsPenalty).
        const bool won = want == &clip;
        EXPECT_EQ(m.searches, run ? (won ? 3u : 2u) : 1u)
            << name << " frame " << f;
        if (won) {  // its top; the others rescored and reordered
          ASSERT_FALSE(hits.empty());
          EXPECT_LE(hits.size(), want->size());
          EXPECT_EQ(hits[0].motion, (*want)[0].motion) << name;
          continue;
        }
        ASSERT_EQ(hits.size(), want->size());
        for (size_t i = 0; i < hits.size(); ++i) {
          EXPECT_EQ(hits[i].motion, (*want)[i].motion) << name;
          EXPECT_EQ(hits[i].score, (*want)[i].score) << name;
        }
      }
    }
    EXPECT_GT(ran, 0) << g.cover;
    if (g.cover == 0.5f) {
      EXPECT_GT(covered, ran) << "the defaults";
    } else if (g.cover == 2.0f) {
      EXPECT_GT(backed_off, 0);
    } else {
      EXPECT_GT(short_windows, 0);
      EXPECT_GT(covered, 0);
      EXPECT_GT(short_won, 0) << "a short window's clip answer at 3x";
    }
    if (g.short_seconds < g.min_seconds) {
      EXPECT_GT(short_ran, 0);
    }
    std::printf(
        "gates %.1f / %.1f s / %.2f, short from %.2f s at %.1f: %d clip "
        "searches (%d short, %d won), %d covered, %d short, %d backed off\n",
        g.cover, g.min_seconds, g.backoff, g.short_seconds, g.short_ratio, ran,
        short_ran, short_won, covered, short_windows, backed_off);
  }
  std::string error;
  LiveWindowOptions bad;
  bad.clip_short_ratio = -1;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("clip short answer ratio"), std::string::npos) << error;
  bad = LiveWindowOptions();
  bad.clip_short_seconds = std::nanf("");
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("clip short window"), std::string::npos) << error;
}

// A clip answer won on a short window (clip_short_seconds up to
// clip_min_seconds) may score above the window search's (clip_short_ratio
// 1.5); the switch test then reads the lower of the two. The oracle: both
// Database::Search calls of the anchored window (the live preset, and
// whole takes at clip_warp_penalty with clip_sketch_candidates) at every
// MatchSet whose clip answer won, against the anchored score every suffix
// of that MatchSet was tested with (the trace searches them all).
TEST(LiveMatcher, ClipAnswerOnAShortWindowLeavesTheSwitchTestTheLowerScore) {
  const Database& db = Library();
  const LiveWindowOptions wo;
  int checked = 0, above = 0;
  for (const char* name : kClipAnswerTakes) {
    const BodyMotion body = Body(name);
    LiveAnalyzerOptions ao;
    ao.analysis = db.options();
    LiveAnalyzer live(ao, body.fps);
    LiveMatcher matcher(wo, kMinWindow);
    std::vector<SwitchTrial> trace;
    matcher.set_trace(&trace, /*all=*/true);
    LiveMatchState state;
    AnalyzedMotion window;
    std::vector<Hit> hits, win, clip;
    const SearchOptions search = SearchOptions::Live();
    SearchOptions whole = search;
    whole.match_mode = MatchMode::kAuto;
    whole.match.frame_warp_penalty = wo.clip_warp_penalty;
    if (whole.sketch_candidates > 0) {
      whole.sketch_candidates = wo.clip_sketch_candidates;
      whole.sketch_share = 0;
    }
    for (int f = 0; f < body.num_frames; ++f) {
      live.AddFrame(body.positions.data() +
                    static_cast<size_t>(f) * kBodyJointCount * 3);
      if ((f + 1) % kEvery != 0 || !live.BuildWindow(&window, kMinWindow)) {
        continue;
      }
      trace.clear();
      matcher.Match(live, db, search, &state, &window, &hits);
      const LastMatch& last = matcher.last();
      if (last.clip != LastMatch::kClipWon ||
          last.route != LastMatch::kWindow || trace.empty()) {
        continue;
      }
      db.Search(ViewOf(window), search, nullptr, nullptr, &win);
      db.Search(ViewOf(window), whole, nullptr, nullptr, &clip);
      ASSERT_FALSE(win.empty());
      ASSERT_FALSE(clip.empty());
      const bool short_window =
          window.seq.num_frames < wo.clip_min_seconds * 30;
      EXPECT_LE(
          clip[0].score,
          (short_window ? wo.clip_short_ratio : wo.clip_ratio) * win[0].score)
          << name << " frame " << f;
      const double lower = std::min(win[0].score, clip[0].score);
      above += clip[0].score > win[0].score;
      for (const SwitchTrial& t : trace) {
        EXPECT_EQ(t.anchored_distance, lower) << name << " frame " << f;
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 0);
  EXPECT_GT(above, 0) << "no short-window win above the window search's";
  std::printf("%d won clip answers with suffixes, %d above the window's\n",
              checked, above);
}

// label_vote k: the published top hit names the label most frequent among
// the window's first k hits (ties: the label ranked first), counted here
// from the window's own search; the other hits keep their order.
TEST(LiveMatcher, LabelVoteLeadsWithTheMostFrequentLabel) {
  LiveWindowOptions wo;
  wo.mode = WindowMode::kFixed;
  wo.label_vote = 5;
  int boundary = 0;
  const BodyMotion joined = Join(Body(kKick), Body(kSquat), &boundary);
  int checked = 0, reordered = 0;
  PlayChecked(
      joined, wo, 5,
      [&](const AnalyzedMotion& w, const std::vector<Hit>& hits) {
        SearchOptions direct = SearchOptions::Live();
        SearchScratch scratch;
        SearchStats stats;
        std::vector<Hit> exact;
        Library().Search(ViewOf(w), direct, &scratch, &stats, &exact);
        ASSERT_EQ(hits.size(), exact.size());
        if (exact.empty()) return;
        std::map<std::string, int> count;
        for (const Hit& h : exact) ++count[Library().info(h.motion).label];
        size_t lead = 0;  // the first hit of the most frequent label
        for (size_t i = 1; i < exact.size(); ++i) {
          const std::string& a = Library().info(exact[i].motion).label;
          const std::string& b = Library().info(exact[lead].motion).label;
          if (count[a] > count[b]) lead = i;
        }
        std::vector<Hit> want = exact;
        std::rotate(want.begin(), want.begin() + static_cast<long>(lead),
                    want.begin() + static_cast<long>(lead) + 1);
        for (size_t i = 0; i < hits.size(); ++i) {
          EXPECT_EQ(hits[i].motion, want[i].motion) << i;
        }
        ++checked;
        if (lead != 0) ++reordered;
      });
  EXPECT_GT(checked, 5);
  EXPECT_GT(reordered, 0);  // the vote changed some answer
}

// switch_distance: a suffix that names another label (the current one
// absent from its first switch_exclusive hits) also passes the switch
// test's score part when its top hit's cost per frame is under
// switch_distance x the anchored window's, not only when its relative score
// is under (1 - switch_margin) x the anchored window's. The oracle: every
// suffix in the trace rebuilt from its start and searched again here
// (Database::Search, switch_exclusive deep), its scores recomputed
// (QuerySpread), and the test's decision replayed from those; the anchor
// moves exactly when some suffix passed.
TEST(LiveMatcher, SwitchDistancePassesSuffixesWhosePlainCostIsLower) {
  const Database& db = Library();
  int passed_by_distance_only = 0;
  for (const char* second : {kSquat, kDeposit}) {
    int boundary = 0;
    const BodyMotion joined = Join(Body(kKick), Body(second), &boundary);
    for (float d : {0.0f, 0.9f}) {
      LiveWindowOptions wo = SmallLibraryWindow();
      wo.switch_distance = d;
      LiveAnalyzerOptions ao;
      ao.analysis = db.options();
      LiveAnalyzer live(ao, joined.fps);
      LiveMatcher matcher(wo, kMinWindow);
      std::vector<SwitchTrial> trace;
      matcher.set_trace(&trace, /*all=*/false);
      LiveMatchState state;
      AnalyzedMotion window, suffix;
      std::vector<Hit> hits, again;
      SearchScratch scratch;
      SearchStats stats;
      std::vector<double> sums;
      int by_distance_here = 0;
      const SearchOptions search = SearchOptions::Live();
      const double floor = db.calibration()->spread_floor();
      for (int f = 0; f < joined.num_frames; ++f) {
        live.AddFrame(joined.positions.data() +
                      static_cast<size_t>(f) * kBodyJointCount * 3);
        if ((f + 1) % kEvery != 0 || !live.BuildWindow(&window, kMinWindow)) {
          continue;
        }
        trace.clear();
        const int anchor_before = state.anchor;
        const LiveMatcher::Matched m =
            matcher.Match(live, db, search, &state, &window, &hits);
        double best = HUGE_VAL;
        bool any = false;
        int best_start = -1, first_start = std::numeric_limits<int>::max();
        for (const SwitchTrial& t : trace) {
          first_start = std::min(first_start, t.start);
          ASSERT_TRUE(live.BuildWindowFrom(t.start, &suffix, kMinWindow));
          SearchOptions deep = search;
          deep.top_k = std::max(search.top_k, wo.switch_exclusive);
          db.Search(ViewOf(suffix), deep, &scratch, &stats, &again);
          ASSERT_FALSE(again.empty());
          const double spread =
              QuerySpread(SeqView{suffix.seq.features.data(),
                                  suffix.seq.num_frames, suffix.seq.dims},
                          &sums);
          const double score = again[0].score / (spread + floor);
          EXPECT_EQ(t.distance, again[0].score);
          EXPECT_NEAR(t.score, score, 1e-9 * score);
          EXPECT_NEAR(t.spread, spread, 1e-9);
          bool exclusive = true;
          for (int h = 0; h < std::min<int>(wo.switch_exclusive,
                                            static_cast<int>(again.size()));
               ++h) {
            exclusive =
                exclusive && db.info(again[h].motion).label != t.current;
          }
          EXPECT_EQ(t.exclusive, exclusive);
          const bool by_margin = score < (1 - wo.switch_margin) * t.anchored;
          const bool by_distance = again[0].score < d * t.anchored_distance &&
                                   spread >= wo.switch_distance_spread;
          const bool pass = t.risen && exclusive && score < best &&
                            (by_margin || by_distance);
          EXPECT_EQ(t.passed, pass) << "frame " << f;
          if (pass) {
            best = score;
            best_start = live.window_start();  // BuildWindowFrom's
            any = true;
            if (!by_margin) ++by_distance_here;
          }
        }
        // switch_confirm 1: the anchor moves exactly when a suffix passed,
        // to the best one, which is published; else the anchored window
        // (which starts before every suffix) is.
        if (any) {
          EXPECT_EQ(m.start, best_start) << "frame " << f;
          EXPECT_EQ(state.anchor, best_start) << "frame " << f;
          EXPECT_GT(state.anchor, anchor_before) << "frame " << f;
        } else if (!trace.empty()) {
          EXPECT_LT(m.start, first_start) << "frame " << f;
        }
      }
      if (d == 0) {
        EXPECT_EQ(by_distance_here, 0);
      }
      passed_by_distance_only += by_distance_here;
    }
  }
  // The rule decided somewhere: a suffix that the relative margin alone
  // would not have taken.
  EXPECT_GT(passed_by_distance_only, 0);
}

// Bad switch-distance settings are refused with an error naming them.
TEST(LiveMatcher, OptionsRefuseABadSwitchDistance) {
  LiveWindowOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  for (float d : {-0.1f, 1.5f, NAN}) {
    o = LiveWindowOptions();
    o.switch_distance = d;
    error.clear();
    EXPECT_FALSE(o.IsValid(&error)) << d;
    EXPECT_NE(error.find("switch distance"), std::string::npos) << error;
  }
  for (float v : {-1.0f, INFINITY, NAN}) {
    o = LiveWindowOptions();
    o.switch_distance_spread = v;
    error.clear();
    EXPECT_FALSE(o.IsValid(&error)) << v;
    EXPECT_NE(error.find("switch distance spread"), std::string::npos) << error;
  }
  for (float v : {-1.0f, INFINITY, NAN}) {
    o = LiveWindowOptions();
    o.switch_min_spread = v;
    error.clear();
    EXPECT_FALSE(o.IsValid(&error)) << v;
    EXPECT_NE(error.find("switch min spread"), std::string::npos) << error;
  }
  o = LiveWindowOptions();
  o.switch_distance = 0;  // off
  EXPECT_TRUE(o.IsValid(&error)) << error;
}

// The same through the service over loopback: its MatchSets describe the
// window searched (window_frames = seq - window_first_seq + 1 at one frame
// per seq), the performance's events arrive on event.<session> (a Started
// event for the second clip, starting inside it), and a session standing
// still publishes
// MatchSets but no event. Frames are sent at 120 Hz; what is asserted does
// not depend on which MatchSets the timing gives.
TEST(LiveMatcher, ServicePublishesEventsOfAPerformanceAndNoneStandingStill) {
  const Motion kick = testing::LoadDataMotion(std::string(kDir) + kKick);
  const Motion deposit = testing::LoadDataMotion(std::string(kDir) + kDeposit);
  ASSERT_EQ(kick.skeleton.names, deposit.skeleton.names);
  // The join of Join() above, on the full rig (root = joint 0).
  const int nj = kick.num_joints();
  Motion joined = kick;
  const int join = kick.num_frames - kBlend;
  const int boundary = join + kBlend / 2;
  std::vector<float> moved = deposit.positions;
  const float dx = kick.frame(join)[0] - deposit.positions[0];
  const float dz = kick.frame(join)[2] - deposit.positions[2];
  for (size_t i = 0; i < moved.size(); i += 3) {
    moved[i] += dx;
    moved[i + 2] += dz;
  }
  for (int k = 0; k < kBlend; ++k) {
    const float w = static_cast<float>(k + 1) / (kBlend + 1);
    for (int i = 0; i < nj * 3; ++i) {
      float& p = joined.positions[static_cast<size_t>(join + k) * nj * 3 + i];
      p += w * (moved[static_cast<size_t>(k) * nj * 3 + i] - p);
    }
  }
  joined.positions.insert(joined.positions.end(),
                          moved.begin() + static_cast<long>(kBlend) * nj * 3,
                          moved.end());
  joined.num_frames = kick.num_frames + deposit.num_frames - kBlend;

  ServiceOptions options;
  options.frames.endpoint = "tcp://127.0.0.1:*";
  options.matches.endpoint = "tcp://127.0.0.1:*";
  options.log = false;
  Service service(&Library(), options);
  ASSERT_TRUE(service.Start().ok());
  MatchSubscriber sub;
  SubscriberOptions so;
  so.endpoint = service.matches_endpoint();
  so.connect = true;
  so.topics = {"match.", "event."};
  so.poll_timeout_ms = 10;
  ASSERT_TRUE(sub.Open(so).ok());
  FramePublisher pub;
  PublisherOptions po;
  po.endpoint = service.frames_endpoint();
  po.connect = true;
  po.nodrop = true;
  ASSERT_TRUE(pub.Open(po).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // joiners

  std::vector<RecognitionData> events;
  std::map<std::string, int> sets;
  auto drain = [&] {
    std::string_view topic, payload;
    while (sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage) {
      RecognitionData e;
      MatchSetData m;
      if (DecodeRecognition(payload.data(), payload.size(), &e).ok()) {
        events.push_back(e);
      } else if (DecodeMatchSet(payload.data(), payload.size(), &m).ok()) {
        ++sets[m.session];
        EXPECT_EQ(m.window_frames, m.seq - m.window_first_seq + 1);
      }
    }
  };
  WireEncoder enc;
  const int frames = std::max(joined.num_frames, 4 * kHz);
  for (int f = 0; f < frames; ++f) {
    for (const char* session : {"perform", "still"}) {
      const bool still = session[0] == 's';
      if (!still && f >= joined.num_frames) continue;
      FrameData d;
      d.session = session;
      d.seq = static_cast<uint64_t>(f + 1);
      d.fps = kHz;
      d.skeleton = f == 0 ? &joined.skeleton : nullptr;
      d.positions = joined.frame(still ? 0 : f);
      d.num_positions = static_cast<size_t>(nj) * 3;
      ASSERT_TRUE(pub.Publish(FrameTopic(session), enc.EncodeFrame(d)));
    }
    std::this_thread::sleep_for(std::chrono::microseconds(1000000 / kHz));
    drain();
  }
  for (int i = 0; i < 50; ++i) drain();  // 0.5 s for the last sets
  service.Stop();
  drain();
  EXPECT_GT(sets["perform"], 5);
  EXPECT_GT(sets["still"], 5);
  bool second = false;
  for (const RecognitionData& e : events) {
    EXPECT_EQ(e.session, "perform") << e.label;
    if (e.state == wire::RecognitionState::Started &&
        e.label == "depositFloorR") {
      // Found, as the performance protocol scores recall: first_seq from
      // 0.5 s before the clip's start to its end. (Where in the clip
      // depends on which MatchSets the timing gives; the deterministic
      // bound is EventsBracketEachClip's.)
      second = true;
      EXPECT_GE(static_cast<double>(e.first_seq), boundary - kHz / 2);
      EXPECT_LE(e.first_seq, static_cast<uint64_t>(joined.num_frames));
    }
  }
  EXPECT_TRUE(second);
}

}  // namespace
}  // namespace kinematch
