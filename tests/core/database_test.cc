#include "core/database.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "core/ddtw.h"
#include "core/kmeans_tree.h"
#include "core/variants.h"
#include "tests/core/standing_body.h"

namespace kinematch {
namespace {

using ::kinematch::testing::SwingBody;

class DatabaseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (int i = 0; i < 8; ++i) {
      const BodyMotion body = SwingBody(150 + 20 * i, 30, 2.0f + 1.3f * i,
                                        0.15f + 0.04f * i, 0.5f * i);
      bodies_.push_back(body);
      MotionInfo info;
      info.name = "synthetic_" + std::to_string(i);
      info.label = "class_" + std::to_string(i % 4);
      info.source_fps = body.fps;
      info.source_frames = body.num_frames;
      db_.Add(info, AnalyzeMotion(body, options_));
    }
    ASSERT_TRUE(db_.BuildIndex().ok());
  }

  DatabaseOptions options_;
  Database db_{options_};
  std::vector<BodyMotion> bodies_;
};

TEST_F(DatabaseTest, ExhaustiveEqualsBruteForceSubsequenceDtw) {
  const AnalyzedMotion query =
      AnalyzeMotion(SwingBody(60, 30, 4.6f, 0.23f, 0.1f), options_);
  SearchOptions so;
  so.method = SearchMethod::kExhaustive;
  so.match_mode = MatchMode::kWindow;  // subsequence matching everywhere
  so.top_k = 8;
  const std::vector<Hit> hits = db_.Search(query, so, nullptr);

  // Oracle: every motion scanned without early abandoning, then sorted.
  DtwOptions dtw;
  dtw.warp_penalty = so.match.frame_warp_penalty;
  DtwScratch scratch;
  std::vector<std::pair<float, int>> expect;
  const SeqView q{query.seq.features.data(), query.seq.num_frames,
                  query.seq.dims};
  for (int id = 0; id < db_.num_motions(); ++id) {
    const MotionView m = db_.motion(id);
    const SubsequenceMatch s = BestSubsequence(
        q, SeqView{m.features.data(), m.num_frames, m.dims}, dtw, &scratch,
        std::numeric_limits<float>::infinity(), nullptr);
    expect.emplace_back(s.distance / q.length, id);
  }
  std::sort(expect.begin(), expect.end());
  ASSERT_EQ(hits.size(), expect.size());
  for (size_t k = 0; k < hits.size(); ++k) {
    EXPECT_EQ(hits[k].motion, expect[k].second) << "rank " << k;
    EXPECT_NEAR(hits[k].distance, expect[k].first, 1e-5);
  }
}

TEST_F(DatabaseTest, AStretchOfADatabaseMotionFindsItFirst) {
  for (SearchMethod method :
       {SearchMethod::kExhaustive, SearchMethod::kTwoLevel}) {
    for (int id : {1, 5, 6}) {
      SCOPED_TRACE(::testing::Message() << "method " << static_cast<int>(method)
                                        << " motion " << id);
      const BodyMotion part = CropBody(bodies_[id], 30, 120);
      SearchOptions so;
      so.method = method;
      so.match_mode = MatchMode::kWindow;  // a window, not the whole clip
      so.top_k = 3;
      SearchStats stats;
      const std::vector<Hit> hits =
          db_.Search(AnalyzeMotion(part, options_), so, &stats);
      ASSERT_FALSE(hits.empty());
      EXPECT_EQ(hits[0].motion, id);
      // The window is source frames [30, 120): exact for the frame-level
      // searches (exhaustive, and two-level's re-ranked head).
      EXPECT_NEAR(hits[0].start_frame, 30, 1);
      EXPECT_NEAR(hits[0].end_frame, 120, 1);
      EXPECT_GT(stats.cells, 0);
    }
  }
}

TEST_F(DatabaseTest, AbandoningKeepsTheHitsOfMatchingEveryCandidate) {
  // With top_k = 1000 nothing can abandon (fewer candidates than top_k), so
  // its head is the reference; top_k = 3 abandons against the 3rd best (and
  // the refine_top-th best at level 1) and must return that head's first 3.
  for (int id : {0, 2, 5, 7}) {
    SCOPED_TRACE(::testing::Message() << "motion " << id);
    const BodyMotion part = CropBody(bodies_[id], 20, 100);
    const AnalyzedMotion query = AnalyzeMotion(part, options_);
    // share 1: a head of every candidate (up to refine_max), not refine_top.
    for (const auto& [refine, share] :
         std::vector<std::pair<int, float>>{{0, 0.0f},
                                            {3, 0.0f},
                                            {5, 0.0f},
                                            {8, 0.0f},
                                            {1, 1.0f},
                                            {3, 1.0f}}) {
      SCOPED_TRACE(::testing::Message()
                   << "refine_top " << refine << " share " << share);
      SearchOptions so;
      so.refine_top = refine;
      so.refine_share = share;
      so.top_k = 1000;
      SearchStats all_stats;
      const std::vector<Hit> all = db_.Search(query, so, &all_stats);
      so.top_k = 3;
      SearchStats stats;
      const std::vector<Hit> top = db_.Search(query, so, &stats);
      ASSERT_EQ(top.size(), std::min<size_t>(3, all.size()));
      for (size_t k = 0; k < top.size(); ++k) {
        EXPECT_EQ(top[k].motion, all[k].motion);
        EXPECT_EQ(top[k].distance, all[k].distance);
        EXPECT_EQ(top[k].start_frame, all[k].start_frame);
        EXPECT_EQ(top[k].end_frame, all[k].end_frame);
      }
      EXPECT_LE(stats.cells, all_stats.cells);
    }
  }
}

// The head's size: refine_top, grown to ceil(refine_share x candidates),
// at most refine_max (hand-computed cases).
TEST(SearchOptions, HeadSizeGrowsWithTheCandidatesBetweenTopAndMax) {
  SearchOptions o;
  o.refine_top = 6;
  o.refine_max = 25;
  o.refine_share = 0.05f;
  EXPECT_EQ(o.HeadSize(0), 6);
  EXPECT_EQ(o.HeadSize(88), 6);    // ceil(4.4) = 5 < 6
  EXPECT_EQ(o.HeadSize(121), 7);   // ceil(6.05)
  EXPECT_EQ(o.HeadSize(228), 12);  // ceil(11.4)
  EXPECT_EQ(o.HeadSize(543), 25);  // ceil(27.15), capped
  o.refine_share = 0;
  EXPECT_EQ(o.HeadSize(543), 6);
  o.refine_share = 0.05f;
  o.refine_top = 0;  // no head at all
  EXPECT_EQ(o.HeadSize(543), 0);
  o.refine_top = 30;  // refine_max below refine_top: refine_top
  EXPECT_EQ(o.HeadSize(543), 30);
  EXPECT_EQ(SearchOptions::Live().HeadSize(10000),
            SearchOptions::Live().refine_top);
}

// The short route: short_route, grown to ceil(short_route_share x the clips
// sketched); the short-clip ratio: short_clip_ratio, x sqrt(clips /
// short_scale_clips) past that many clips, at most x 2 (hand-computed).
TEST(SearchOptions, ShortRouteAndRatioGrowWithTheClipsSketched) {
  SearchOptions o;
  o.short_route = 0;
  o.short_route_share = 0.01f;
  EXPECT_EQ(o.ShortRoute(0), 0u);
  EXPECT_EQ(o.ShortRoute(50), 1u);       // ceil(0.5)
  EXPECT_EQ(o.ShortRoute(8450), 85u);    // ceil(84.5)
  EXPECT_EQ(o.ShortRoute(68650), 687u);  // ceil(686.5)
  o.short_route = 100;                   // at least short_route
  EXPECT_EQ(o.ShortRoute(8450), 100u);
  EXPECT_EQ(o.ShortRoute(68650), 687u);
  o.short_route_share = 0;  // exactly short_route
  EXPECT_EQ(o.ShortRoute(68650), 100u);

  o.short_clip_ratio = 0.1f;
  o.short_scale_clips = 10000;
  const double r = 0.1f;
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(0), r);
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(8400), r);
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(10000), r);
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(22500), 1.5 * r);  // sqrt(2.25)
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(40000), 2 * r);    // sqrt(4)
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(68663), 2 * r);    // sqrt(6.87), capped
  o.short_scale_clips = 0;                             // fixed
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(68663), r);
  o.short_scale_clips = 10000;
  o.short_clip_ratio = 0;  // off stays off
  EXPECT_DOUBLE_EQ(o.ShortClipRatio(68663), 0.0);
  EXPECT_DOUBLE_EQ(SearchOptions::Live().ShortClipRatio(68663), 0.0);

  o.short_route_share = -1;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("short_route_share"), std::string::npos) << error;
  o.short_route_share = 0;
  o.short_scale_clips = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("short_scale_clips"), std::string::npos) << error;
}

// A grown head re-ranks a prefix of level 2's order, so it ranks exactly as
// the fixed head of the same size (refine_share 0, refine_top = that size),
// and its size is HeadSize of the candidates found (computed here by hand).
TEST_F(DatabaseTest, AGrownHeadRanksAsTheFixedHeadOfItsSize) {
  bool grew = false;
  for (int id : {0, 3, 6}) {
    const AnalyzedMotion query =
        AnalyzeMotion(CropBody(bodies_[id], 10, 110), options_);
    for (float share : {0.3f, 0.6f, 1.0f}) {
      SCOPED_TRACE(::testing::Message()
                   << "motion " << id << " share " << share);
      SearchOptions grown;
      grown.top_k = 4;
      grown.refine_top = 1;
      grown.refine_max = 6;
      grown.refine_share = share;
      SearchStats gs;
      const std::vector<Hit> got = db_.Search(query, grown, &gs);
      const int want_head = std::min(
          6, std::max(
                 1, static_cast<int>(std::ceil(share * gs.candidate_motions))));
      EXPECT_EQ(gs.refined, std::min(want_head, gs.candidate_motions));
      grew = grew || gs.refined > 1;
      SearchOptions fixed = grown;
      fixed.refine_share = 0;
      fixed.refine_top = gs.refined;
      SearchStats fs;
      const std::vector<Hit> want = db_.Search(query, fixed, &fs);
      EXPECT_EQ(fs.refined, gs.refined);
      ASSERT_EQ(got.size(), want.size());
      for (size_t k = 0; k < got.size(); ++k) {
        EXPECT_EQ(got[k].motion, want[k].motion) << "rank " << k;
        EXPECT_EQ(got[k].distance, want[k].distance) << "rank " << k;
        EXPECT_EQ(got[k].start_frame, want[k].start_frame) << "rank " << k;
        EXPECT_EQ(got[k].end_frame, want[k].end_frame) << "rank " << k;
      }
      EXPECT_EQ(gs.cells, fs.cells);
    }
  }
  EXPECT_TRUE(grew) << "no query's head grew past refine_top";
}

// The candidate stage's options: an adaptive budget whose ratio admits
// every branch equals the fixed max_leaves search; one that admits none is
// the min_leaves search; probing with the query's interval means as well
// finds a superset of the candidates (the same probes and more).
TEST_F(DatabaseTest, CandidateStageOptionsAgainstTheFixedSearch) {
  for (int id : {1, 4, 6}) {
    SCOPED_TRACE(::testing::Message() << "motion " << id);
    const BodyMotion part = CropBody(bodies_[id], 30, 120);
    const AnalyzedMotion query = AnalyzeMotion(part, options_);
    auto run = [&](const SearchOptions& so, SearchStats* st) {
      return db_.Search(query, so, st);
    };
    auto same = [](const std::vector<Hit>& a, const std::vector<Hit>& b) {
      if (a.size() != b.size()) return false;
      for (size_t k = 0; k < a.size(); ++k) {
        if (a[k].motion != b[k].motion || a[k].distance != b[k].distance) {
          return false;
        }
      }
      return true;
    };
    for (int leaves : {1, 2, 4}) {
      SearchOptions fixed;
      fixed.max_leaves = leaves;
      SearchStats fixed_stats;
      const std::vector<Hit> want = run(fixed, &fixed_stats);
      SearchOptions wide = fixed;
      wide.min_leaves = 1;
      wide.leaf_ratio = 1e6f;  // every branch is within the ratio
      SearchStats wide_stats;
      EXPECT_TRUE(same(run(wide, &wide_stats), want)) << leaves;
      EXPECT_EQ(wide_stats.candidate_segments, fixed_stats.candidate_segments);
      SearchOptions at_min;
      at_min.max_leaves = 4;
      at_min.min_leaves = leaves;
      at_min.leaf_ratio = 1e-6f;  // none is: min_leaves exactly
      SearchStats min_stats;
      EXPECT_TRUE(same(run(at_min, &min_stats), want)) << leaves;
      EXPECT_EQ(min_stats.candidate_segments, fixed_stats.candidate_segments);
      SearchOptions probes = fixed;
      probes.probe_intervals = true;
      SearchStats probe_stats;
      run(probes, &probe_stats);
      EXPECT_GE(probe_stats.candidate_motions, fixed_stats.candidate_motions);
      EXPECT_GT(probe_stats.candidate_segments, fixed_stats.candidate_segments);
    }
  }
}

TEST_F(DatabaseTest, ExcludeNameSkipsThatMotion) {
  const MotionView query = db_.motion(2);
  for (SearchMethod method :
       {SearchMethod::kExhaustive, SearchMethod::kTwoLevel}) {
    SearchOptions so;
    so.method = method;
    so.exclude_motions = {2};
    for (const Hit& h : db_.Search(query, so, nullptr)) {
      EXPECT_NE(h.motion, 2);
    }
  }
}

TEST_F(DatabaseTest, MotionsOfFileAreTheNameAndItsHashSuffixesOnly) {
  // Copies of motion 2 under its name, two variant names and two names that
  // only share a prefix; all would rank first against motion 2 itself, so
  // only the excluded ids are missing from the hits.
  Database db(options_);
  const char* names[] = {"walk", "walk#mirror", "walk#speed0.8", "walkway",
                         "wal"};
  for (const char* name : names) {
    MotionInfo info;
    info.name = name;
    db.Add(info, db_.motion(2));
  }
  db.Add(MotionInfo{"other", "", 30, 0}, db_.motion(5));
  ASSERT_TRUE(db.BuildIndex().ok());
  for (SearchMethod method :
       {SearchMethod::kExhaustive, SearchMethod::kTwoLevel}) {
    for (bool variants : {false, true}) {
      SearchOptions so;
      so.method = method;
      so.exclude_motions = MotionsOfFile(db, "walk", variants);
      const std::vector<int> want =
          variants ? std::vector<int>{0, 1, 2} : std::vector<int>{0};
      EXPECT_EQ(so.exclude_motions, want);
      std::set<std::string> got;
      for (const Hit& h : db.Search(db_.motion(2), so, nullptr)) {
        got.insert(db.info(h.motion).name);
      }
      EXPECT_FALSE(got.count("walk"));
      EXPECT_EQ(got.count("walk#mirror") == 0, variants);
      EXPECT_EQ(got.count("walk#speed0.8") == 0, variants);
      EXPECT_TRUE(got.count("walkway")) << EnumName(method);
      EXPECT_TRUE(got.count("wal")) << EnumName(method);
    }
  }
}

TEST_F(DatabaseTest, EverySegmentFindsItselfInItsLeaf) {
  // Candidates contain the brute-force nearest segment (itself, distance 0)
  // at one leaf per query segment: the level the search relies on.
  std::vector<int> found;
  int global = 0;
  for (int id = 0; id < db_.num_motions(); ++id) {
    const MotionView m = db_.motion(id);
    for (size_t s = 0; s < m.segments.size(); ++s, ++global) {
      found.clear();
      db_.tree()->Search(m.segment_descriptors.data() + s * m.dims, 1, &found,
                         nullptr);
      EXPECT_NE(std::find(found.begin(), found.end(), global), found.end())
          << "motion " << id << " segment " << s;
    }
  }
  EXPECT_EQ(global, db_.total_segments());
}

TEST_F(DatabaseTest, MotionsAreViewsOfTheAnalysisAndCanBeAddedBack) {
  // Each stored motion's arrays equal its analysis; adding a motion's own
  // view back (its rows live in the columns that grow) copies it whole.
  for (int id : {0, 3, 7}) {
    const AnalyzedMotion a = AnalyzeMotion(bodies_[id], options_);
    const MotionView v = db_.motion(id);
    ASSERT_EQ(v.num_frames, a.seq.num_frames);
    EXPECT_TRUE(std::equal(v.features.begin(), v.features.end(),
                           a.seq.features.begin(), a.seq.features.end()));
    ASSERT_EQ(v.num_intervals(), a.num_intervals());
    for (int i = 0; i < v.num_intervals(); ++i) {
      EXPECT_EQ(v.intervals[i].start, a.intervals[i].start);
      EXPECT_EQ(v.intervals[i].end, a.intervals[i].end);
    }
    EXPECT_TRUE(std::equal(v.interval_samples.begin(), v.interval_samples.end(),
                           a.interval_samples.begin(),
                           a.interval_samples.end()));
    EXPECT_TRUE(
        std::equal(v.segment_descriptors.begin(), v.segment_descriptors.end(),
                   a.segment_descriptors.begin(), a.segment_descriptors.end()));
  }
  const int before = db_.num_motions();
  const int64_t frames = db_.total_frames();
  for (int k = 0; k < 20; ++k) {  // enough appends to reallocate the columns
    const int id = db_.Add(db_.info(k % before), db_.motion(k % before));
    const AnalyzedMotion a = AnalyzeMotion(bodies_[k % before], options_);
    const MotionView v = db_.motion(id);
    ASSERT_TRUE(std::equal(v.features.begin(), v.features.end(),
                           a.seq.features.begin(), a.seq.features.end()))
        << "copy " << k;
    ASSERT_EQ(v.num_segments(), static_cast<int>(a.segments.size()));
  }
  EXPECT_EQ(db_.num_motions(), before + 20);
  EXPECT_GT(db_.total_frames(), frames);
  EXPECT_EQ(db_.total_units(), db_.total_segments());
  EXPECT_TRUE(db_.BuildIndex().ok());
}

TEST_F(DatabaseTest, IntervalDerivativesAreKeptByAddAndComputedOnRequest) {
  // Built by Add: every motion's derivatives, equal to DerivativeTransform
  // of its interval means.
  ASSERT_TRUE(db_.has_interval_derivs());
  for (int id = 0; id < db_.num_motions(); ++id) {
    const MotionView v = db_.motion(id);
    std::vector<float> want;
    DerivativeTransform(
        SeqView{v.interval_means.data(), v.num_intervals(), v.dims}, &want);
    ASSERT_EQ(v.interval_derivs.size(), want.size()) << id;
    EXPECT_TRUE(std::equal(want.begin(), want.end(), v.interval_derivs.begin()))
        << id;
  }
  // Over borrowed columns (as an index file loads): none until asked for,
  // then the same rows; searches give the same hits either way.
  std::vector<MotionInfo> infos;
  std::vector<MotionExtent> extents;
  for (int id = 0; id < db_.num_motions(); ++id) {
    infos.push_back(db_.info(id));
    extents.push_back(db_.extent(id));
  }
  StatusOr<std::unique_ptr<Database>> borrowed =
      Database::FromColumns(options_, infos, extents, db_.columns(), nullptr);
  ASSERT_TRUE(borrowed.ok()) << borrowed.status().ToString();
  Database& b = **borrowed;
  ASSERT_TRUE(b.BuildIndex().ok());
  EXPECT_FALSE(b.has_interval_derivs());
  EXPECT_TRUE(b.motion(2).interval_derivs.empty());
  SearchOptions o;
  const AnalyzedMotion analysed = AnalyzeMotion(bodies_[5], options_);
  const MotionView query = ViewOf(analysed);
  auto same_hits = [&](const std::vector<Hit>& x, const std::vector<Hit>& y) {
    ASSERT_EQ(x.size(), y.size());
    for (size_t k = 0; k < x.size(); ++k) {
      EXPECT_EQ(x[k].motion, y[k].motion);
      EXPECT_EQ(x[k].distance, y[k].distance);
      EXPECT_EQ(x[k].start_frame, y[k].start_frame);
    }
  };
  const std::vector<Hit> kept = db_.Search(query, o, nullptr, nullptr);
  ASSERT_FALSE(kept.empty());
  same_hits(b.Search(query, o, nullptr, nullptr), kept);
  b.ComputeIntervalDerivatives();
  ASSERT_TRUE(b.has_interval_derivs());
  const MotionView bv = b.motion(6), dv = db_.motion(6);
  EXPECT_TRUE(std::equal(bv.interval_derivs.begin(), bv.interval_derivs.end(),
                         dv.interval_derivs.begin(), dv.interval_derivs.end()));
  same_hits(b.Search(query, o, nullptr, nullptr), kept);
  // Add keeps them up from there.
  const int id = b.Add(db_.info(1), db_.motion(1));
  EXPECT_TRUE(b.has_interval_derivs());
  const MotionView added = b.motion(id), one = db_.motion(1);
  EXPECT_TRUE(
      std::equal(added.interval_derivs.begin(), added.interval_derivs.end(),
                 one.interval_derivs.begin(), one.interval_derivs.end()));
}

TEST(DatabaseOptions, RejectsBadValues) {
  DatabaseOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error));
  o.segmenter.range = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_EQ(error.rfind("segmenter: ", 0), 0u) << error;
  o = DatabaseOptions();
  o.segmenter.sigma_floor = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = DatabaseOptions();
  o.tree.leaf_size = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_EQ(error.rfind("tree: ", 0), 0u) << error;
  o = DatabaseOptions();
  o.tree.branching = 1;
  EXPECT_FALSE(o.IsValid(&error));
  SearchOptions s;
  EXPECT_TRUE(s.IsValid(&error));
  s.top_k = 0;
  EXPECT_FALSE(s.IsValid(&error));
  s.top_k = 10;
  s.match.frame_warp_penalty = -1;
  EXPECT_FALSE(s.IsValid(&error));
  s.match.frame_warp_penalty = 0.2f;
  s.refine_top = -1;
  EXPECT_FALSE(s.IsValid(&error));
}

TEST_F(DatabaseTest, AReusedScratchGivesTheHitsOfAFreshSearch) {
  // One scratch across queries, methods and option sets (and a second,
  // smaller database) must return what a search with no scratch returns:
  // nothing of one search may leak into the next.
  SearchScratch scratch;
  std::vector<Hit> reused;
  Database small(options_);
  for (int i = 0; i < 3; ++i) {
    MotionInfo info;
    info.name = "small_" + std::to_string(i);
    info.source_fps = bodies_[i].fps;
    info.source_frames = bodies_[i].num_frames;
    small.Add(info, AnalyzeMotion(bodies_[i], options_));
  }
  ASSERT_TRUE(small.BuildIndex().ok());
  int compared = 0;
  for (int id : {0, 3, 6, 1}) {
    const BodyMotion part = CropBody(bodies_[id], 10, 80);
    const AnalyzedMotion query = AnalyzeMotion(part, options_);
    for (SearchMethod method :
         {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
      for (int variant = 0; variant < 4; ++variant) {
        SearchOptions so;
        so.method = method;
        so.top_k = 1 + variant * 2;
        so.max_candidates = variant == 1 ? 2 : 0;
        so.refine_top = variant == 2 ? 0 : 6;
        so.match_intervals = variant != 3;
        if (variant == 2) so.exclude_motions = {id};
        for (const Database* db : {&db_, &small}) {
          SearchStats fresh_stats, reused_stats;
          const std::vector<Hit> fresh =
              db->Search(ViewOf(query), so, nullptr, &fresh_stats);
          db->Search(ViewOf(query), so, &scratch, &reused_stats, &reused);
          ASSERT_EQ(fresh.size(), reused.size());
          for (size_t k = 0; k < fresh.size(); ++k) {
            EXPECT_EQ(fresh[k].motion, reused[k].motion);
            EXPECT_EQ(fresh[k].distance, reused[k].distance);
            EXPECT_EQ(fresh[k].start_frame, reused[k].start_frame);
            EXPECT_EQ(fresh[k].end_frame, reused[k].end_frame);
          }
          EXPECT_EQ(fresh_stats.cells, reused_stats.cells);
          EXPECT_EQ(fresh_stats.candidate_motions,
                    reused_stats.candidate_motions);
          ++compared;
        }
      }
    }
  }
  EXPECT_EQ(compared, 4 * 2 * 4 * 2);
}

TEST_F(DatabaseTest, SetTreeRefusesATreeThatDoesNotFitTheUnits) {
  const int d = options_.normalize.dims();
  const int units = db_.total_units();
  std::vector<float> points(static_cast<size_t>(units + 1) * d, 0.5f);
  for (size_t k = 0; k < points.size(); ++k) points[k] += 0.001f * (k % 97);
  auto too_many = std::make_unique<KMeansTree>();
  ASSERT_TRUE(
      too_many->Build(points.data(), units + 1, d, KMeansTreeOptions(), nullptr)
          .ok());
  Status s = db_.SetTree(std::move(too_many));
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.ToString().find("tree holds " + std::to_string(units + 1)),
            std::string::npos)
      << s.ToString();
  auto wrong_dims = std::make_unique<KMeansTree>();
  ASSERT_TRUE(
      wrong_dims
          ->Build(points.data(), units, d - 1, KMeansTreeOptions(), nullptr)
          .ok());
  s = db_.SetTree(std::move(wrong_dims));
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.ToString().find("floats"), std::string::npos) << s.ToString();
  EXPECT_FALSE(db_.SetTree(nullptr).ok());
  // The database kept its own tree, and a fitting one is taken.
  ASSERT_TRUE(db_.has_index());
  EXPECT_EQ(db_.tree()->num_points(), units);
  const float* desc = db_.columns().segment_descriptors.data();
  auto fits = std::make_unique<KMeansTree>();
  ASSERT_TRUE(fits->Build(desc, units, d, KMeansTreeOptions(), nullptr).ok());
  EXPECT_TRUE(db_.SetTree(std::move(fits)).ok());
}

// Database::tree_row_owners / tree_row_ranges: row r of the tree is unit
// permutation()[r], so its copies hold that unit's motion (unit_owner) and
// its segment's frame range, for the tree BuildIndex built, for a tree
// installed by SetTree (another permutation), and none once Add drops the
// tree.
TEST_F(DatabaseTest, TreeRowsHoldEachRowsUnitInLeafOrder) {
  auto expect_rows = [&](const char* what) {
    const Span<int> perm = db_.tree()->permutation();
    ASSERT_EQ(db_.tree_row_owners().size(), perm.size()) << what;
    ASSERT_EQ(db_.tree_row_ranges().size(), perm.size()) << what;
    int moved = 0;
    for (size_t r = 0; r < perm.size(); ++r) {
      const int g = perm[r];
      moved += g != static_cast<int>(r);
      EXPECT_EQ(db_.tree_row_owners()[r], db_.unit_owner(g)) << what << r;
      EXPECT_EQ(db_.tree_row_ranges()[r].start, db_.columns().segments[g].start)
          << what << r;
      EXPECT_EQ(db_.tree_row_ranges()[r].end, db_.columns().segments[g].end)
          << what << r;
    }
    EXPECT_GT(moved, static_cast<int>(perm.size()) / 2) << what;
  };
  expect_rows("built ");
  const int d = options_.normalize.dims();
  const int units = db_.total_units();
  KMeansTreeOptions other;
  other.branching = 3;
  auto tree = std::make_unique<KMeansTree>();
  ASSERT_TRUE(tree->Build(db_.columns().segment_descriptors.data(), units, d,
                          other, nullptr)
                  .ok());
  ASSERT_TRUE(db_.SetTree(std::move(tree)).ok());
  expect_rows("set ");
  MotionInfo info;
  info.name = "one_more";
  info.label = "class_0";
  info.source_fps = bodies_[0].fps;
  info.source_frames = bodies_[0].num_frames;
  db_.Add(info, AnalyzeMotion(bodies_[0], options_));
  EXPECT_FALSE(db_.has_index());
  EXPECT_TRUE(db_.tree_row_owners().empty());
  EXPECT_TRUE(db_.tree_row_ranges().empty());
}

// This thread's CPU time, seconds: the clock AnalysisTimes reads.
double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

// Every field of two fitted arcs, bit for bit.
void ExpectSameArc(const ArcFeature& a, const ArcFeature& b) {
  EXPECT_TRUE(a.normal == b.normal);
  EXPECT_TRUE(a.u == b.u);
  EXPECT_TRUE(a.v == b.v);
  EXPECT_TRUE(a.center == b.center);
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.sphere_radius, b.sphere_radius);
  EXPECT_TRUE(a.p_start == b.p_start);
  EXPECT_TRUE(a.p_end == b.p_end);
  EXPECT_EQ(a.theta_start, b.theta_start);
  EXPECT_EQ(a.theta_end, b.theta_end);
  EXPECT_EQ(a.rms_error, b.rms_error);
  EXPECT_EQ(a.knot_frames, b.knot_frames);
  EXPECT_EQ(a.knot_thetas, b.knot_thetas);
}

void ExpectSameRanges(const std::vector<FrameRange>& a,
                      const std::vector<FrameRange>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].start, b[i].start) << i;
    EXPECT_EQ(a[i].end, b[i].end) << i;
  }
}

TEST_F(DatabaseTest, TimedAnalysisIsTheAnalysis) {
  const AnalyzedMotion plain = AnalyzeMotion(bodies_[4], options_);
  AnalysisTimes times;
  const double before = ThreadCpuSeconds();
  const AnalyzedMotion timed = AnalyzeMotion(bodies_[4], options_, &times);
  const double spent = ThreadCpuSeconds() - before;
  // Timing changes nothing: every field of the analysis is the same.
  EXPECT_EQ(timed.seq.fps, plain.seq.fps);
  EXPECT_EQ(timed.seq.num_frames, plain.seq.num_frames);
  EXPECT_EQ(timed.seq.dims, plain.seq.dims);
  EXPECT_EQ(timed.seq.num_tracks, plain.seq.num_tracks);
  EXPECT_EQ(timed.seq.body_size, plain.seq.body_size);
  EXPECT_EQ(timed.seq.features, plain.seq.features);
  EXPECT_EQ(timed.seq.tracks, plain.seq.tracks);
  EXPECT_EQ(timed.seq.source_fps, plain.seq.source_fps);
  ASSERT_EQ(timed.intervals.size(), plain.intervals.size());
  ASSERT_FALSE(plain.intervals.empty());
  for (size_t i = 0; i < plain.intervals.size(); ++i) {
    SCOPED_TRACE("interval " + std::to_string(i));
    EXPECT_EQ(timed.intervals[i].start, plain.intervals[i].start);
    EXPECT_EQ(timed.intervals[i].end, plain.intervals[i].end);
    ASSERT_EQ(timed.intervals[i].arcs.size(), plain.intervals[i].arcs.size());
    for (size_t t = 0; t < plain.intervals[i].arcs.size(); ++t) {
      ExpectSameArc(timed.intervals[i].arcs[t], plain.intervals[i].arcs[t]);
    }
  }
  ExpectSameRanges(timed.segments, plain.segments);
  ExpectSameRanges(timed.interval_ranges, plain.interval_ranges);
  EXPECT_EQ(timed.interval_means, plain.interval_means);
  EXPECT_EQ(timed.interval_samples, plain.interval_samples);
  EXPECT_EQ(timed.segment_descriptors, plain.segment_descriptors);

  // The steps split this thread's CPU time in the call: each is a part of
  // it (>= 0), and together they are at most what the whole call took (the
  // clock read around it; 1e-9 s allows for the rounding of the sums).
  auto sum = [](const AnalysisTimes& t) {
    return t.normalize + t.ki + t.gaussian + t.summaries;
  };
  EXPECT_GE(times.normalize, 0);
  EXPECT_GE(times.ki, 0);
  EXPECT_GE(times.gaussian, 0);
  EXPECT_GE(times.summaries, 0);
  EXPECT_LE(sum(times), spent + 1e-9);
  // Kinetic intervals (Ceres fits) cost something measurable on 230 frames.
  EXPECT_GT(sum(times), 0);
  // A second call adds to the same struct: every step grows, and by no more
  // than that call took.
  AnalysisTimes total = times;
  const double again_start = ThreadCpuSeconds();
  AnalyzeMotion(bodies_[4], options_, &total);
  const double again = ThreadCpuSeconds() - again_start;
  EXPECT_GE(total.normalize, times.normalize);
  EXPECT_GE(total.ki, times.ki);
  EXPECT_GE(total.gaussian, times.gaussian);
  EXPECT_GE(total.summaries, times.summaries);
  EXPECT_LE(sum(total) - sum(times), again + 1e-9);
  // Add sums field by field.
  AnalysisTimes twice = times;
  twice.Add(times);
  EXPECT_DOUBLE_EQ(twice.normalize, 2 * times.normalize);
  EXPECT_DOUBLE_EQ(twice.ki, 2 * times.ki);
  EXPECT_DOUBLE_EQ(twice.gaussian, 2 * times.gaussian);
  EXPECT_DOUBLE_EQ(twice.summaries, 2 * times.summaries);
}

TEST(SearchOptions, IsValidChecksEveryField) {
  std::string error;
  ASSERT_TRUE(SearchOptions().IsValid(&error)) << error;
  ASSERT_TRUE(SearchOptions::Live().IsValid(&error)) << error;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  static constexpr float inf = std::numeric_limits<float>::infinity();
  std::vector<std::pair<const char*, void (*)(SearchOptions*)>> bad = {
      {"top_k 0", [](SearchOptions* o) { o->top_k = 0; }},
      {"max_leaves 0", [](SearchOptions* o) { o->max_leaves = 0; }},
      {"max_candidates -1", [](SearchOptions* o) { o->max_candidates = -1; }},
      {"refine_top -1", [](SearchOptions* o) { o->refine_top = -1; }},
      {"refine_max -1", [](SearchOptions* o) { o->refine_max = -1; }},
      {"refine_share -1", [](SearchOptions* o) { o->refine_share = -1; }},
      {"sketch_share -1", [](SearchOptions* o) { o->sketch_share = -1; }},
      {"refine_share nan",
       [](SearchOptions* o) {
         o->refine_share = std::numeric_limits<float>::quiet_NaN();
       }},
      {"refine_w_d -1", [](SearchOptions* o) { o->refine_w_d = -1; }},
      {"leaf_ratio -1", [](SearchOptions* o) { o->leaf_ratio = -1; }},
      {"leaf_ratio nan",
       [](SearchOptions* o) {
         o->leaf_ratio = std::numeric_limits<float>::quiet_NaN();
       }},
      {"min_leaves > max_leaves",
       [](SearchOptions* o) {
         o->leaf_ratio = 1.5f;
         o->min_leaves = o->max_leaves + 1;
       }},
      {"method 7",
       [](SearchOptions* o) { o->method = static_cast<SearchMethod>(7); }},
      {"value_weight -5", [](SearchOptions* o) { o->match.value_weight = -5; }},
      {"w_d -1", [](SearchOptions* o) { o->match.w_d = -1; }},
      {"w_i inf", [](SearchOptions* o) { o->match.w_i = inf; }},
      {"interval_warp_penalty -1",
       [](SearchOptions* o) { o->match.interval_warp_penalty = -1; }},
      {"frame_warp_penalty inf",
       [](SearchOptions* o) { o->match.frame_warp_penalty = inf; }},
      {"corridor_margin -1",
       [](SearchOptions* o) { o->match.corridor_margin = -1; }},
      {"corridor_intervals -1",
       [](SearchOptions* o) { o->match.corridor_intervals = -1; }},
      {"max_samples -1", [](SearchOptions* o) { o->match.max_samples = -1; }},
      {"level2 9",
       [](SearchOptions* o) { o->match.level2 = static_cast<Level2>(9); }},
      {"joint weight -1",
       [](SearchOptions* o) {
         o->match.joint_weights = {1, -1};
       }},
      {"exclude_motions out of order",
       [](SearchOptions* o) {
         o->exclude_motions = {3, 1};
       }},
      {"exclude_motions repeated",
       [](SearchOptions* o) {
         o->exclude_motions = {2, 2};
       }},
      {"exclude_motions -1",
       [](SearchOptions* o) { o->exclude_motions = {-1}; }},
  };
  for (const auto& [what, spoil] : bad) {
    SearchOptions o;
    spoil(&o);
    error.clear();
    EXPECT_FALSE(o.IsValid(&error)) << what;
    EXPECT_FALSE(error.empty()) << what;
  }
  SearchOptions o;
  o.match.value_weight = nan;
  EXPECT_FALSE(o.IsValid(&error));
}

TEST(BoundedTopK, KeepsTheKSmallestAndBoundsByTheKth) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0, 100);
  BoundedTopK top;
  for (int k : {1, 3, 10}) {
    top.Reset(k);
    std::vector<float> all;
    for (int i = 0; i < 50; ++i) {
      EXPECT_EQ(top.full(), i >= k);
      if (i < k) {
        EXPECT_EQ(top.Bound(), std::numeric_limits<float>::infinity());
      } else {
        std::vector<float> sorted = all;
        std::sort(sorted.begin(), sorted.end());
        EXPECT_EQ(top.Bound(), sorted[k - 1]) << "k " << k << " after " << i;
      }
      const float v = u(rng);
      all.push_back(v);
      top.Offer(v);
    }
  }
}

}  // namespace
}  // namespace kinematch
