// tests/core/clip_sketch_test.cc: clip sketches (core/clip_sketch.h) and the
// sketch route of the candidate stage (SearchOptions::sketch_candidates).
//
// Oracles: hand-computed bucket means and distances; the sketch DTW
// (SketchDtwDistance) hand-computed on small grids, never below frame DTW
// (DtwDistance, exhaustive search's clip match) on the rows expanded to
// frames, and ranking real clips by that DTW at least as well as the linear
// sketch distance does (pairwise order against exhaustive search); a search
// whose tree visits one leaf but whose sketch route takes every clip ranks
// exactly as a search whose tree visits every leaf (both then match every
// motion); the route's cost is one cell per sketch frame of every motion
// matched as a clip, counted by hand.
#include "core/clip_sketch.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "adapters/joint_map.h"
#include "core/database.h"
#include "core/ddtw.h"
#include "core/search.h"
#include "core/variants.h"
#include "tests/core/real_body.h"

namespace kinematch {
namespace {

using ::kinematch::testing::LoadBody;

TEST(ClipSketch, RowsAreTheMeansOfEqualSpans) {
  // 16 frames of (f, 2f): row k averages frames 2k and 2k + 1.
  std::vector<float> frames;
  for (int f = 0; f < 16; ++f) {
    frames.push_back(static_cast<float>(f));
    frames.push_back(2.0f * f);
  }
  std::vector<float> out(kSketchFrames * 2);
  ClipSketch(SeqView{frames.data(), 16, 2}, out.data());
  for (int k = 0; k < kSketchFrames; ++k) {
    EXPECT_FLOAT_EQ(out[2 * k], 2 * k + 0.5f) << k;
    EXPECT_FLOAT_EQ(out[2 * k + 1], 4 * k + 1.0f) << k;
  }
  // 3 frames, fewer than the rows: every row is one of them, in order.
  const float three[] = {1.0f, 5.0f, 9.0f};
  std::vector<float> short_out(kSketchFrames);
  ClipSketch(SeqView{three, 3, 1}, short_out.data());
  EXPECT_EQ(short_out.front(), 1.0f);
  EXPECT_EQ(short_out.back(), 9.0f);
  for (int k = 1; k < kSketchFrames; ++k) {
    EXPECT_GE(short_out[k], short_out[k - 1]);
    EXPECT_TRUE(short_out[k] == 1.0f || short_out[k] == 5.0f ||
                short_out[k] == 9.0f);
  }
}

TEST(ClipSketch, DistanceIsTheMeanSquaredRowDistance) {
  const int d = 3;
  std::vector<float> a(kSketchFrames * d, 0.0f), b(kSketchFrames * d, 0.0f);
  EXPECT_EQ(SketchDistance(a.data(), b.data(), d), 0.0f);
  b[0] = 2.0f;                        // row 0: 4
  b[d * (kSketchFrames - 1)] = 1.0f;  // last row: 1
  EXPECT_FLOAT_EQ(SketchDistance(a.data(), b.data(), d), 5.0f / kSketchFrames);
}

// Each of the kSketchFrames rows of `rows` (dims floats each) repeated
// `per_row` times: the frames a sketch stands for.
std::vector<float> Expand(const std::vector<float>& rows, int dims,
                          int per_row) {
  std::vector<float> frames;
  for (int k = 0; k < kSketchFrames; ++k) {
    for (int r = 0; r < per_row; ++r) {
      frames.insert(frames.end(), rows.begin() + k * dims,
                    rows.begin() + (k + 1) * dims);
    }
  }
  return frames;
}

// Exhaustive search's clip match of two frame sequences: DTW with the warp
// penalty on every non-diagonal step, per query frame.
float FrameClipDistance(const std::vector<float>& query, int n,
                        const std::vector<float>& clip, int m, int dims,
                        float penalty) {
  DtwOptions o;
  o.warp_penalty = penalty;
  DtwScratch scratch;
  return DtwDistance(SeqView{query.data(), n, dims},
                     SeqView{clip.data(), m, dims}, o, &scratch,
                     std::numeric_limits<float>::infinity(), nullptr) /
         n;
}

TEST(SketchDtw, AtTheQuerysLengthTheDiagonalIsTheLinearDistance) {
  // Query rows all 0, clip rows 0..7 (dims 2): every cell of column b costs
  // the same, so any detour from the diagonal adds cells and penalties.
  const int d = 2;
  std::vector<float> q(kSketchFrames * d, 0.0f), c(kSketchFrames * d);
  for (int k = 0; k < kSketchFrames * d; ++k) c[k] = 0.25f * k;
  for (int frames : {8, 80, 123}) {
    EXPECT_NEAR(SketchDtwDistance(q.data(), frames, c.data(), frames, d, 0.1f,
                                  std::numeric_limits<float>::infinity()),
                SketchDistance(q.data(), c.data(), d), 1e-5)
        << frames;
  }
}

TEST(SketchDtw, AShortClipWarpsAsFrameDtwLetsIt) {
  // Query of 80 frames: rows 0-3 at 0, rows 4-7 at 1; clip of 8 frames: row
  // 0 at 0, rows 1-7 at 1 (u = 10 query frames a row, v = 1). Laid
  // linearly, rows 1-3 differ: 3 / 8. The sketch DTW holds clip row 0
  // through query rows 0-3 (three upward steps, 10 p each), then runs
  // clip rows 1-7 over query rows 4-7 (4 diagonal steps, 3 leftward,
  // 1 p each), every cell 0: 5 diagonals (start included) x 9 p + 30 p +
  // 3 p = 78 p, per query frame 78 x 0.1 / 80. Frame DTW on the expanded
  // frames pays only the 72 held frames: 7.2 / 80.
  const std::vector<float> q = {0, 0, 0, 0, 1, 1, 1, 1};
  const std::vector<float> c = {0, 1, 1, 1, 1, 1, 1, 1};
  const float p = 0.1f;
  EXPECT_FLOAT_EQ(SketchDistance(q.data(), c.data(), 1), 3.0f / 8);
  const float sketch_dtw = SketchDtwDistance(
      q.data(), 80, c.data(), 8, 1, p, std::numeric_limits<float>::infinity());
  EXPECT_NEAR(sketch_dtw, 78 * p / 80, 1e-6);
  const float frames =
      FrameClipDistance(Expand(q, 1, 10), 80, Expand(c, 1, 1), 8, 1, p);
  EXPECT_NEAR(frames, 72 * p / 80, 1e-6);
  // Abandoning: +inf below the result, the result at or above it.
  int rows = 0;
  EXPECT_EQ(SketchDtwDistance(q.data(), 80, c.data(), 8, 1, p,
                              sketch_dtw * 0.99f, &rows),
            std::numeric_limits<float>::infinity());
  EXPECT_GE(rows, 1);
  EXPECT_LE(rows, kSketchFrames);
  EXPECT_NEAR(SketchDtwDistance(q.data(), 80, c.data(), 8, 1, p,
                                sketch_dtw * 1.01f, &rows),
              sketch_dtw, 1e-6);
  EXPECT_EQ(rows, kSketchFrames);
}

TEST(SketchDtw, IsTheCostOfAFramePathOnTheExpandedRows) {
  // Every path of the sketch DTW is a frame path through the expanded
  // rows costing exactly its steps' charges, so frame DTW (the cheapest
  // frame path) is never above it. Random rows, clips from 1/8 to 3x the
  // query's length, several penalties.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  const int d = 3;
  for (int trial = 0; trial < 60; ++trial) {
    std::vector<float> q(kSketchFrames * d), c(kSketchFrames * d);
    for (float& x : q) x = value(rng);
    for (float& x : c) x = value(rng);
    const int u = 2 + trial % 7;
    const int v = 1 + (trial * 5) % 20;
    const float p = 0.05f * (trial % 4);
    const int n = u * kSketchFrames, m = v * kSketchFrames;
    const float coarse = SketchDtwDistance(
        q.data(), n, c.data(), m, d, p, std::numeric_limits<float>::infinity());
    const float fine =
        FrameClipDistance(Expand(q, d, u), n, Expand(c, d, v), m, d, p);
    EXPECT_GE(coarse, fine - 1e-5) << trial;
    // It pays at least the |n - m| held frames and the rows' cells.
    EXPECT_GE(coarse, p * std::abs(n - m) / n - 1e-6) << trial;
  }
}

// Real HDM05 clips of several classes (one file each).
const char* const kClips[] = {
    "hdm05/train/1/HDM_bd_depositFloorR_001_120.amc",
    "hdm05/train/10/HDM_bd_squat1Reps_001_120.amc",
    "hdm05/train/11/HDM_bd_throwBasketball_001_120.amc",
    "hdm05/train/3/HDM_bd_grabHighR_002_120.amc",
    "hdm05/train/4/HDM_bd_hopBothLegs1hops_002_120.amc",
    "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc",
    "hdm05/train/6/HDM_bk_kickLFront1Reps_012_120.amc",
    "hdm05/train/8/HDM_bk_rotateArmsBothBackward1Reps_007_120.amc",
    "hdm05/train/3/HDM_bk_grabHighR_008_120.amc",
    "hdm05/train/4/HDM_bk_hopBothLegs1hops_013_120.amc",
};

class SketchRoute : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    DatabaseOptions options;
    options.tree.leaf_size = 4;  // several leaves over ten clips
    db_ = new Database(options);
    for (const char* path : kClips) {
      const BodyMotion body = LoadBody(path);
      ASSERT_GT(body.num_frames, 0) << path;
      MotionInfo info;
      info.name = path;
      info.source_fps = body.fps;
      info.source_frames = body.num_frames;
      db_->Add(info, AnalyzeMotion(body, options));
    }
    ASSERT_TRUE(db_->BuildIndex().ok());
  }
  static void TearDownTestSuite() {
    delete db_;
    db_ = nullptr;
  }
  // Options that show the route through the candidate set: clip matching,
  // query qid's own file excluded, one leaf, every candidate returned,
  // ranked by level 2 alone.
  static SearchOptions CandidateSetOptions(int qid) {
    SearchOptions o;
    o.match_mode = MatchMode::kClip;  // every other motion is a clip
    o.exclude_motions = MotionsOfFile(*db_, kClips[qid], false);
    o.max_leaves = 1;
    o.top_k = db_->num_motions();
    o.refine_top = 0;
    return o;
  }
  // The motions a search with `so` for motion qid returns.
  static std::set<int> Candidates(int qid, const SearchOptions& so) {
    std::set<int> ids;
    for (const Hit& h : db_->Search(db_->motion(qid), so, nullptr)) {
      ids.insert(h.motion);
    }
    return ids;
  }
  // What the tree alone finds for motion qid (the route off).
  static std::set<int> Voted(int qid) {
    SearchOptions o = CandidateSetOptions(qid);
    o.sketch_candidates = 0;
    return Candidates(qid, o);
  }
  // Every other motion by plain sketch distance to motion qid, closest
  // first.
  static std::vector<std::pair<float, int>> BySketch(int qid) {
    std::vector<std::pair<float, int>> order;
    for (int id = 0; id < db_->num_motions(); ++id) {
      if (id == qid) continue;
      order.emplace_back(SketchDistance(db_->sketch(qid), db_->sketch(id),
                                        db_->motion(qid).dims),
                         id);
    }
    std::sort(order.begin(), order.end());
    return order;
  }
  static Database* db_;
};
Database* SketchRoute::db_ = nullptr;

TEST_F(SketchRoute, BuildIndexSketchesEveryMotion) {
  ASSERT_EQ(db_->sketches().size(),
            static_cast<size_t>(db_->num_motions()) * db_->sketch_floats());
  std::vector<float> expected(db_->sketch_floats());
  for (int id = 0; id < db_->num_motions(); ++id) {
    const MotionView m = db_->motion(id);
    ClipSketch(SeqView{m.features.data(), m.num_frames, m.dims},
               expected.data());
    for (int j = 0; j < db_->sketch_floats(); ++j) {
      ASSERT_EQ(db_->sketch(id)[j], expected[j]) << id << " " << j;
    }
  }
}

TEST_F(SketchRoute, EveryClipByItsSketchRanksAsEveryLeafOfTheTree) {
  for (int qid = 0; qid < db_->num_motions(); ++qid) {
    SCOPED_TRACE(kClips[qid]);
    SearchOptions every_leaf;
    every_leaf.match_mode = MatchMode::kClip;
    every_leaf.exclude_motions = MotionsOfFile(*db_, kClips[qid], false);
    every_leaf.max_leaves = 1 << 20;
    every_leaf.sketch_candidates = 0;
    SearchOptions one_leaf = every_leaf;
    one_leaf.max_leaves = 1;
    one_leaf.sketch_candidates = db_->num_motions();
    SearchStats all_stats, one_stats;
    const std::vector<Hit> a =
        db_->Search(db_->motion(qid), every_leaf, &all_stats);
    const std::vector<Hit> b =
        db_->Search(db_->motion(qid), one_leaf, &one_stats);
    EXPECT_EQ(all_stats.candidate_motions, db_->num_motions() - 1);
    EXPECT_EQ(one_stats.candidate_motions, db_->num_motions() - 1);
    ASSERT_EQ(a.size(), b.size());
    for (size_t k = 0; k < a.size(); ++k) {
      EXPECT_EQ(a[k].motion, b[k].motion) << k;
      EXPECT_EQ(a[k].distance, b[k].distance) << k;
    }
  }
}

TEST_F(SketchRoute, CostsOneCellPerSketchFrameOfEachClip) {
  const MotionView q = db_->motion(1);
  SearchOptions o;  // auto: clips up to the query's length
  o.clip_max_ratio = 1.0f;
  o.exclude_motions = MotionsOfFile(*db_, kClips[1], false);
  o.max_leaves = 1 << 20;  // every motion voted: the route adds none
  int clips = 0;
  for (int id = 0; id < db_->num_motions(); ++id) {
    clips +=
        id != 1 && o.MatchesAsClip(q.num_frames, db_->motion(id).num_frames);
  }
  ASSERT_GT(clips, 0);
  ASSERT_LT(clips, db_->num_motions() - 1);  // some matched as windows
  SearchOptions off = o;
  off.sketch_candidates = 0;
  SearchStats with, without;
  const std::vector<Hit> a = db_->Search(q, o, &with);
  const std::vector<Hit> b = db_->Search(q, off, &without);
  EXPECT_EQ(with.cells - without.cells,
            static_cast<int64_t>(clips) * kSketchFrames);
  EXPECT_EQ(with.candidate_motions, without.candidate_motions);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k].motion, b[k].motion);
  // Window matching has no clips: no sketch cells.
  o.match_mode = off.match_mode = MatchMode::kWindow;
  SearchStats window_with, window_without;  // stats accumulate: fresh ones
  db_->Search(q, o, &window_with);
  db_->Search(q, off, &window_without);
  EXPECT_EQ(window_with.cells, window_without.cells);
}

// With radii, the route picks the clips of smallest hub-corrected sketch
// distance (HubScore with the frame radius), as hits are ranked; without
// them (or at hub weight 0) the plainly closest. Seen through the candidate
// set: one leaf, one sketch candidate, every candidate returned.
TEST_F(SketchRoute, WithRadiiTheRoutePicksByTheCorrectedSketchDistance) {
  constexpr int qid = 0;
  SearchOptions o = CandidateSetOptions(qid);
  auto candidates = [](const SearchOptions& so) { return Candidates(qid, so); };
  const std::set<int> voted = Voted(qid);
  // The other clips by plain sketch distance, those the tree missed.
  std::vector<std::pair<float, int>> by_sketch;
  for (const auto& entry : BySketch(qid)) {
    if (!voted.count(entry.second)) by_sketch.push_back(entry);
  }
  ASSERT_GE(by_sketch.size(), 2u) << "the tree found nearly every clip";
  const int nearest = by_sketch[0].second, last = by_sketch.back().second;
  // Radii that make the farthest the closest once corrected: its distance
  // halved below the nearest's.
  ASSERT_LT(by_sketch.back().first / 2, by_sketch[0].first)
      << "no radius can reorder these";
  std::vector<float> radii(2 * db_->num_motions(), 0.0f);
  radii[2 * last] = by_sketch.back().first;  // takes off the most: half
  o.sketch_candidates = 1;
  std::set<int> want = voted;
  want.insert(nearest);
  EXPECT_EQ(candidates(o), want);  // no radii: the plainly nearest
  ASSERT_TRUE(db_->SetNeighbourRadii(radii).ok());
  want = voted;
  want.insert(last);
  EXPECT_EQ(candidates(o), want);
  SearchOptions plain = o;
  plain.hub_weight = 0;
  want = voted;
  want.insert(nearest);
  EXPECT_EQ(candidates(plain), want);
  ASSERT_TRUE(db_->SetNeighbourRadii({}).ok());
}

// With a share, the route takes ceil(sketch_share x the clips sketched)
// of the closest by sketch where that is more than sketch_candidates (the
// order computed here by hand, no radii). Seen through the candidate set.
TEST_F(SketchRoute, TheRouteTakesAShareOfTheClipsWhereThatIsMore) {
  const int qid = 3;
  SearchOptions o = CandidateSetOptions(qid);
  const std::set<int> voted = Voted(qid);
  const std::vector<std::pair<float, int>> by_sketch = BySketch(qid);
  auto voted_and_closest = [&](size_t n) {
    std::set<int> want = voted;
    for (size_t k = 0; k < n && k < by_sketch.size(); ++k) {
      want.insert(by_sketch[k].second);
    }
    return want;
  };
  o.sketch_candidates = 1;
  o.sketch_share = 0;
  EXPECT_EQ(Candidates(qid, o), voted_and_closest(1));
  o.sketch_share = 0.5f;  // ceil(0.5 x 9) = 5 > 1
  const std::set<int> want = voted_and_closest(5);
  ASSERT_NE(want, voted_and_closest(1)) << "the share would add nothing";
  EXPECT_EQ(Candidates(qid, o), want);
  o.sketch_candidates = 7;  // more than the share: the count
  EXPECT_EQ(Candidates(qid, o), voted_and_closest(7));
  o.sketch_candidates = 0;  // the route is off whatever the share
  EXPECT_EQ(Candidates(qid, o), voted);
}

// sketch_max caps the share (never the count): ceil(0.5 x 9) = 5 capped at
// 3, and sketch_candidates above the cap still wins. The order by sketch
// is computed here by hand (BySketch).
TEST_F(SketchRoute, SketchMaxCapsTheShareNotTheCount) {
  const int qid = 3;
  SearchOptions o = CandidateSetOptions(qid);
  const std::set<int> voted = Voted(qid);
  const std::vector<std::pair<float, int>> by_sketch = BySketch(qid);
  auto voted_and_closest = [&](size_t n) {
    std::set<int> want = voted;
    for (size_t k = 0; k < n && k < by_sketch.size(); ++k) {
      want.insert(by_sketch[k].second);
    }
    return want;
  };
  o.sketch_candidates = 1;
  o.sketch_share = 0.5f;
  o.sketch_max = 0;  // no cap: the share, 5
  EXPECT_EQ(Candidates(qid, o), voted_and_closest(5));
  o.sketch_max = 3;
  const std::set<int> want = voted_and_closest(3);
  ASSERT_NE(want, voted_and_closest(5)) << "the cap would change nothing";
  EXPECT_EQ(Candidates(qid, o), want);
  o.sketch_candidates = 4;  // the count above the cap: the count
  EXPECT_EQ(Candidates(qid, o), voted_and_closest(4));
}

// Every other motion by sketch DTW to motion qid (as the route with
// sketch_dtw ranks them, no radii), closest first.
std::vector<std::pair<float, int>> BySketchDtw(const Database& db, int qid,
                                               float penalty) {
  std::vector<std::pair<float, int>> order;
  const MotionView q = db.motion(qid);
  for (int id = 0; id < db.num_motions(); ++id) {
    if (id == qid) continue;
    order.emplace_back(
        SketchDtwDistance(db.sketch(qid), q.num_frames, db.sketch(id),
                          db.motion(id).num_frames, q.dims, penalty,
                          std::numeric_limits<float>::infinity()),
        id);
  }
  std::sort(order.begin(), order.end());
  return order;
}

// With sketch_dtw, the route takes the clips closest by sketch DTW
// (computed here without abandoning), whatever it abandons on the way.
TEST_F(SketchRoute, WithSketchDtwTheRouteTakesTheClosestBySketchDtw) {
  for (int qid : {2, 3, 7}) {
    SCOPED_TRACE(kClips[qid]);
    SearchOptions o = CandidateSetOptions(qid);
    o.sketch_dtw = true;
    o.sketch_share = 0;
    const std::set<int> voted = Voted(qid);
    const std::vector<std::pair<float, int>> order =
        BySketchDtw(*db_, qid, o.match.frame_warp_penalty);
    for (int k : {1, 2, 4}) {
      o.sketch_candidates = k;
      std::set<int> want = voted;
      for (int j = 0; j < k; ++j) want.insert(order[j].second);
      EXPECT_EQ(Candidates(qid, o), want) << k;
    }
    // A share counts every clip sketched, those abandoned too: ceil(0.5 x
    // 9) = 5.
    o.sketch_candidates = 1;
    o.sketch_share = 0.5f;
    std::set<int> want = voted;
    for (int j = 0; j < 5; ++j) want.insert(order[j].second);
    EXPECT_EQ(Candidates(qid, o), want);
    // Database::SketchScores (what --diagnose ranks by) scores every clip.
    std::vector<float> query_sketch;
    std::vector<std::pair<float, int>> scores;
    db_->SketchScores(db_->motion(qid), o, &query_sketch, &scores);
    std::sort(scores.begin(), scores.end());
    ASSERT_EQ(scores.size(), order.size());
    for (size_t j = 0; j < order.size(); ++j) {
      EXPECT_EQ(scores[j].second, order[j].second) << j;
    }
  }
}

// The share of pairs (i, j) that `score` orders as `truth` does.
double Concordance(const std::vector<float>& score,
                   const std::vector<float>& truth) {
  int agree = 0, pairs = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    for (size_t j = i + 1; j < truth.size(); ++j) {
      if (truth[i] == truth[j]) continue;
      ++pairs;
      agree += (score[i] < score[j]) == (truth[i] < truth[j]);
    }
  }
  return pairs > 0 ? static_cast<double>(agree) / pairs : 1.0;
}

// Against exhaustive search's whole-clip DTW of real clips (every other
// clip matched as a clip), the sketch DTW orders the clips at least as
// well as the linear sketch distance, summed over the queries, and better
// on the clips at most half a query's length, where the linear rows are
// furthest from how frame DTW lays a clip.
TEST_F(SketchRoute, SketchDtwOrdersClipsAsExhaustiveSearchDoes) {
  double linear_all = 0, dtw_all = 0, linear_short = 0, dtw_short = 0;
  int short_queries = 0;
  for (int qid = 0; qid < db_->num_motions(); ++qid) {
    const MotionView q = db_->motion(qid);
    SearchOptions o;
    o.match_mode = MatchMode::kClip;
    o.hub_weight = 0;
    std::vector<float> truth, linear, dtw, truth_s, linear_s, dtw_s;
    for (int id = 0; id < db_->num_motions(); ++id) {
      if (id == qid) continue;
      const int m = db_->motion(id).num_frames;
      const float t = db_->ExhaustiveHit(q, id, o).distance;
      const float l = SketchDistance(db_->sketch(qid), db_->sketch(id), q.dims);
      const float w = SketchDtwDistance(
          db_->sketch(qid), q.num_frames, db_->sketch(id), m, q.dims,
          o.match.frame_warp_penalty, std::numeric_limits<float>::infinity());
      truth.push_back(t);
      linear.push_back(l);
      dtw.push_back(w);
      if (2 * m <= q.num_frames) {
        truth_s.push_back(t);
        linear_s.push_back(l);
        dtw_s.push_back(w);
      }
    }
    linear_all += Concordance(linear, truth);
    dtw_all += Concordance(dtw, truth);
    if (truth_s.size() >= 3) {
      ++short_queries;
      linear_short += Concordance(linear_s, truth_s);
      dtw_short += Concordance(dtw_s, truth_s);
    }
  }
  RecordProperty("linear", std::to_string(linear_all));
  RecordProperty("dtw", std::to_string(dtw_all));
  std::printf(
      "concordance over %d queries: linear %.3f, sketch DTW %.3f; "
      "short clips (%d queries): %.3f, %.3f\n",
      db_->num_motions(), linear_all / db_->num_motions(),
      dtw_all / db_->num_motions(), short_queries,
      linear_short / std::max(1, short_queries),
      dtw_short / std::max(1, short_queries));
  EXPECT_GE(dtw_all, linear_all);
  ASSERT_GT(short_queries, 0) << "no clip is half as long as another";
  EXPECT_GT(dtw_short, linear_short);
}

// short_clip_ratio: a candidate clip of at most that x the query's frames
// is scored by exhaustive search's clip DTW (the oracle: the exhaustive
// method, every frame) instead of level 2, and ranks among the re-ranked
// head by that score.
TEST_F(SketchRoute, ShortClipsAreScoredByExhaustiveClipDtw) {
  for (int qid : {2, 3, 7}) {
    SCOPED_TRACE(kClips[qid]);
    SearchOptions o;
    o.match_mode = MatchMode::kClip;
    o.exclude_motions = MotionsOfFile(*db_, kClips[qid], false);
    o.sketch_candidates = db_->num_motions();  // every clip a candidate
    o.hub_weight = 0;
    o.top_k = 4;
    o.refine_top = 2;
    o.refine_share = 0;
    const MotionView q = db_->motion(qid);
    SearchOptions exhaustive = o;
    exhaustive.method = SearchMethod::kExhaustive;
    // Every clip short: the two-level search returns exhaustive search's
    // hits, distances and order.
    o.short_clip_ratio = 100.0f;
    SearchStats stats;
    const std::vector<Hit> got = db_->Search(q, o, nullptr, &stats);
    const std::vector<Hit> want = db_->Search(q, exhaustive, nullptr);
    EXPECT_EQ(stats.short_clips,
              db_->num_motions() - static_cast<int>(o.exclude_motions.size()));
    ASSERT_EQ(got.size(), want.size());
    for (size_t k = 0; k < want.size(); ++k) {
      EXPECT_EQ(got[k].motion, want[k].motion) << k;
      EXPECT_NEAR(got[k].distance, want[k].distance, 1e-5 * want[k].distance)
          << k;
      EXPECT_EQ(got[k].start_frame, want[k].start_frame) << k;
      EXPECT_EQ(got[k].end_frame, want[k].end_frame) << k;
    }
    // Some clips short: each returned short clip carries its exhaustive
    // distance; hits are sorted by score; the short count is those clips.
    o.top_k = db_->num_motions();
    int median_frames = 0;
    {
      std::vector<int> frames;
      for (int id = 0; id < db_->num_motions(); ++id) {
        frames.push_back(db_->motion(id).num_frames);
      }
      std::nth_element(frames.begin(), frames.begin() + frames.size() / 2,
                       frames.end());
      median_frames = frames[frames.size() / 2];
    }
    // The query's frames as the search measures them: its intervals' span;
    // the ratio half a frame past the median clip, clear of rounding.
    const int qframes =
        q.intervals[q.num_intervals() - 1].end - q.intervals[0].start;
    o.short_clip_ratio = (median_frames + 0.5f) / qframes;
    const std::vector<Hit> mixed = db_->Search(q, o, nullptr, &stats);
    auto is_short = [&](int id) {
      return db_->motion(id).num_frames <= o.short_clip_ratio * qframes;
    };
    int shorts = 0;
    for (int id = 0; id < db_->num_motions(); ++id) {
      if (std::binary_search(o.exclude_motions.begin(), o.exclude_motions.end(),
                             id)) {
        continue;
      }
      shorts += is_short(id);
    }
    EXPECT_GT(shorts, 0);
    EXPECT_EQ(stats.short_clips, shorts);
    int seen_short = 0;
    for (const Hit& h : mixed) {
      if (!is_short(h.motion)) continue;
      ++seen_short;
      const Hit e = db_->ExhaustiveHit(q, h.motion, exhaustive);
      EXPECT_NEAR(h.distance, e.distance, 1e-5 * e.distance) << h.motion;
    }
    EXPECT_GT(seen_short, 0);
  }
}

// ShortClipEstimate by hand: a query of 4 rows of 5 frames (values 0, 0, 3,
// 3 in one dimension) against a clip whose sketch rows are 0 and 2 (four
// each): rows 0 and 1 hold a 0 row (cost 0), rows 2 and 3 a 2 row (cost 1
// each, 5 frames each), plus the 20 - 8 held frames' penalty.
TEST(ShortClipEstimate, HandComputed) {
  const std::vector<float> means = {0, 0, 3, 3};
  const std::vector<float> sketch = {0, 0, 0, 0, 2, 2, 2, 2};
  const float p = 0.1f;
  EXPECT_NEAR(ShortClipEstimate(means.data(), 4, 20, sketch.data(), 8, 1, p),
              (5 * 1.0 + 5 * 1.0 + p * 12) / 20, 1e-6);
  // PiecewiseMeans at kSketchFrames rows is ClipSketch.
  std::vector<float> frames(37 * 2);
  for (size_t i = 0; i < frames.size(); ++i) frames[i] = std::sin(0.3f * i);
  std::vector<float> a(kSketchFrames * 2), b(kSketchFrames * 2);
  ClipSketch(SeqView{frames.data(), 37, 2}, a.data());
  PiecewiseMeans(SeqView{frames.data(), 37, 2}, kSketchFrames, b.data());
  EXPECT_EQ(a, b);
}

// short_clip_max: of the short clips, only the cap's closest by
// ShortClipEstimate are scored (and then exactly).
TEST_F(SketchRoute, ShortClipMaxScoresTheClosestByEstimate) {
  const int qid = 3;
  SearchOptions o;
  o.match_mode = MatchMode::kClip;
  o.exclude_motions = MotionsOfFile(*db_, kClips[qid], false);
  o.sketch_candidates = db_->num_motions();
  o.hub_weight = 0;
  o.top_k = db_->num_motions();
  o.refine_top = 2;
  o.refine_share = 0;
  o.short_clip_ratio = 100.0f;  // every clip short
  o.short_clip_max = 3;
  const MotionView q = db_->motion(qid);
  std::vector<float> means(32 * q.dims);
  PiecewiseMeans(SeqView{q.features.data(), q.num_frames, q.dims}, 32,
                 means.data());
  std::vector<std::pair<float, int>> by_estimate;
  for (int id = 0; id < db_->num_motions(); ++id) {
    if (std::binary_search(o.exclude_motions.begin(), o.exclude_motions.end(),
                           id)) {
      continue;
    }
    by_estimate.emplace_back(
        ShortClipEstimate(means.data(), 32, q.num_frames, db_->sketch(id),
                          db_->motion(id).num_frames, q.dims,
                          o.match.frame_warp_penalty),
        id);
  }
  std::sort(by_estimate.begin(), by_estimate.end());
  std::set<int> want;
  for (int k = 0; k < 3; ++k) want.insert(by_estimate[k].second);
  SearchStats stats;
  const std::vector<Hit> hits = db_->Search(q, o, nullptr, &stats);
  EXPECT_EQ(stats.short_clips, 3);
  // Every clip skipped level 2, so the hits are the cap's clips, each with
  // its exhaustive distance.
  SearchOptions exhaustive = o;
  exhaustive.method = SearchMethod::kExhaustive;
  std::set<int> got;
  for (const Hit& h : hits) {
    got.insert(h.motion);
    const float e = db_->ExhaustiveHit(q, h.motion, exhaustive).distance;
    EXPECT_NEAR(h.distance, e, 1e-5 * e);
  }
  EXPECT_EQ(got, want);
}

// short_route: past the route's own keep, the closest short clips by the
// route's sketch distance join the candidates too (ranked here by level 2:
// no head, so none is set aside).
TEST_F(SketchRoute, ShortRouteAddsTheClosestShortClipsBySketch) {
  for (int qid : {2, 3, 7}) {
    SCOPED_TRACE(kClips[qid]);
    SearchOptions o = CandidateSetOptions(qid);
    o.sketch_candidates = 1;
    o.sketch_share = 0;
    const MotionView q = db_->motion(qid);
    const int qframes =
        q.intervals[q.num_intervals() - 1].end - q.intervals[0].start;
    // Short: the clips no longer than the median clip.
    std::vector<int> frames;
    for (int id = 0; id < db_->num_motions(); ++id) {
      frames.push_back(db_->motion(id).num_frames);
    }
    std::nth_element(frames.begin(), frames.begin() + frames.size() / 2,
                     frames.end());
    o.short_clip_ratio = (frames[frames.size() / 2] + 0.5f) / qframes;
    const std::vector<std::pair<float, int>> order = BySketch(qid);
    for (int n : {1, 2}) {
      o.short_route = n;
      std::set<int> want = Voted(qid);
      want.insert(order[0].second);  // the route's keep of 1
      int added = 0;
      for (size_t k = 1; k < order.size() && added < n; ++k) {
        if (db_->motion(order[k].second).num_frames <=
            o.short_clip_ratio * qframes) {
          want.insert(order[k].second);
          ++added;
        }
      }
      EXPECT_EQ(Candidates(qid, o), want) << n;
    }
  }
}

}  // namespace
}  // namespace kinematch
