// tests/core/recognizer_test.cc: recognition events from a hand-written
// sequence of answers, each checked against the rule of core/recognizer.h
// worked out by hand.
#include "core/recognizer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace kinematch {
namespace {

struct Answer {
  const char* label;  // "" = no hit
  float confidence;
  float spread = 0.1f;  // a moving window
  // Its hits from the top naming its label, of those that could.
  Recognizer::Agreement agreement = {1, 1};
};

// Answers at seq 10, 20, 30, ... with window starts seq - 5.
std::vector<Recognition> Play(const RecognizerOptions& o,
                              const std::vector<Answer>& answers,
                              bool finish = true) {
  Recognizer r(o);
  std::vector<Recognition> out;
  uint64_t seq = 0;
  for (const Answer& a : answers) {
    seq += 10;
    r.Observe(a.label, std::string(a.label) + ".bvh", a.confidence, a.agreement,
              a.spread, seq, seq - 5, &out);
  }
  if (finish) r.Finish(&out);
  return out;
}

TEST(Recognizer, StartsAfterConfirmAndEndsAfterRelease) {
  RecognizerOptions o;  // floor 0.5, confirm 2, release 2
  const std::vector<Recognition> ev = Play(
      o, {{"kick", 0.9f},     // 10: a vote
          {"kick", 0.8f},     // 20: second vote: kick starts
          {"kick", 0.95f},    // 30
          {"squat", 0.9f},    // 40: miss 1
          {"squat", 0.9f}});  // 50: squat confirmed: kick ends, squat starts
  ASSERT_EQ(ev.size(), 4u);
  EXPECT_TRUE(ev[0].started);
  EXPECT_EQ(ev[0].label, "kick");
  EXPECT_EQ(ev[0].first_seq, 5u);  // the first vote's window start
  EXPECT_EQ(ev[0].last_seq, 20u);  // the confirming answer
  EXPECT_FLOAT_EQ(ev[0].confidence, 0.9f);
  EXPECT_FALSE(ev[1].started);
  EXPECT_EQ(ev[1].label, "kick");
  EXPECT_EQ(ev[1].last_seq, 30u);  // the last answer naming kick
  EXPECT_FLOAT_EQ(ev[1].confidence, 0.95f);
  EXPECT_TRUE(ev[2].started);
  EXPECT_EQ(ev[2].label, "squat");
  EXPECT_EQ(ev[2].first_seq, 35u);
  EXPECT_EQ(ev[2].last_seq, 50u);
  EXPECT_FALSE(ev[3].started);  // Finish()
  EXPECT_EQ(ev[3].label, "squat");
  EXPECT_EQ(ev[3].last_seq, 50u);
}

// A window that reaches back over the previous label's whole run, or starts
// where the previous answer's did (its answer flipped): the new label's
// first_seq is where the previous one was last named. A window starting
// anew after that run began keeps its own start.
TEST(Recognizer, FirstSeqOfAFlippedLongWindowIsAfterTheLastOtherVote) {
  RecognizerOptions o;
  Recognizer r(o);
  std::vector<Recognition> out;
  r.Observe("kick", "", 0.9f, 0.1f, 100, 1, &out);
  r.Observe("squat", "", 0.9f, 0.1f, 130, 1, &out);  // window from seq 1
  r.Observe("squat", "", 0.9f, 0.1f, 160, 1, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].label, "squat");
  EXPECT_EQ(out[0].first_seq, 100u);
  Recognizer r2(o);
  out.clear();
  r2.Observe("kick", "", 0.9f, 0.1f, 100, 1, &out);
  r2.Observe("squat", "", 0.9f, 0.1f, 130, 95, &out);  // a suffix from 95
  r2.Observe("squat", "", 0.9f, 0.1f, 160, 95, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].first_seq, 95u);
  // The same window as the previous answer's (an anchored window from 40,
  // inside the kick's run, whose answer flipped): after the last kick vote.
  Recognizer r3(o);
  out.clear();
  r3.Observe("kick", "", 0.9f, 0.1f, 100, 1, &out);
  r3.Observe("kick", "", 0.9f, 0.1f, 130, 40, &out);
  r3.Observe("squat", "", 0.9f, 0.1f, 160, 40, &out);
  r3.Observe("squat", "", 0.9f, 0.1f, 190, 40, &out);
  ASSERT_EQ(out.size(), 3u);  // kick started, ended; squat started
  EXPECT_EQ(out[2].label, "squat");
  EXPECT_EQ(out[2].first_seq, 130u);
}

TEST(Recognizer, OneOffAnswersLowConfidenceAndStillnessStartNothing) {
  RecognizerOptions o;
  EXPECT_TRUE(Play(o, {{"kick", 0.9f},
                       {"squat", 0.9f},
                       {"kick", 0.9f},
                       {"kick", 0.1f},  // below the floor (0.2): no vote
                       {"kick", 0.9f},
                       {"", -1.0f},  // nothing close
                       {"kick", 0.9f},
                       {"kick", 0.9f, 0.0f},  // standing still: no vote
                       {"kick", 0.9f}})
                  .empty());
}

// agree_hits 2: an answer whose runner-up names another label does not
// vote; one whose first two hits name it does, as does one whose label has
// a single motion in the index (could 1); with agree_hits 1 every one does.
TEST(Recognizer, AnAnswerWhoseRunnerUpNamesAnotherLabelDoesNotVote) {
  RecognizerOptions o;  // floor 0.2, agree_hits 2, confirm 2, release 2
  const std::vector<Answer> answers = {
      {"walk", 0.9f, 0.1f, {1, 5}},  // 10: runner-up differs, no vote
      {"walk", 0.9f, 0.1f, {5, 5}},  // 20: vote 1
      {"walk", 0.9f, 0.1f, {1, 5}},  // 30: no vote: the run of votes breaks
      {"walk", 0.3f, 0.1f, {2, 5}},  // 40: vote 1
      {"walk", 0.9f, 0.1f, {3, 5}},  // 50: vote 2: walk starts
      {"run", 0.9f, 0.1f, {1, 5}},   // 60: miss 1
      {"run", 0.9f, 0.1f, {1, 5}},   // 70: miss 2: walk ends, nothing starts
      {"hop", 0.9f, 0.1f, {1, 1}},   // 80: hop has one motion: vote 1
      {"hop", 0.9f, 0.1f, {1, 1}}};  // 90: vote 2: hop starts
  const std::vector<Recognition> ev = Play(o, answers);
  ASSERT_EQ(ev.size(), 4u);
  EXPECT_TRUE(ev[0].started);
  EXPECT_EQ(ev[0].label, "walk");
  EXPECT_EQ(ev[0].first_seq, 35u);  // the window of the answer at 40
  EXPECT_EQ(ev[0].last_seq, 50u);
  EXPECT_FALSE(ev[1].started);
  EXPECT_EQ(ev[1].last_seq, 50u);
  EXPECT_TRUE(ev[2].started);
  EXPECT_EQ(ev[2].label, "hop");
  EXPECT_EQ(ev[2].first_seq, 75u);
  EXPECT_EQ(ev[2].last_seq, 90u);
  EXPECT_FALSE(ev[3].started);  // Finish()

  o.agree_hits = 1;  // every answer votes: walk at 20, run at 70, hop at 90
  const std::vector<Recognition> all = Play(o, answers);
  ASSERT_EQ(all.size(), 6u);
  EXPECT_EQ(all[0].label, "walk");
  EXPECT_EQ(all[0].first_seq, 5u);
  EXPECT_EQ(all[0].last_seq, 20u);
  EXPECT_FALSE(all[1].started);  // walk's second miss ends it
  EXPECT_EQ(all[1].last_seq, 50u);
  EXPECT_TRUE(all[2].started);
  EXPECT_EQ(all[2].label, "run");
  EXPECT_EQ(all[2].last_seq, 70u);
  EXPECT_FALSE(all[3].started);
  EXPECT_EQ(all[3].label, "run");
  EXPECT_TRUE(all[4].started);
  EXPECT_EQ(all[4].label, "hop");
  EXPECT_FALSE(all[5].started);  // Finish()
}

TEST(Recognizer, AgreementCountsTheLeadingHitsNamingTheTopsLabel) {
  auto same = [](const std::string& l) -> const std::string& { return l; };
  using V = std::vector<std::string>;
  Recognizer::Agreement a = Recognizer::AgreementOf(V{}, same);
  EXPECT_EQ(a.leading, 1);
  EXPECT_EQ(a.could, 1);
  a = Recognizer::AgreementOf(V{"a", "a", "b", "a", "a"}, same);
  EXPECT_EQ(a.leading, 2);  // consecutive from the top
  EXPECT_EQ(a.could, 5);
  a = Recognizer::AgreementOf(V{"a", "b", "a"}, same, /*possible=*/2);
  EXPECT_EQ(a.leading, 1);
  EXPECT_EQ(a.could, 2);  // 2 motions of "a" in the index
  a = Recognizer::AgreementOf(V{"a", "b"}, same, /*possible=*/1);
  EXPECT_EQ(a.could, 1);
}

TEST(Recognizer, AShortDropoutDoesNotEndTheCurrentLabel) {
  RecognizerOptions o;
  o.release = 3;
  const std::vector<Recognition> ev = Play(o,
                                           {{"walk", 0.9f},
                                            {"walk", 0.9f},  // starts, 20
                                            {"", -1.0f},     // miss 1
                                            {"run", 0.7f},   // miss 2
                                            {"walk", 0.9f},  // back: 50
                                            {"", -1.0f},
                                            {"", -1.0f},
                                            {"", -1.0f}},  // miss 3: ends
                                           /*finish=*/false);
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_TRUE(ev[0].started);
  EXPECT_FALSE(ev[1].started);
  EXPECT_EQ(ev[1].label, "walk");
  EXPECT_EQ(ev[1].last_seq, 50u);
}

TEST(Recognizer, ConfirmOneStartsOnTheFirstVote) {
  RecognizerOptions o;
  o.confirm = 1;
  o.release = 1;
  const std::vector<Recognition> ev =
      Play(o, {{"a", 0.6f}, {"b", 0.6f}}, /*finish=*/false);
  ASSERT_EQ(ev.size(), 3u);  // a started, a ended, b started
  EXPECT_EQ(ev[0].label, "a");
  EXPECT_TRUE(ev[0].started);
  EXPECT_EQ(ev[1].label, "a");
  EXPECT_FALSE(ev[1].started);
  EXPECT_EQ(ev[2].label, "b");
  EXPECT_TRUE(ev[2].started);
}

// confirm_seconds: with the rate known, the confirming votes must span
// 0.2 s (24 seqs at 120 Hz); two votes 5 seqs apart wait for a third, the
// event's first_seq still the first vote's window. Without a rate the rule
// is off (the second vote starts it).
TEST(Recognizer, ConfirmingVotesMustSpanConfirmSecondsWhenTheRateIsKnown) {
  RecognizerOptions o;
  ASSERT_EQ(o.confirm_seconds, 0.2);
  o.source_fps = 120;
  Recognizer r(o);
  std::vector<Recognition> out;
  r.Observe("kick", "", 0.9f, 0.1f, 100, 60, &out);
  r.Observe("kick", "", 0.9f, 0.1f, 105, 60, &out);  // 5 seqs: too close
  EXPECT_TRUE(out.empty());
  r.Observe("kick", "", 0.9f, 0.1f, 123, 60, &out);  // 23: still short
  EXPECT_TRUE(out.empty());
  r.Observe("kick", "", 0.9f, 0.1f, 124, 60, &out);  // 24 = 0.2 x 120
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].started);
  EXPECT_EQ(out[0].first_seq, 60u);
  EXPECT_EQ(out[0].last_seq, 124u);
  RecognizerOptions unknown;  // source_fps 0
  Recognizer r2(unknown);
  out.clear();
  r2.Observe("kick", "", 0.9f, 0.1f, 100, 60, &out);
  r2.Observe("kick", "", 0.9f, 0.1f, 105, 60, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].last_seq, 105u);
}

// max_spread 1.0: a window grown across a change of motion (spread far
// above one motion's) does not vote. Hand-worked, confirm 2 / release 2:
// kick votes at 10 and 20 (started, first_seq 5); the anchored window from 5
// then spans the change (spread 1.4, 1.8): squat does not vote, kick
// misses twice and ends at 40 (last named at 20); the anchor moves to 45
// (spread 0.2): squat votes at 50 and 60 and starts there, first_seq 45.
// The same answers with the limit off start squat on the long window
// instead, at 40.
TEST(Recognizer, AWindowGrownAcrossAChangeOfMotionDoesNotVote) {
  RecognizerOptions o;
  ASSERT_FLOAT_EQ(o.max_spread, 1.0f);
  const struct {
    const char* label;
    float spread;
    uint64_t seq, first;
  } answers[] = {{"kick", 0.2f, 10, 5},   {"kick", 0.3f, 20, 5},
                 {"squat", 1.4f, 30, 5},  {"squat", 1.8f, 40, 5},
                 {"squat", 0.2f, 50, 45}, {"squat", 0.2f, 60, 45}};
  auto play = [&](const RecognizerOptions& ro) {
    Recognizer r(ro);
    std::vector<Recognition> out;
    for (const auto& a : answers) {
      r.Observe(a.label, "", 0.9f, a.spread, a.seq, a.first, &out);
    }
    return out;
  };
  const std::vector<Recognition> ev = play(o);
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_TRUE(ev[0].started);
  EXPECT_EQ(ev[0].label, "kick");
  EXPECT_EQ(ev[0].first_seq, 5u);
  EXPECT_EQ(ev[0].last_seq, 20u);
  EXPECT_FALSE(ev[1].started);
  EXPECT_EQ(ev[1].label, "kick");
  EXPECT_EQ(ev[1].last_seq, 20u);
  EXPECT_TRUE(ev[2].started);
  EXPECT_EQ(ev[2].label, "squat");
  EXPECT_EQ(ev[2].first_seq, 45u);
  EXPECT_EQ(ev[2].last_seq, 60u);
  // No limit: squat votes at 30 and 40 on the window from 5, the same
  // window as the kick's answers, so it began after kick was last named
  // (20); kick ends as squat starts.
  RecognizerOptions off = o;
  off.max_spread = 1e30f;
  const std::vector<Recognition> ev2 = play(off);
  ASSERT_EQ(ev2.size(), 3u);
  EXPECT_FALSE(ev2[1].started);
  EXPECT_EQ(ev2[1].label, "kick");
  EXPECT_TRUE(ev2[2].started);
  EXPECT_EQ(ev2[2].label, "squat");
  EXPECT_EQ(ev2[2].first_seq, 20u);
  EXPECT_EQ(ev2[2].last_seq, 40u);
}

TEST(Recognizer, OptionsAreChecked) {
  RecognizerOptions o;
  std::string e;
  EXPECT_TRUE(o.IsValid(&e));
  o.confirm = 0;
  EXPECT_FALSE(o.IsValid(&e));
  o = RecognizerOptions();
  o.min_confidence = 1.5f;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("confidence"), std::string::npos);
  o = RecognizerOptions();
  o.agree_hits = 0;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("agree hits"), std::string::npos);
  o = RecognizerOptions();
  o.confirm_seconds = -1;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("confirm seconds"), std::string::npos);
  o = RecognizerOptions();
  o.source_fps = NAN;
  EXPECT_FALSE(o.IsValid(&e));
  o = RecognizerOptions();
  o.max_spread = o.min_spread / 2;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("max spread"), std::string::npos);
  o.max_spread = NAN;
  EXPECT_FALSE(o.IsValid(&e));
}

}  // namespace
}  // namespace kinematch
