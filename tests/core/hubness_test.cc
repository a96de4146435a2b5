// Tests for core/hubness: the score and its abandonment bound against brute
// force, the radii against a brute-force DTW of every pair (own file and
// its variants excluded), and searches with radii against the plain
// search's distances re-scored and sorted by hand (both methods, the
// re-ranked head and level 2 alone), so that abandoning against the
// corrected bound loses no hit. Synthetic motions test the mechanics only;
// what the correction does to retrieval is measured on real data by
// `kinematch eval` (docs/design.md, "Hubs").
#include "core/hubness.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/database.h"
#include "core/ddtw.h"
#include "core/two_level_matcher.h"
#include "core/variants.h"
#include "tests/core/standing_body.h"

namespace kinematch {
namespace {

TEST(HubScore, TakesOffTheRadiusButAtMostHalfAndIsBoundedExactly) {
  EXPECT_FLOAT_EQ(HubScore(0.0f, 0.3f), 0.0f);  // a motion against itself
  EXPECT_FLOAT_EQ(HubScore(1.0f, 0.2f), 0.8f);
  EXPECT_FLOAT_EQ(HubScore(1.0f, 0.7f), 0.5f);  // at most half
  EXPECT_FLOAT_EQ(HubScore(1.0f, 0.0f), 1.0f);
  const float inf = std::numeric_limits<float>::infinity();
  EXPECT_EQ(HubScore(inf, 0.2f), inf);
  EXPECT_EQ(HubDistanceBound(inf, 0.2f), inf);
  // HubScore(d) <= B exactly when d <= HubDistanceBound(B): brute force
  // over random triples, and monotone in d.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int t = 0; t < 20000; ++t) {
    const float d = u(rng), hub = 0.5f * u(rng), bound = u(rng);
    const float limit = HubDistanceBound(bound, hub);
    ASSERT_EQ(HubScore(d, hub) <= bound, d <= limit)
        << d << " " << hub << " " << bound;
    ASSERT_LE(HubScore(d, hub), HubScore(d + 1e-3f, hub));
    ASSERT_GE(HubScore(d, hub), 0.5f * d);
    ASSERT_LE(HubScore(d, hub), d);
  }
}

class HubDatabaseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (int i = 0; i < 8; ++i) {
      const BodyMotion body = testing::SwingBody(
          120 + 20 * i, 30, 2.0f + 0.9f * i, 0.15f + 0.02f * i, 0.5f * i, 0);
      MotionInfo info;
      info.name = "swing_" + std::to_string(i);
      info.label = "class_" + std::to_string(i % 3);
      info.source_fps = body.fps;
      info.source_frames = body.num_frames;
      db_.Add(info, AnalyzeMotion(body, options_));
    }
    // A variant of motion 0 (the same frames): never a neighbour of
    // swing_0, nor swing_0 of it.
    MotionInfo variant = db_.info(0);
    variant.name = "swing_0#copy";
    db_.Add(variant, db_.motion(0));
    ASSERT_TRUE(db_.BuildIndex().ok());
    clip_.match_mode = MatchMode::kClip;
  }

  // Brute force: clip DTW of a against b, per query frame (SearchExhaustive
  // in kClip mode, written from core/ddtw.h).
  float ClipDistance(int a, int b) const {
    const MotionView q = db_.motion(a), c = db_.motion(b);
    DtwOptions dtw;
    dtw.warp_penalty = clip_.match.frame_warp_penalty;
    DtwScratch scratch;
    return DtwDistance(SeqView{q.features.data(), q.num_frames, q.dims},
                       SeqView{c.features.data(), c.num_frames, c.dims}, dtw,
                       &scratch, std::numeric_limits<float>::infinity(),
                       nullptr) /
           q.num_frames;
  }

  DatabaseOptions options_;
  Database db_{options_};
  SearchOptions clip_;
};

TEST_F(HubDatabaseTest, ExhaustiveRadiiAreTheMeanDtwToTheNearestOthers) {
  NeighbourRadiusOptions o;
  o.k = 3;
  o.search = clip_;
  o.search.method = SearchMethod::kExhaustive;
  StatusOr<std::vector<float>> radii = ComputeNeighbourRadii(db_, o);
  ASSERT_TRUE(radii.ok()) << radii.status().ToString();
  ASSERT_EQ(radii->size(), 2u * db_.num_motions());
  for (int a = 0; a < db_.num_motions(); ++a) {
    SCOPED_TRACE(db_.info(a).name);
    std::vector<float> d;
    for (int b = 0; b < db_.num_motions(); ++b) {
      // Not itself, and not its own file's variants (0 and 8 are one file).
      if (VariantBase(db_.info(b).name) == VariantBase(db_.info(a).name)) {
        continue;
      }
      d.push_back(ClipDistance(a, b));
    }
    std::sort(d.begin(), d.end());
    const float want = (d[0] + d[1] + d[2]) / 3;
    EXPECT_NEAR((*radii)[2 * a], want, 1e-5f * want);
    EXPECT_EQ((*radii)[2 * a + 1], (*radii)[2 * a]);  // one unit
    EXPECT_GT((*radii)[2 * a], 0.0f);  // the identical variant is excluded
  }
  // The same whatever the threads.
  o.threads = 3;
  StatusOr<std::vector<float>> again = ComputeNeighbourRadii(db_, o);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *radii);
}

// Brute force of the two-level radii from core/two_level_matcher.h, without
// the search: every motion but a's own file and its variants is a candidate
// (nine short clips: the tree and the sketches reach them all), matched as a
// clip (their lengths are within clip_max_ratio of each other), with no
// abandoning (the options' default). The level-2 radius is the mean of the k
// best two-level distances; the frame radius re-ranks the head (HeadSize of the
// candidates, the best by level 2) by the frame corridor along each level-1
// path, and is the mean of the k best of those.
TEST_F(HubDatabaseTest, TwoLevelRadiiAreTheHeadsAndLevelTwosDistances) {
  NeighbourRadiusOptions o;
  o.k = 2;
  StatusOr<std::vector<float>> radii = ComputeNeighbourRadii(db_, o);
  ASSERT_TRUE(radii.ok()) << radii.status().ToString();
  const SearchOptions& so = o.search;
  auto view_of = [&](int id) {
    const MotionView m = db_.motion(id);
    return IntervalsOf(m, 0, m.num_intervals());
  };
  auto mean_of_best = [](std::vector<float> d, int k) {
    std::sort(d.begin(), d.end());
    double sum = 0;
    for (int i = 0; i < k; ++i) sum += d[i];
    return static_cast<float>(sum / k);
  };
  for (int a = 0; a < db_.num_motions(); ++a) {
    SCOPED_TRACE(db_.info(a).name);
    const IntervalView q = view_of(a);
    TwoLevelScratch scratch;
    TwoLevelOptions level2 = so.match;
    level2.open_begin_end = false;  // clips
    TwoLevelOptions corridor = level2;
    corridor.level2 = Level2::kCorridor;
    corridor.w_d = so.refine_w_d;
    std::vector<std::pair<float, int>> by_level2;  // (distance, motion)
    for (int b = 0; b < db_.num_motions(); ++b) {
      if (VariantBase(db_.info(b).name) == VariantBase(db_.info(a).name)) {
        continue;
      }
      ASSERT_TRUE(
          so.MatchesAsClip(db_.motion(a).num_frames, db_.motion(b).num_frames));
      by_level2.emplace_back(
          MatchTwoLevel(q, view_of(b), level2, &scratch).distance, b);
    }
    std::sort(by_level2.begin(), by_level2.end());
    std::vector<float> level2_best, head;
    for (const auto& [d, b] : by_level2) level2_best.push_back(d);
    const int head_size = std::min<int>(
        std::max(so.HeadSize(static_cast<int>(by_level2.size())), o.k),
        static_cast<int>(by_level2.size()));
    for (int h = 0; h < head_size; ++h) {
      head.push_back(
          MatchTwoLevel(q, view_of(by_level2[h].second), corridor, &scratch)
              .distance);
    }
    EXPECT_FLOAT_EQ((*radii)[2 * a], mean_of_best(head, o.k));
    EXPECT_FLOAT_EQ((*radii)[2 * a + 1], mean_of_best(level2_best, o.k));
    // The two measure different things here.
    EXPECT_NE((*radii)[2 * a], (*radii)[2 * a + 1]);
  }
}

TEST_F(HubDatabaseTest, RadiiAreCheckedAndDroppedByAdd) {
  EXPECT_FALSE(db_.has_neighbour_radii());
  std::vector<float> radii(2 * db_.num_motions(), 0.1f);
  EXPECT_EQ(db_.SetNeighbourRadii(std::vector<float>(3, 0.1f)).code(),
            Status::Code::kInvalidArgument);
  for (float bad :
       {-0.1f, std::nanf(""), std::numeric_limits<float>::infinity()}) {
    std::vector<float> r = radii;
    r[5] = bad;
    EXPECT_EQ(db_.SetNeighbourRadii(r).code(), Status::Code::kInvalidArgument);
    EXPECT_FALSE(db_.has_neighbour_radii());
  }
  ASSERT_TRUE(db_.SetNeighbourRadii(radii).ok());
  EXPECT_TRUE(db_.has_neighbour_radii());
  EXPECT_EQ(db_.frame_radius(3), 0.1f);
  db_.Add(db_.info(1), db_.motion(1));  // the neighbourhoods changed
  EXPECT_FALSE(db_.has_neighbour_radii());
}

// Radii set by hand, very different from motion to motion; every search
// must return exactly the plain distances of the hits, each scored by
// HubScore with the radius of its unit, in score order, the best top_k of
// all motions.
class HubSearchTest : public HubDatabaseTest {
 protected:
  void SetUp() override {
    HubDatabaseTest::SetUp();
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(0.0f, 0.3f);
    radii_.resize(2 * db_.num_motions());
    for (float& r : radii_) r = u(rng);
  }

  // `plain` holds every motion's hit without the correction (top_k = all);
  // returns them re-scored with the radius of `slot` (0 frame, 1 level 2)
  // and sorted, the first top_k.
  std::vector<Hit> ByHand(std::vector<Hit> plain, float weight, int slot,
                          int top_k) const {
    for (Hit& h : plain) {
      h.score = HubScore(h.distance, weight * radii_[2 * h.motion + slot]);
    }
    std::sort(plain.begin(), plain.end(), HitBefore);
    if (static_cast<int>(plain.size()) > top_k) plain.resize(top_k);
    return plain;
  }

  void ExpectSame(const std::vector<Hit>& got, const std::vector<Hit>& want) {
    ASSERT_EQ(got.size(), want.size());
    for (size_t k = 0; k < got.size(); ++k) {
      SCOPED_TRACE(k);
      EXPECT_EQ(got[k].motion, want[k].motion);
      EXPECT_FLOAT_EQ(got[k].distance, want[k].distance);
      EXPECT_FLOAT_EQ(got[k].score, want[k].score);
    }
  }

  std::vector<float> radii_;
};

TEST_F(HubSearchTest, ExhaustiveRanksByTheCorrectedScore) {
  const int n = db_.num_motions();
  for (float weight : {0.5f, 1.0f, 3.0f}) {
    for (int q = 0; q < n; ++q) {
      SCOPED_TRACE(std::to_string(weight) + " query " + std::to_string(q));
      SearchOptions plain = clip_;
      plain.method = SearchMethod::kExhaustive;
      plain.top_k = n;
      plain.hub_weight = 0;
      plain.exclude_motions = {q};
      ASSERT_TRUE(db_.SetNeighbourRadii({}).ok());
      const std::vector<Hit> all = db_.Search(db_.motion(q), plain, nullptr);
      ASSERT_EQ(static_cast<int>(all.size()), n - 1);
      for (const Hit& h : all) {  // the plain search is the brute force
        EXPECT_NEAR(h.distance, ClipDistance(q, h.motion), 1e-5f * h.distance);
        EXPECT_EQ(h.score, h.distance);
      }
      SearchOptions hub = plain;
      hub.top_k = 3;
      hub.hub_weight = weight;
      ASSERT_TRUE(db_.SetNeighbourRadii(radii_).ok());
      ExpectSame(db_.Search(db_.motion(q), hub, nullptr),
                 ByHand(all, weight, 0, 3));
    }
  }
}

TEST_F(HubSearchTest, TwoLevelRanksByTheCorrectedScoreInBothUnits) {
  const int n = db_.num_motions();
  for (int refine : {0, n}) {  // level 2 alone; every candidate re-ranked
    for (int q = 0; q < n; ++q) {
      SCOPED_TRACE("refine " + std::to_string(refine) + " query " +
                   std::to_string(q));
      SearchOptions plain;
      plain.top_k = n;
      plain.refine_top = refine;
      plain.hub_weight = 0;
      plain.exclude_motions = {q};
      ASSERT_TRUE(db_.SetNeighbourRadii({}).ok());
      const std::vector<Hit> all = db_.Search(db_.motion(q), plain, nullptr);
      ASSERT_FALSE(all.empty());
      SearchOptions hub = plain;
      hub.top_k = 3;
      hub.hub_weight = 1;
      ASSERT_TRUE(db_.SetNeighbourRadii(radii_).ok());
      ExpectSame(db_.Search(db_.motion(q), hub, nullptr),
                 ByHand(all, 1, refine > 0 ? 0 : 1, 3));
    }
  }
}

TEST_F(HubSearchTest, AMotionAgainstItselfStillScoresZero) {
  ASSERT_TRUE(db_.SetNeighbourRadii(radii_).ok());
  for (SearchMethod method :
       {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
    SearchOptions o = clip_;
    o.method = method;
    const std::vector<Hit> hits = db_.Search(db_.motion(4), o, nullptr);
    ASSERT_FALSE(hits.empty());
    EXPECT_EQ(hits[0].motion, 4);
    EXPECT_EQ(hits[0].distance, 0.0f);
    EXPECT_EQ(hits[0].score, 0.0f);
  }
}

}  // namespace
}  // namespace kinematch
