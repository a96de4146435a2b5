// tests/core/search_candidates_test.cc: Database::Search with kept
// candidates (SearchCandidates) against the oracle of a fresh search of the
// same query and options, on real HDM05 windows: a reused collection gives
// the fresh search's hits, bit for bit, while computing fewer cells (the
// sketch route is not run again), and any difference in the query or in an
// option that collects candidates collects them again.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "adapters/joint_map.h"
#include "core/analysis.h"
#include "core/database.h"
#include "core/search.h"
#include "core/variants.h"
#include "tests/core/real_body.h"

namespace kinematch {
namespace {

using testing::LoadBody;

const char* const kFiles[] = {
    "hdm05/train/1/HDM_bd_depositFloorR_001_120.amc",
    "hdm05/train/11/HDM_bd_throwBasketball_001_120.amc",
    "hdm05/train/3/HDM_bd_grabHighR_002_120.amc",
    "hdm05/train/4/HDM_bd_hopBothLegs1hops_002_120.amc",
    "hdm05/train/6/HDM_bk_kickLFront1Reps_012_120.amc",
    "hdm05/train/10/HDM_bk_squat1Reps_013_120.amc",
};

class SearchCandidatesTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    DatabaseOptions options;
    options.tree.leaf_size = 4;
    db_ = new Database(options);
    for (const char* path : kFiles) {
      const BodyMotion body = LoadBody(path);
      ASSERT_GT(body.num_frames, 0) << path;
      bodies_.push_back(body);
      // Takes of several lengths, so that kAuto matches some as clips and
      // some as windows.
      testing::AddTakeAndVariants(db_, path, body, 0.6, 1.6, options);
    }
    ASSERT_TRUE(db_->BuildIndex().ok());
    ASSERT_NE(db_->sketch_bound(), nullptr);
  }
  static void TearDownTestSuite() {
    delete db_;
    db_ = nullptr;
    bodies_.clear();
  }
  // Windows of 0.5-1.5 s of every file, analysed as the database's motions.
  static std::vector<AnalyzedMotion> Windows() {
    std::vector<AnalyzedMotion> out;
    for (const BodyMotion& body : bodies_) {
      for (const double seconds : {0.5, 0.9, 1.5}) {
        const int len = static_cast<int>(seconds * body.fps);
        for (int a = 0; a + len <= body.num_frames; a += len) {
          out.push_back(
              AnalyzeMotion(CropBody(body, a, a + len), db_->options()));
        }
      }
    }
    return out;
  }
  static void ExpectSameHits(const std::vector<Hit>& got,
                             const std::vector<Hit>& want,
                             const std::string& what) {
    ASSERT_EQ(got.size(), want.size()) << what;
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].motion, want[i].motion) << what << " " << i;
      EXPECT_EQ(got[i].start_frame, want[i].start_frame) << what << " " << i;
      EXPECT_EQ(got[i].end_frame, want[i].end_frame) << what << " " << i;
      EXPECT_EQ(std::memcmp(&got[i].distance, &want[i].distance, 4), 0)
          << what << " " << i;
      EXPECT_EQ(std::memcmp(&got[i].score, &want[i].score, 4), 0)
          << what << " " << i;
      EXPECT_EQ(std::memcmp(&got[i].confidence, &want[i].confidence, 4), 0)
          << what << " " << i;
    }
  }
  // A fresh search: its own scratch, no candidates.
  static std::vector<Hit> Fresh(const MotionView& q, const SearchOptions& o,
                                SearchStats* stats) {
    SearchScratch scratch;
    std::vector<Hit> hits;
    db_->Search(q, o, &scratch, stats, &hits);
    return hits;
  }
  static Database* db_;
  static std::vector<BodyMotion> bodies_;
};
Database* SearchCandidatesTest::db_ = nullptr;
std::vector<BodyMotion> SearchCandidatesTest::bodies_;

// The live clip answer's pair (stream/live_matcher.cc): whole takes under
// kAuto with a fixed sketch route, at warp 0.01 and top 5, then the same
// window at warp 0.2 and 16 deep; and the offline defaults (hubs, the short
// route) at two depths, heads and penalties.
struct Pair {
  const char* name;
  SearchOptions first, second;
};
std::vector<Pair> Pairs() {
  std::vector<Pair> out;
  SearchOptions live = SearchOptions::Live();
  live.match_mode = MatchMode::kAuto;
  live.sketch_candidates = 6;
  live.sketch_share = 0;
  SearchOptions clip = live;
  clip.match.frame_warp_penalty = 0.01f;
  SearchOptions rescore = live;
  rescore.top_k = 16;
  out.push_back({"live", clip, rescore});
  SearchOptions offline;
  SearchOptions deeper = offline;
  deeper.top_k = 20;
  deeper.refine_top = 2;
  deeper.match.frame_warp_penalty = 0.3f;
  deeper.min_confidence = 0.5f;
  out.push_back({"offline", offline, deeper});
  return out;
}

TEST_F(SearchCandidatesTest, ReusedCandidatesGiveTheFreshSearchsHits) {
  const std::vector<AnalyzedMotion> windows = Windows();
  ASSERT_GT(windows.size(), 20u);
  int reused = 0;
  for (const Pair& p : Pairs()) {
    ASSERT_TRUE(p.first.SameCandidates(p.second)) << p.name;
    SearchScratch scratch;
    SearchCandidates candidates;
    for (size_t w = 0; w < windows.size(); ++w) {
      const MotionView q = ViewOf(windows[w]);
      const std::string what =
          std::string(p.name) + " window " + std::to_string(w);
      SearchStats first_stats, fresh_first_stats;
      // A running total from the caller's earlier searches (LiveMatcher
      // keeps one SearchStats over all of them).
      first_stats.candidate_segments = 1000;
      std::vector<Hit> first;
      db_->Search(q, p.first, &scratch, &first_stats, &first, &candidates);
      ExpectSameHits(first, Fresh(q, p.first, &fresh_first_stats), what);
      EXPECT_EQ(first_stats.cells, fresh_first_stats.cells) << what;
      ASSERT_TRUE(candidates.valid()) << what;
      EXPECT_EQ(candidates.order().size(), candidates.regions().size());
      EXPECT_EQ(static_cast<int>(candidates.order().size()),
                first_stats.candidate_motions)
          << what;
      // The second search adds to the first's stats, as a caller that keeps
      // one SearchStats over its searches (LiveMatcher) has them: the
      // segments it adds are the fresh search's, not the running total.
      SearchStats second_stats = first_stats, fresh_stats;
      std::vector<Hit> second;
      db_->Search(q, p.second, &scratch, &second_stats, &second, &candidates);
      ExpectSameHits(second, Fresh(q, p.second, &fresh_stats), what);
      EXPECT_EQ(second_stats.candidate_motions, fresh_stats.candidate_motions)
          << what;
      EXPECT_EQ(
          second_stats.candidate_segments - first_stats.candidate_segments,
          fresh_stats.candidate_segments)
          << what;
      second_stats.cells -= first_stats.cells;
      // Not collected again: the sketch route's cells (kSketchFrames per
      // clip sketched) are missing where it ran.
      EXPECT_LE(second_stats.cells, fresh_stats.cells) << what;
      reused += second_stats.cells < fresh_stats.cells;
    }
  }
  EXPECT_GT(reused, static_cast<int>(windows.size()));
}

TEST_F(SearchCandidatesTest, AnotherQueryOrOptionCollectsAgain) {
  const std::vector<AnalyzedMotion> windows = Windows();
  const Pair live = Pairs()[0];
  SearchScratch scratch;
  int checked = 0;
  for (size_t w = 0; w + 1 < windows.size(); w += 3) {
    const MotionView q = ViewOf(windows[w]);
    // One feature float one ulp away, and then another window.
    AnalyzedMotion nudged = windows[w];
    nudged.seq.features[nudged.seq.features.size() / 2] = std::nextafter(
        nudged.seq.features[nudged.seq.features.size() / 2], 1e9f);
    SearchOptions wider = live.second;
    wider.clip_max_ratio = 2.0f;  // another split of clips and windows
    SearchOptions fewer = live.second;
    fewer.max_leaves = 2;
    struct Case {
      MotionView q;
      const SearchOptions* o;
    } cases[] = {{ViewOf(nudged), &live.second},
                 {ViewOf(windows[w + 1]), &live.second},
                 {q, &wider},
                 {q, &fewer}};
    for (const Case& c : cases) {
      SearchCandidates candidates;
      std::vector<Hit> first, second;
      db_->Search(q, live.first, &scratch, nullptr, &first, &candidates);
      ASSERT_TRUE(candidates.valid());
      SearchStats stats, fresh_stats;
      db_->Search(c.q, *c.o, &scratch, &stats, &second, &candidates);
      const std::string what = "window " + std::to_string(w);
      ExpectSameHits(second, Fresh(c.q, *c.o, &fresh_stats), what);
      EXPECT_EQ(stats.cells, fresh_stats.cells) << what;  // collected again
      // ... and kept: the same search once more reuses them.
      SearchStats again;
      std::vector<Hit> third;
      db_->Search(c.q, *c.o, &scratch, &again, &third, &candidates);
      ExpectSameHits(third, second, what);
      EXPECT_LE(again.cells, stats.cells) << what;
      ++checked;
    }
  }
  EXPECT_GT(checked, 20);
  // An exhaustive search keeps none; Clear() drops them.
  SearchCandidates candidates;
  std::vector<Hit> hits;
  db_->Search(ViewOf(windows[0]), live.first, &scratch, nullptr, &hits,
              &candidates);
  EXPECT_TRUE(candidates.valid());
  candidates.Clear();
  EXPECT_FALSE(candidates.valid());
  db_->Search(ViewOf(windows[0]), live.first, &scratch, nullptr, &hits,
              &candidates);
  SearchOptions exhaustive = live.first;
  exhaustive.method = SearchMethod::kExhaustive;
  db_->Search(ViewOf(windows[0]), exhaustive, &scratch, nullptr, &hits,
              &candidates);
  EXPECT_FALSE(candidates.valid());
}

// Which options collect candidates: each changed alone (hand-listed from
// CollectCandidates, OrderByVotes and AddSketchCandidates).
// SearchOptions::match_threads: the hits of 2 and 3 matching threads are
// one thread's, bit for bit (the oracle: a fresh one-thread search), for
// the offline defaults (hubs, a re-ranked head, short clips), a deep search
// with every short clip scored, and the live preset; one scratch (and its
// helpers) kept over all the searches of a thread count.
TEST_F(SearchCandidatesTest, MatchThreadsGiveOneThreadsHits) {
  const std::vector<AnalyzedMotion> windows = Windows();
  SearchOptions offline;
  SearchOptions deep = offline;
  deep.top_k = 30;
  deep.short_clip_ratio = 0.5f;
  deep.short_clip_max = 0;
  deep.hub_weight = 0;
  SearchOptions live = SearchOptions::Live();
  live.match_mode = MatchMode::kAuto;
  int searches = 0;
  for (const SearchOptions& base : {offline, deep, live}) {
    for (int threads : {2, 3}) {
      SearchOptions o = base;
      o.match_threads = threads;
      std::string error;
      ASSERT_TRUE(o.IsValid(&error)) << error;
      // The helpers serving before the first search (a search uses those
      // serving when it starts).
      SearchScratch scratch;
      scratch.match_lanes = std::make_unique<MatchLanes>();
      scratch.match_lanes->Start(threads - 1);
      for (int i = 0; i < 20000 && scratch.match_lanes->helpers() < threads - 1;
           ++i) {
        std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
      ASSERT_EQ(scratch.match_lanes->helpers(), threads - 1);
      for (size_t w = 0; w < windows.size(); ++w) {
        const MotionView q = ViewOf(windows[w]);
        const std::string what =
            std::to_string(threads) + " threads, window " + std::to_string(w);
        SearchStats stats, one_stats;
        std::vector<Hit> hits;
        db_->Search(q, o, &scratch, &stats, &hits);
        ExpectSameHits(hits, Fresh(q, base, &one_stats), what);
        EXPECT_EQ(stats.candidate_motions, one_stats.candidate_motions) << what;
        EXPECT_EQ(stats.refined, one_stats.refined) << what;
        EXPECT_EQ(stats.short_clips, one_stats.short_clips) << what;
        ++searches;
      }
      EXPECT_EQ(scratch.match_lanes->helpers(), threads - 1);
    }
  }
  EXPECT_GT(searches, 100);
  SearchOptions bad;
  std::string error;
  bad.match_threads = 0;
  EXPECT_FALSE(bad.IsValid(&error));
  bad.match_threads = 65;
  EXPECT_FALSE(bad.IsValid(&error));
}

TEST(SearchOptionsSameCandidates, NamesWhatCollectsCandidates) {
  const SearchOptions base;
  auto differs = [&](auto&& change) {
    SearchOptions o = base;
    change(o);
    return !base.SameCandidates(o) && !o.SameCandidates(base);
  };
  EXPECT_TRUE(base.SameCandidates(base));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.max_leaves = 3; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.min_leaves = 2; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.leaf_ratio = 0.5f; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.probe_intervals = true; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.max_candidates = 7; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.sketch_candidates = 3; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.sketch_share = 0.1f; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.sketch_max = 9; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.sketch_read_max = 9; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.sketch_dtw = true; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.short_clip_ratio = 0.3f; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.short_route = 4; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.short_route_share = 0; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.short_scale_clips = 5; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.exclude_motions = {1}; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.exclude_label = "x"; }));
  EXPECT_TRUE(
      differs([](SearchOptions& o) { o.match_mode = MatchMode::kClip; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.clip_max_ratio = 2; }));
  EXPECT_TRUE(differs([](SearchOptions& o) { o.hub_weight = 0; }));
  EXPECT_TRUE(
      differs([](SearchOptions& o) { o.method = SearchMethod::kExhaustive; }));
  // How they are matched does not.
  SearchOptions o = base;
  o.top_k = 3;
  o.refine_top = 1;
  o.refine_max = 4;
  o.refine_share = 0;
  o.refine_w_d = 1;
  o.short_clip_max = 2;
  o.min_confidence = 0.4f;
  o.match.frame_warp_penalty = 0.7f;
  o.match.w_i = 0.5f;
  EXPECT_TRUE(base.SameCandidates(o));
  // The sketch DTW reads the frame warp penalty.
  SearchOptions dtw = base;
  dtw.sketch_dtw = true;
  SearchOptions dtw_warp = dtw;
  dtw_warp.match.frame_warp_penalty = 0.7f;
  EXPECT_FALSE(dtw.SameCandidates(dtw_warp));
}

}  // namespace
}  // namespace kinematch
