// Tests for core/confidence: the calibration's quantiles and interpolation
// against hand-computed values and a brute-force share of the sample, the
// monotonicity property over a range, reproducibility from a fixed seed,
// and the hits a database scores with it (self-match, threshold, exclusion).
#include "core/confidence.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/database.h"
#include "tests/core/standing_body.h"

namespace kinematch {
namespace {

// --- the calibration as a function ------------------------------------------

TEST(ConfidenceCalibration, QuantilesAndInterpolationByHand) {
  // 5 samples, 5 quantiles: the order statistics themselves.
  StatusOr<ConfidenceCalibration> c =
      ConfidenceCalibration::FromSample({5, 1, 4, 2, 3}, 5, 7, 0);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->quantiles(), (std::vector<float>{1, 2, 3, 4, 5}));
  EXPECT_EQ(c->samples(), 5u);
  EXPECT_EQ(c->seed(), 7u);
  EXPECT_FLOAT_EQ(c->Confidence(0), 1.0f);
  EXPECT_FLOAT_EQ(c->Confidence(1), 1.0f);
  EXPECT_FLOAT_EQ(c->Confidence(2), 0.75f);
  EXPECT_FLOAT_EQ(c->Confidence(2.5f), 0.625f);
  EXPECT_FLOAT_EQ(c->Confidence(4.75f), 0.0625f);
  EXPECT_FLOAT_EQ(c->Confidence(5), 0.0f);
  EXPECT_FLOAT_EQ(c->Confidence(100), 0.0f);
  EXPECT_FLOAT_EQ(c->Confidence(std::numeric_limits<float>::infinity()), 0);
  EXPECT_FLOAT_EQ(c->Confidence(std::nanf("")), 0.0f);
  // 3 quantiles of 1..5: min, median, max; type-7 interpolation for 4
  // quantiles of {0, 10}: 0, 10/3, 20/3, 10.
  c = ConfidenceCalibration::FromSample({5, 1, 4, 2, 3}, 3, 0, 0);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->quantiles(), (std::vector<float>{1, 3, 5}));
  c = ConfidenceCalibration::FromSample({10, 0}, 4, 0, 0);
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->quantiles().size(), 4u);
  EXPECT_FLOAT_EQ(c->quantiles()[1], 10.0f / 3);
  EXPECT_FLOAT_EQ(c->quantiles()[2], 20.0f / 3);
  EXPECT_FLOAT_EQ(c->Confidence(5), 0.5f);
}

TEST(ConfidenceCalibration, NonFiniteSamplesAreDroppedAndTooFewRefused) {
  const float inf = std::numeric_limits<float>::infinity();
  StatusOr<ConfidenceCalibration> c =
      ConfidenceCalibration::FromSample({2, inf, std::nanf(""), 4}, 3, 0, 0);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->samples(), 2u);
  EXPECT_EQ(c->quantiles(), (std::vector<float>{2, 3, 4}));
  EXPECT_FALSE(ConfidenceCalibration::FromSample({2, inf}, 3, 0, 0).ok());
  EXPECT_FALSE(ConfidenceCalibration::FromSample({2, 3}, 1, 0, 0).ok());
}

TEST(ConfidenceCalibration, StoredQuantilesAreChecked) {
  EXPECT_TRUE(ConfidenceCalibration::FromQuantiles({0, 1, 1, 2}, 4, 0, 0).ok());
  for (const std::vector<float>& bad :
       {std::vector<float>{1},
        std::vector<float>{},
        {2, 1},
        std::vector<float>{-1, 1},
        {0, std::nanf("")},
        std::vector<float>{0, std::numeric_limits<float>::infinity()}}) {
    StatusOr<ConfidenceCalibration> c =
        ConfidenceCalibration::FromQuantiles(bad, 1, 0, 0);
    ASSERT_FALSE(c.ok());
    EXPECT_EQ(c.status().code(), Status::Code::kCorruption);
  }
}

// Property: over a fine sweep of distances, confidence stays in [0, 1] and
// never increases, for samples with ties and spread; and at a quantile it is
// the share of the sample above it (brute force over the sample, with as
// many quantiles as samples so the quantiles are the order statistics).
TEST(ConfidenceCalibration, MonotoneAndTheShareOfTheNullAbove) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 20; ++trial) {
    SCOPED_TRACE(trial);
    const int n = 2 + trial * 7;
    std::vector<float> sample(n);
    std::lognormal_distribution<float> spread(-2.5f, 0.8f);
    for (float& v : sample) v = spread(rng);
    if (trial % 3 == 0) sample[n / 2] = sample[0];  // a tie
    StatusOr<ConfidenceCalibration> c = ConfidenceCalibration::FromSample(
        sample, trial % 2 ? n : 101, trial, 0);
    ASSERT_TRUE(c.ok());
    const float top = *std::max_element(sample.begin(), sample.end());
    float last = 1.0f;
    for (int k = 0; k <= 10000; ++k) {
      const float d = 1.5f * top * k / 10000;
      const float conf = c->Confidence(d);
      ASSERT_GE(conf, 0.0f) << d;
      ASSERT_LE(conf, 1.0f) << d;
      ASSERT_LE(conf, last) << "rises at " << d;
      last = conf;
    }
    EXPECT_EQ(c->Confidence(0), 1.0f);
    EXPECT_EQ(c->Confidence(top), 0.0f);
    if (trial % 2 == 1 && trial % 3 != 0) {  // distinct order statistics
      std::vector<float> sorted = sample;
      std::sort(sorted.begin(), sorted.end());
      for (int k = 0; k < n; ++k) {
        int above = 0;
        for (float v : sample) above += v > sorted[k];
        EXPECT_NEAR(c->Confidence(sorted[k]),
                    static_cast<double>(above) / (n - 1), 1e-5)
            << k;
      }
    }
  }
}

// --- calibrating a database --------------------------------------------------

// Distinct synthetic motions (mechanics only; quality is measured on real
// data by `kinematch eval`), at 30 Hz with a still head.
BodyMotion Swing(int frames, float freq, float amp, float phase) {
  return testing::SwingBody(frames, 30, freq, amp, phase, /*head_bob=*/0);
}

class CalibratedDatabaseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (int i = 0; i < 10; ++i) {
      const BodyMotion body =
          Swing(150 + 25 * i, 2.0f + 1.1f * i, 0.15f + 0.03f * i, 0.4f * i);
      MotionInfo info;
      info.name = "swing_" + std::to_string(i);
      info.label = "class_" + std::to_string(i % 5);
      info.source_fps = body.fps;
      info.source_frames = body.num_frames;
      db_.Add(info, AnalyzeMotion(body, options_));
    }
    ASSERT_TRUE(db_.BuildIndex().ok());
    co_.samples = 64;
    co_.min_seconds = 2;
    co_.max_seconds = 5;
  }

  void Calibrate() {
    StatusOr<ConfidenceCalibration> c = CalibrateConfidence(db_, co_);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    db_.SetCalibration(
        std::make_shared<const ConfidenceCalibration>(std::move(*c)));
  }

  DatabaseOptions options_;
  Database db_{options_};
  CalibrationOptions co_;
};

TEST_F(CalibratedDatabaseTest, SameSeedSameCalibrationWhateverTheThreads) {
  StatusOr<ConfidenceCalibration> a = CalibrateConfidence(db_, co_);
  co_.threads = 3;
  StatusOr<ConfidenceCalibration> b = CalibrateConfidence(db_, co_);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(a->quantiles(), b->quantiles());  // bit for bit
  EXPECT_EQ(a->samples(), b->samples());
  EXPECT_GE(a->samples(), 32u);  // most windows find an unrelated motion
  EXPECT_EQ(a->seed(), kDefaultCalibrationSeed);
  EXPECT_EQ(a->quantiles().size(), 101u);
  co_.seed = 12345;  // another seed draws other windows
  StatusOr<ConfidenceCalibration> c = CalibrateConfidence(db_, co_);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->quantiles(), c->quantiles());
  EXPECT_EQ(c->seed(), 12345u);
}

// The null sample excludes the window's own motion and label: each stored
// distance is at least the smallest distance from some database window to a
// motion of another label, which is > 0 here (no two labels share motion).
TEST_F(CalibratedDatabaseTest, TheNullExcludesTheWindowsOwnLabel) {
  StatusOr<ConfidenceCalibration> c = CalibrateConfidence(db_, co_);
  ASSERT_TRUE(c.ok());
  EXPECT_GT(c->quantiles().front(), 0.0f);
  // With only one label in the database nothing is unrelated to anything.
  Database one(options_);
  for (int i = 0; i < 3; ++i) {
    MotionInfo info = db_.info(i);
    info.label = "same";
    one.Add(info, db_.motion(i));
  }
  ASSERT_TRUE(one.BuildIndex().ok());
  StatusOr<ConfidenceCalibration> none = CalibrateConfidence(one, co_);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), Status::Code::kInvalidArgument);
}

TEST_F(CalibratedDatabaseTest, AClipAgainstItselfScoresZeroAndConfidenceOne) {
  Calibrate();
  for (int id = 0; id < db_.num_motions(); ++id) {
    SCOPED_TRACE(id);
    const std::vector<Hit> hits =
        db_.Search(db_.motion(id), SearchOptions(), nullptr, nullptr);
    ASSERT_FALSE(hits.empty());
    EXPECT_EQ(hits[0].motion, id);
    EXPECT_NEAR(hits[0].distance, 0.0f, 1e-6f);
    EXPECT_NEAR(hits[0].confidence, 1.0f, 1e-6f);
    // Every hit: its calibration's value of the distance relative to the
    // query's spread.
    std::vector<double> sums;
    const MotionView q = db_.motion(id);
    const float spread =
        QuerySpread(SeqView{q.features.data(), q.num_frames, q.dims}, &sums);
    EXPECT_GT(spread, 0.0f);
    for (const Hit& h : hits) {
      EXPECT_EQ(h.confidence, db_.calibration()->Confidence(
                                  h.distance / (spread + kDefaultSpreadFloor)));
    }
  }
}

TEST_F(CalibratedDatabaseTest, MinConfidenceDropsExactlyTheHitsBelowIt) {
  Calibrate();
  SearchOptions all;
  all.top_k = 10;
  for (int id = 0; id < db_.num_motions(); id += 3) {
    const std::vector<Hit> every =
        db_.Search(db_.motion(id), all, nullptr, nullptr);
    for (float c : {0.0f, 0.2f, 0.5f, 0.9f, 1.0f}) {
      SCOPED_TRACE(::testing::Message() << id << " at " << c);
      SearchOptions so = all;
      so.min_confidence = c;
      const std::vector<Hit> kept =
          db_.Search(db_.motion(id), so, nullptr, nullptr);
      std::vector<int> expected, got;
      for (const Hit& h : every) {
        if (h.confidence >= c) expected.push_back(h.motion);
      }
      for (const Hit& h : kept) got.push_back(h.motion);
      EXPECT_EQ(got, expected);
    }
  }
}

TEST_F(CalibratedDatabaseTest, UncalibratedHitsAreUnknownAndAddDropsIt) {
  SearchOptions so;
  std::vector<Hit> hits = db_.Search(db_.motion(0), so, nullptr, nullptr);
  ASSERT_FALSE(hits.empty());
  for (const Hit& h : hits) EXPECT_EQ(h.confidence, kConfidenceUnknown);
  so.min_confidence = 0.01f;  // unknown is below every threshold
  EXPECT_TRUE(db_.Search(db_.motion(0), so, nullptr, nullptr).empty());
  Calibrate();
  ASSERT_NE(db_.calibration(), nullptr);
  MotionInfo info = db_.info(0);
  info.name = "copy";
  db_.Add(info, db_.motion(0));
  EXPECT_EQ(db_.calibration(), nullptr);
}

TEST_F(CalibratedDatabaseTest, ExcludeLabelSkipsEveryMotionOfThatLabel) {
  SearchOptions so;
  so.method = SearchMethod::kExhaustive;
  so.top_k = 10;
  so.exclude_label = db_.info(0).label;
  const std::vector<Hit> hits = db_.Search(db_.motion(0), so, nullptr, nullptr);
  int others = 0;
  for (int id = 0; id < db_.num_motions(); ++id) {
    others += db_.info(id).label != so.exclude_label;
  }
  EXPECT_EQ(static_cast<int>(hits.size()), others);  // exhaustive: all
  for (const Hit& h : hits) {
    EXPECT_NE(db_.info(h.motion).label, so.exclude_label);
  }
}

TEST(QuerySpread, IsTheMeanSquaredDistanceToTheMeanFrame) {
  // Four corners of a square of side 2: mean (1, 1), each corner at squared
  // distance 2 from it.
  const float square[] = {0, 0, 2, 0, 0, 2, 2, 2};
  std::vector<double> sums;
  EXPECT_FLOAT_EQ(QuerySpread(SeqView{square, 4, 2}, &sums), 2.0f);
  const float frozen[] = {3, -1, 3, -1, 3, -1};
  EXPECT_EQ(QuerySpread(SeqView{frozen, 3, 2}, &sums), 0.0f);
  EXPECT_EQ(QuerySpread(SeqView{square, 0, 2}, &sums), 0.0f);
  // Offsetting every frame changes nothing.
  const float moved[] = {10, 5, 12, 5, 10, 7, 12, 7};
  EXPECT_FLOAT_EQ(QuerySpread(SeqView{moved, 4, 2}, &sums), 2.0f);
}

TEST(ConfidenceScore, IsTheDistanceOverSpreadPlusFloor) {
  StatusOr<ConfidenceCalibration> c =
      ConfidenceCalibration::FromQuantiles({0, 1, 2, 3, 4}, 5, 0, 0.5f);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_FLOAT_EQ(c->Score(3.0f, 1.0f), 2.0f);  // 3 / (1 + 0.5)
  EXPECT_FLOAT_EQ(c->Confidence(3.0f, 1.0f), c->Confidence(2.0f));
  EXPECT_FLOAT_EQ(c->Confidence(3.0f, 1.0f), 0.5f);
  // A frozen query: the floor alone, so the same distance is less close.
  EXPECT_LT(c->Confidence(3.0f, 0.0f), c->Confidence(3.0f, 1.0f));
  // Floor 0 (a calibration stored before scores): the distance itself.
  c = ConfidenceCalibration::FromQuantiles({0, 1, 2, 3, 4}, 5, 0, 0.0f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->Score(3.0f, 1.0f), 3.0f);
  EXPECT_FALSE(ConfidenceCalibration::FromQuantiles({0, 1}, 2, 0, -1.0f).ok());
  EXPECT_FALSE(
      ConfidenceCalibration::FromQuantiles({0, 1}, 2, 0, std::nanf("")).ok());
}

// With a floor far above every window's spread, score x floor is the raw
// distance (to spread / floor): two such floors store the same null.
TEST_F(CalibratedDatabaseTest, TheNullIsOfDistancesOverSpreadPlusFloor) {
  co_.spread_floor = 1e4f;
  StatusOr<ConfidenceCalibration> a = CalibrateConfidence(db_, co_);
  co_.spread_floor = 1e5f;
  StatusOr<ConfidenceCalibration> b = CalibrateConfidence(db_, co_);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->spread_floor(), 1e4f);
  for (size_t k = 0; k < a->quantiles().size(); ++k) {
    const double raw_a = a->quantiles()[k] * 1e4,
                 raw_b = b->quantiles()[k] * 1e5;
    EXPECT_NEAR(raw_a, raw_b, 1e-3 * raw_b + 1e-7) << k;
  }
  // The default floor is comparable with spreads: the scores are larger
  // than the raw distances / 1e4 by far.
  co_.spread_floor = kDefaultSpreadFloor;
  StatusOr<ConfidenceCalibration> d = CalibrateConfidence(db_, co_);
  ASSERT_TRUE(d.ok());
  EXPECT_GT(d->quantiles().back(), 100 * a->quantiles().back());
}

TEST(CalibrationOptions, IsValidChecksEveryField) {
  std::string e;
  EXPECT_TRUE(CalibrationOptions().IsValid(&e)) << e;
  CalibrationOptions o;
  o.samples = 1;
  EXPECT_FALSE(o.IsValid(&e));
  o = CalibrationOptions();
  o.quantiles = 1;
  EXPECT_FALSE(o.IsValid(&e));
  o = CalibrationOptions();
  o.min_seconds = 0;
  EXPECT_FALSE(o.IsValid(&e));
  o = CalibrationOptions();
  o.max_seconds = 0.5;
  EXPECT_FALSE(o.IsValid(&e));
  o = CalibrationOptions();
  o.threads = 0;
  EXPECT_FALSE(o.IsValid(&e));
  o = CalibrationOptions();
  o.spread_floor = 0;
  EXPECT_FALSE(o.IsValid(&e));
  SearchOptions so;
  so.min_confidence = 1.5f;
  EXPECT_FALSE(so.IsValid(&e));
  so.min_confidence = std::nanf("");
  EXPECT_FALSE(so.IsValid(&e));
}

}  // namespace
}  // namespace kinematch
