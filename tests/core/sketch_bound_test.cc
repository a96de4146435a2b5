// tests/core/sketch_bound_test.cc: the sketch route's lower bound
// (core/sketch_bound.h) and the pruned linear scan built on it
// (ScoreSketches in core/search.cc).
//
// Oracles: SketchDistance itself (the bound is never above it, on random
// sketches of many scales, near and exact duplicates included, and on real
// clips; with every axis kept the projection is an isometry, so the bound
// is the distance to rounding); the scan's threshold form never skips a
// clip at exactly the threshold's distance; and the clips a search sends on
// by the pruned route are the brute-force keep best by SketchDistance over
// every clip (ties by motion), with fewer clips fully scored than the
// unpruned scan scores.
#include "core/sketch_bound.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <vector>

#include "adapters/joint_map.h"
#include "core/analysis.h"
#include "core/clip_sketch.h"
#include "core/database.h"
#include "core/search.h"
#include "core/variants.h"
#include "tests/core/real_body.h"

namespace kinematch {
namespace {

using ::kinematch::testing::LoadBody;

// n random sketches of kSketchFrames x dims floats: a shared offset of
// `scale` and correlated rows (a few hidden factors), so that a few axes
// carry most of the variance as in real sketches.
std::vector<float> RandomSketches(int n, int dims, float scale,
                                  std::mt19937* rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  const int factors = 3;
  std::vector<float> mix(static_cast<size_t>(factors) * dims);
  for (float& x : mix) x = g(*rng);
  std::vector<float> out(static_cast<size_t>(n) * kSketchFrames * dims);
  for (int r = 0; r < n * kSketchFrames; ++r) {
    float f[factors];
    for (float& x : f) x = g(*rng);
    for (int j = 0; j < dims; ++j) {
      float v = scale + 0.05f * g(*rng);
      for (int k = 0; k < factors; ++k) v += f[k] * mix[k * dims + j];
      out[static_cast<size_t>(r) * dims + j] = v;
    }
  }
  return out;
}

// Checks the bound and its threshold form for query sketch q against
// every sketch of `db` (num x kSketchFrames x dims).
void ExpectBelow(const SketchBound& b, const float* q,
                 const std::vector<float>& db, int num, int dims,
                 const char* what) {
  std::vector<float> qp(b.projected_floats());
  const float qmax = b.Project(q, qp.data());
  for (int id = 0; id < num; ++id) {
    const float* s = db.data() + static_cast<size_t>(id) * kSketchFrames * dims;
    const float full = SketchDistance(q, s, dims);
    const float lower = b.LinearBound(qp.data(), qmax, id);
    ASSERT_GE(lower, 0.0f) << what << " " << id;
    ASSERT_LE(lower, full) << what << " " << id;
    // A clip at exactly `full` is never skipped against `full`.
    ASSERT_LE(b.ProjectedDistance(qp.data(), id), b.RawThreshold(full, qmax))
        << what << " " << id;
    ASSERT_FALSE(b.Exceeds(qp.data(), id, b.RawThreshold(full, qmax)))
        << what << " " << id;
  }
}

TEST(SketchBound, NeverAboveTheDistanceOnRandomSketches) {
  std::mt19937 rng(25);
  for (int dims : {1, 3, 19, 40}) {
    for (int rank : {1, 4, 12, 64}) {
      for (float scale : {0.0f, 1.0f, 1000.0f}) {
        const int n = 60;
        std::vector<float> db = RandomSketches(n, dims, scale, &rng);
        // Near and exact duplicates of motion 0.
        const size_t sf = static_cast<size_t>(kSketchFrames) * dims;
        std::copy(db.begin(), db.begin() + sf, db.begin() + sf);
        for (size_t j = 0; j < sf; ++j) {
          db[2 * sf + j] = std::nextafter(db[j], 1e9f);
        }
        std::unique_ptr<SketchBound> b =
            SketchBound::Build(db.data(), n, dims, rank);
        ASSERT_NE(b, nullptr);
        EXPECT_EQ(b->rank(), std::min(rank, dims));
        ExpectBelow(*b, db.data(), db, n, dims, "motion 0");
        const std::vector<float> queries = RandomSketches(5, dims, scale, &rng);
        for (int k = 0; k < 5; ++k) {
          ExpectBelow(*b, queries.data() + k * sf, db, n, dims, "query");
        }
      }
    }
  }
}

TEST(SketchBound, EveryAxisKeptIsTheDistance) {
  // A complete orthonormal basis keeps the distance: the bound is it, less
  // only the rounding slack.
  std::mt19937 rng(7);
  const int dims = 19, n = 80;
  std::vector<float> db = RandomSketches(n, dims, 1.0f, &rng);
  std::unique_ptr<SketchBound> b = SketchBound::Build(db.data(), n, dims, dims);
  ASSERT_NE(b, nullptr);
  const std::vector<float> q = RandomSketches(1, dims, 1.0f, &rng);
  std::vector<float> qp(b->projected_floats());
  const float qmax = b->Project(q.data(), qp.data());
  for (int id = 0; id < n; ++id) {
    const float full =
        SketchDistance(q.data(), db.data() + id * kSketchFrames * dims, dims);
    EXPECT_NEAR(b->LinearBound(qp.data(), qmax, id), full, 1e-3 * full) << id;
  }
  // Fewer axes bound less.
  std::unique_ptr<SketchBound> two = SketchBound::Build(db.data(), n, dims, 2);
  std::vector<float> qp2(two->projected_floats());
  const float qmax2 = two->Project(q.data(), qp2.data());
  double all = 0, some = 0;
  for (int id = 0; id < n; ++id) {
    all += b->LinearBound(qp.data(), qmax, id);
    some += two->LinearBound(qp2.data(), qmax2, id);
  }
  EXPECT_LT(some, all);
}

TEST(SketchBound, NonFiniteSketchesAreNeverSkipped) {
  std::mt19937 rng(3);
  const int dims = 5, n = 10;
  std::vector<float> db = RandomSketches(n, dims, 1.0f, &rng);
  db[3 * kSketchFrames * dims + 2] = std::numeric_limits<float>::quiet_NaN();
  db[4 * kSketchFrames * dims] = std::numeric_limits<float>::infinity();
  std::unique_ptr<SketchBound> b = SketchBound::Build(db.data(), n, dims, 3);
  ASSERT_NE(b, nullptr);
  std::vector<float> qp(b->projected_floats());
  const float qmax = b->Project(db.data(), qp.data());
  EXPECT_TRUE(std::isnan(b->LinearBound(qp.data(), qmax, 3)));
  EXPECT_TRUE(std::isnan(b->LinearBound(qp.data(), qmax, 4)));
  EXPECT_FALSE(b->Exceeds(qp.data(), 3, 0.0));
  EXPECT_FALSE(b->Exceeds(qp.data(), 4, 0.0));
  // A non-finite query skips nothing.
  std::vector<float> bad(db.begin(), db.begin() + kSketchFrames * dims);
  bad[0] = std::numeric_limits<float>::quiet_NaN();
  const float bad_max = b->Project(bad.data(), qp.data());
  EXPECT_EQ(b->RawThreshold(0.0f, bad_max),
            std::numeric_limits<double>::infinity());
  // Nothing finite to learn the axes from: no bound.
  std::vector<float> nan(kSketchFrames * dims,
                         std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(SketchBound::Build(nan.data(), 1, dims), nullptr);
  EXPECT_EQ(SketchBound::Build(db.data(), 0, dims), nullptr);
}

// A block's box rules it out only where every motion in it is ruled out:
// BlockExceeds(t) implies Exceeds(t) for each of the block's motions, for
// thresholds at and around every motion's own projected distance, on
// several scales and block sizes (1: the box is the motion itself).
TEST(SketchBound, ABlockIsSkippedOnlyWhereEachMotionIs) {
  std::mt19937 rng(11);
  int skipped = 0;
  for (float scale : {0.0f, 1.0f, 1000.0f}) {
    const int dims = 6, n = 40;
    std::vector<float> db = RandomSketches(n, dims, scale, &rng);
    std::vector<int> frames(n, 30);
    for (int block : {1, 3, 7, 32}) {
      std::unique_ptr<SketchBound> b =
          SketchBound::Build(db.data(), n, dims, 4, frames.data(), block);
      ASSERT_NE(b, nullptr);
      ASSERT_EQ(b->num_blocks(), (n + block - 1) / block);
      // Each motion in exactly one block, of block motions but the last.
      std::vector<int> seen(n, 0);
      for (int k = 0; k < b->num_blocks(); ++k) {
        EXPECT_EQ(b->block_end(k) - b->block_begin(k),
                  std::min(block, n - k * block));
        for (const int* id = b->block_begin(k); id != b->block_end(k); ++id) {
          ASSERT_GE(*id, 0);
          ASSERT_LT(*id, n);
          ++seen[*id];
        }
      }
      EXPECT_EQ(seen, std::vector<int>(n, 1));
      std::vector<float> queries = RandomSketches(4, dims, scale, &rng);
      queries.insert(queries.end(), db.begin(),
                     db.begin() + kSketchFrames * dims);  // an exact copy
      std::vector<float> qp(b->projected_floats());
      for (int q = 0; q < 5; ++q) {
        const float qmax =
            b->Project(queries.data() + q * kSketchFrames * dims, qp.data());
        for (int k = 0; k < b->num_blocks(); ++k) {
          const int* begin = b->block_begin(k);
          const int* end = b->block_end(k);
          for (const int* ref = begin; ref != end; ++ref) {
            const double d = b->ProjectedDistance(qp.data(), *ref);
            for (double t : {0.0, d * 0.25, d * 0.999, d, d * 1.001}) {
              if (!b->BlockExceeds(qp.data(), qmax, k, t)) continue;
              ++skipped;
              for (const int* id = begin; id != end; ++id) {
                ASSERT_TRUE(b->Exceeds(qp.data(), *id, t))
                    << scale << " block " << block << " id " << *id;
              }
            }
          }
        }
      }
    }
  }
  EXPECT_GT(skipped, 0);  // the test is not vacuous
}

TEST(SketchBound, BlocksWithNonFiniteMotionsAreNeverSkipped) {
  std::mt19937 rng(5);
  const int dims = 5, n = 12;
  std::vector<float> db = RandomSketches(n, dims, 1.0f, &rng);
  db[1 * kSketchFrames * dims + 3] = std::numeric_limits<float>::quiet_NaN();
  db[6 * kSketchFrames * dims] = std::numeric_limits<float>::infinity();
  std::unique_ptr<SketchBound> b =
      SketchBound::Build(db.data(), n, dims, 3, nullptr, 4);
  ASSERT_NE(b, nullptr);
  ASSERT_EQ(b->num_blocks(), 3);
  // A query far from everything: only the blocks without motions 1 and 6
  // are ruled out (they are put in the last block).
  std::vector<float> far(kSketchFrames * dims, 1e4f);
  std::vector<float> qp(b->projected_floats());
  const float qmax = b->Project(far.data(), qp.data());
  int ruled_out = 0;
  for (int k = 0; k < b->num_blocks(); ++k) {
    const bool dirty = std::count(b->block_begin(k), b->block_end(k), 1) +
                           std::count(b->block_begin(k), b->block_end(k), 6) >
                       0;
    EXPECT_EQ(b->BlockExceeds(qp.data(), qmax, k, 1.0), !dirty) << k;
    ruled_out += !dirty;
  }
  EXPECT_EQ(ruled_out, 2);
  // A non-finite query rules nothing out.
  far[0] = std::numeric_limits<float>::infinity();
  const float bad = b->Project(far.data(), qp.data());
  for (int k = 0; k < b->num_blocks(); ++k) {
    EXPECT_FALSE(b->BlockExceeds(qp.data(), bad, k, 1.0));
  }
}

// The cells of the ring route: every clean motion in exactly one cell, the
// dirty ones last, each cell's positions in ascending centre distance
// (each equal to the double distance to the centre recomputed here, the
// radius their maximum); and whatever the cells skip (a whole cell, a
// position outside RingBand, a RingSkips position) scores above the
// distance, on clustered random sketches of several scales, for queries
// near and far from them, at thresholds at and around real distances
// (a clip at exactly the threshold is never skipped).
// SketchBound::sketch_at: each position holds, byte for byte, the sketch
// Build was given for the motion at that position (NaN and inf included),
// for random sketches at three scales with exact duplicates.
TEST(SketchBound, SketchAtIsTheMotionsOwnSketchByPosition) {
  std::mt19937 rng(23);
  for (float scale : {0.0f, 1.0f, 100.0f}) {
    const int n = 700, dims = 19, sf = kSketchFrames * dims;
    std::vector<float> db = RandomSketches(n, dims, scale, &rng);
    std::copy_n(db.data() + 2 * sf, sf, db.data() + 3 * sf);
    db[static_cast<size_t>(4) * sf + 5] = std::nanf("");
    db[static_cast<size_t>(8) * sf] = -std::numeric_limits<float>::infinity();
    const auto b = SketchBound::Build(db.data(), n, dims);
    ASSERT_NE(b, nullptr);
    int moved = 0;
    for (int pos = 0; pos < n; ++pos) {
      const int id = b->motion_at(pos);
      moved += id != pos;
      EXPECT_EQ(std::memcmp(b->sketch_at(pos),
                            db.data() + static_cast<size_t>(id) * sf,
                            sf * sizeof(float)),
                0)
          << "scale " << scale << " position " << pos << " motion " << id;
    }
    EXPECT_GT(moved, n / 2);  // the cell order is not the motion order
  }
}

TEST(SketchBound, CellsSkipOnlyClipsFartherThanTheThreshold) {
  std::mt19937 rng(11);
  for (float scale : {0.0f, 1.0f, 100.0f}) {
    const int n = 2000, dims = 19, sf = kSketchFrames * dims;
    std::vector<float> db = RandomSketches(n, dims, scale, &rng);
    // Clusters: each sketch pulled towards one of 20 random ones; some
    // exact duplicates; two non-finite sketches.
    for (int id = 0; id < n; ++id) {
      const int home = id % 20;
      for (int j = 0; j < sf; ++j) {
        float& x = db[static_cast<size_t>(id) * sf + j];
        x = 0.3f * x + 0.7f * db[static_cast<size_t>(home) * sf + j];
      }
    }
    std::copy_n(db.data() + 5 * sf, sf, db.data() + 6 * sf);
    db[static_cast<size_t>(7) * sf + 3] = std::nanf("");
    db[static_cast<size_t>(9) * sf] = std::numeric_limits<float>::infinity();
    std::vector<int> frames(n);
    for (int id = 0; id < n; ++id) frames[id] = id % 97;
    const auto b = SketchBound::Build(db.data(), n, dims,
                                      SketchBound::kDefaultRank, frames.data());
    ASSERT_NE(b, nullptr);
    ASSERT_GT(b->num_cells(), 10);
    ASSERT_EQ(b->clean_end(), n - 2);
    std::vector<int> seen(n, 0);
    for (int pos = 0; pos < n; ++pos) ++seen[b->motion_at(pos)];
    EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), n);
    EXPECT_TRUE(b->motion_at(n - 2) == 7 || b->motion_at(n - 1) == 7);
    EXPECT_TRUE(b->motion_at(n - 2) == 9 || b->motion_at(n - 1) == 9);
    int clean_frames = 0;
    for (int pos = 0; pos < b->clean_end(); ++pos) {
      clean_frames += b->frames_at(pos) >= 1 && b->frames_at(pos) <= 40;
    }
    EXPECT_EQ(b->CountCleanFrames([](int f) { return f <= 40; }), clean_frames);
    for (int c = 0; c < b->num_cells(); ++c) {
      double radius = -std::numeric_limits<double>::infinity();
      for (int pos = b->cell_first(c); pos < b->cell_last(c); ++pos) {
        if (pos > b->cell_first(c)) {
          EXPECT_LE(b->centre_distance_at(pos - 1), b->centre_distance_at(pos));
        }
        radius = std::max(radius, b->centre_distance_at(pos));
      }
      EXPECT_EQ(b->cell_radius(c), radius);
    }
    // Queries: sketches of the library (distance 0 to themselves), the
    // same with noise, and new random ones (far).
    std::vector<float> queries(db.begin() + 100 * sf, db.begin() + 104 * sf);
    std::normal_distribution<float> g(0.0f, 0.3f);
    for (int k = 0; k < 4 * sf; ++k) queries.push_back(queries[k] + g(rng));
    const std::vector<float> far = RandomSketches(4, dims, scale + 3, &rng);
    queries.insert(queries.end(), far.begin(), far.end());
    for (size_t qi = 0; qi * sf < queries.size(); ++qi) {
      const float* q = queries.data() + qi * sf;
      std::vector<float> dist(n);
      for (int id = 0; id < n; ++id) {
        dist[id] =
            SketchDistance(q, db.data() + static_cast<size_t>(id) * sf, dims);
      }
      std::vector<float> finite;
      for (int id = 0; id < n; ++id) {
        if (std::isfinite(dist[id])) finite.push_back(dist[id]);
      }
      std::sort(finite.begin(), finite.end());
      for (size_t rank :
           {size_t{0}, size_t{1}, size_t{31}, finite.size() / 2}) {
        for (float scaled : {1.0f, 0.999f, 1.001f}) {
          const float t = finite[rank] * scaled;
          const double radius = b->NormRadius(t);
          for (int c = 0; c < b->num_cells(); ++c) {
            const double cq = b->CentreDistance(q, c);
            const bool cell = b->CellSkips(c, cq, radius);
            const auto [first, last] = b->RingBand(c, cq, radius);
            ASSERT_LE(b->cell_first(c), first);
            ASSERT_LE(last, b->cell_last(c));
            for (int pos = b->cell_first(c); pos < b->cell_last(c); ++pos) {
              const bool ring = SketchBound::RingSkips(
                  cq, b->centre_distance_at(pos), radius);
              const bool band = pos < first || pos >= last;
              if (cell || ring || band) {
                ASSERT_GT(dist[b->motion_at(pos)], t)
                    << "scale " << scale << " query " << qi << " cell " << c
                    << " pos " << pos << (cell ? " cell" : "")
                    << (ring ? " ring" : "") << (band ? " band" : "");
              }
            }
          }
        }
      }
    }
  }
}

// Real HDM05 clips of several classes, with their mirror and two speeds:
// 48 motions.
const char* const kFiles[] = {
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
    "hdm05/train/10/HDM_bk_squat1Reps_013_120.amc",
    "hdm05/train/11/HDM_bk_throwBasketball_004_120.amc",
};

class PrunedRoute : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    DatabaseOptions options;
    options.tree.leaf_size = 4;
    db_ = new Database(options);
    for (const char* path : kFiles) {
      const BodyMotion body = LoadBody(path);
      ASSERT_GT(body.num_frames, 0) << path;
      bodies_.push_back(body);
      ::kinematch::testing::AddTakeAndVariants(db_, path, body, 0.8, 1.25,
                                               options);
    }
    ASSERT_TRUE(db_->BuildIndex().ok());
    ASSERT_EQ(db_->num_motions(), 48);
  }
  static void TearDownTestSuite() {
    delete db_;
    db_ = nullptr;
    bodies_.clear();
  }
  // Clip matching, the query's own four motions excluded, one leaf, every
  // candidate returned: the route's keep best are among the hits. With
  // `pruned` no short route reads past the keep (short_clip_ratio 0), so the
  // route takes the pruned scan; without, a short route too short to add a
  // clip (ratio 1e-6 of the query) makes it score every clip.
  static SearchOptions Options(int qid, int keep, bool pruned) {
    SearchOptions o;
    o.match_mode = MatchMode::kClip;
    for (int k = 0; k < 4; ++k) o.exclude_motions.push_back(qid / 4 * 4 + k);
    o.max_leaves = 1;
    o.top_k = db_->num_motions();
    o.refine_top = 0;
    o.sketch_candidates = keep;
    o.sketch_share = 0;
    o.short_clip_ratio = pruned ? 0.0f : 1e-6f;
    o.short_route = 0;
    o.short_route_share = pruned ? 0.0f : 1.0f;
    return o;
  }
  static std::set<int> Hits(const MotionView& q, const SearchOptions& o,
                            SearchStats* stats) {
    SearchScratch scratch;
    std::set<int> ids;
    for (const Hit& h : db_->Search(q, o, &scratch, stats))
      ids.insert(h.motion);
    return ids;
  }
  // The live clip answer's case: windows of 0.4, 0.8 and 1.5 s cut a third
  // into every file, analysed as the database's motions (so none is a
  // motion of it), those with an interval.
  static std::vector<AnalyzedMotion> CutWindows() {
    std::vector<AnalyzedMotion> out;
    for (const BodyMotion& body : bodies_) {
      for (const double seconds : {0.4, 0.8, 1.5}) {
        const int len = static_cast<int>(seconds * body.fps);
        const int a = body.num_frames / 3;
        if (a + len > body.num_frames) continue;
        AnalyzedMotion w =
            AnalyzeMotion(CropBody(body, a, a + len), db_->options());
        const MotionView q = ViewOf(w);
        if (q.num_frames == 0 || q.num_intervals() == 0) continue;
        out.push_back(std::move(w));
      }
    }
    return out;
  }
  // q's clip sketch into *qs, and the brute-force order by (SketchDistance,
  // motion) of the motions that match q as clips under o.
  static std::vector<std::pair<float, int>> BruteForceOrder(
      const MotionView& q, const SearchOptions& o, std::vector<float>* qs) {
    const int d = q.dims;
    qs->assign(static_cast<size_t>(kSketchFrames) * d, 0.0f);
    ClipSketch(SeqView{q.features.data(), q.num_frames, d}, qs->data());
    std::vector<std::pair<float, int>> order;
    for (int id = 0; id < db_->num_motions(); ++id) {
      if (!o.MatchesAsClip(q.num_frames, db_->extent(id).num_frames)) continue;
      order.emplace_back(SketchDistance(qs->data(), db_->sketch(id), d), id);
    }
    std::sort(order.begin(), order.end());
    return order;
  }
  static Database* db_;
  static std::vector<BodyMotion> bodies_;
};
Database* PrunedRoute::db_ = nullptr;
std::vector<BodyMotion> PrunedRoute::bodies_;

TEST_F(PrunedRoute, RealSketchesAreBounded) {
  const SketchBound* b = db_->sketch_bound();
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->num(), db_->num_motions());
  const int d = db_->motion(0).dims;
  std::vector<float> all(db_->sketches().data(),
                         db_->sketches().data() + db_->sketches().size());
  double sum_ratio = 0;
  int pairs = 0;
  for (int q = 0; q < db_->num_motions(); ++q) {
    ExpectBelow(*b, db_->sketch(q), all, db_->num_motions(), d, "real");
    std::vector<float> qp(b->projected_floats());
    const float qmax = b->Project(db_->sketch(q), qp.data());
    for (int id = 0; id < db_->num_motions(); ++id) {
      const float full = SketchDistance(db_->sketch(q), db_->sketch(id), d);
      if (full <= 0) continue;
      sum_ratio += b->LinearBound(qp.data(), qmax, id) / full;
      ++pairs;
    }
  }
  // Tight on real clips: every axis of a 19-dimension sketch is kept, so
  // the bound is the distance less its rounding slack.
  EXPECT_GT(sum_ratio / pairs, 0.999);
}

TEST_F(PrunedRoute, SendsTheBruteForceKeepBest) {
  const int d = db_->motion(0).dims;
  int64_t pruned_cells = 0, full_cells = 0;
  for (int qid = 0; qid < db_->num_motions(); qid += 3) {
    // The query: the whole motion, its own four motions excluded.
    const MotionView m = db_->motion(qid);
    for (int keep : {1, 3, 8}) {
      // Brute force: every clip not excluded, by SketchDistance to the
      // query's sketch (its own, as Search sketches the whole query).
      std::vector<std::pair<float, int>> order;
      for (int id = 0; id < db_->num_motions(); ++id) {
        if (id / 4 == qid / 4) continue;
        order.emplace_back(SketchDistance(db_->sketch(qid), db_->sketch(id), d),
                           id);
      }
      std::sort(order.begin(), order.end());
      SearchOptions voted = Options(qid, keep, true);
      voted.sketch_candidates = 0;
      std::set<int> expected = Hits(m, voted, nullptr);
      for (int k = 0; k < keep; ++k) expected.insert(order[k].second);
      SearchStats pruned_stats, full_stats;
      EXPECT_EQ(Hits(m, Options(qid, keep, true), &pruned_stats), expected)
          << qid << " keep " << keep;
      EXPECT_EQ(Hits(m, Options(qid, keep, false), &full_stats), expected)
          << qid << " keep " << keep;
      pruned_cells += pruned_stats.cells;
      full_cells += full_stats.cells;
    }
  }
  // The same candidates, so the same matching cells: the difference is the
  // route's, kSketchFrames per clip scored in full; the bound skipped some.
  EXPECT_LT(pruned_cells, full_cells);
}

// Without exclusions (the live preset's scan, where whole blocks are ruled
// out: 48 motions, blocks of 32): each motion's whole take as the query, its
// own motion included, sends the brute-force keep best by (SketchDistance,
// motion) over every clip, as the full scan does.
TEST_F(PrunedRoute, WithoutExclusionsSendsTheBruteForceKeepBest) {
  const int d = db_->motion(0).dims;
  for (int qid = 0; qid < db_->num_motions(); qid += 2) {
    const MotionView m = db_->motion(qid);
    for (int keep : {1, 2, 5, 12}) {
      std::vector<std::pair<float, int>> order;
      for (int id = 0; id < db_->num_motions(); ++id) {
        order.emplace_back(SketchDistance(db_->sketch(qid), db_->sketch(id), d),
                           id);
      }
      std::sort(order.begin(), order.end());
      SearchOptions pruned = Options(qid, keep, true);
      pruned.exclude_motions.clear();
      SearchOptions full = Options(qid, keep, false);
      full.exclude_motions.clear();
      SearchOptions voted = pruned;
      voted.sketch_candidates = 0;
      std::set<int> expected = Hits(m, voted, nullptr);
      for (int k = 0; k < keep; ++k) expected.insert(order[k].second);
      SearchStats pruned_stats, full_stats;
      EXPECT_EQ(Hits(m, pruned, &pruned_stats), expected)
          << qid << " keep " << keep;
      EXPECT_EQ(Hits(m, full, &full_stats), expected)
          << qid << " keep " << keep;
      EXPECT_LE(pruned_stats.cells, full_stats.cells);
    }
  }
}

// The live clip answer's case (kAuto, no exclusions, no hubs): windows of
// 0.4-1.5 s cut a third into every file (analysed as the database's
// motions, so none is a motion of it), keep 1, 4, 16 and a share of the
// clips sketched (which reads the route's count of clips). The route's
// keep best (SearchScratch::sketched, its first `keep` after the search)
// are the brute-force keep best by (SketchDistance, motion) over the clips
// that match as clips, bit for bit, and the route scored fewer clips in
// full than the unpruned scan.
TEST_F(PrunedRoute, WindowsSendTheBruteForceKeepBestOfTheClips) {
  int64_t pruned_cells = 0, full_cells = 0;
  int queries = 0;
  for (const AnalyzedMotion& w : CutWindows()) {
    const MotionView q = ViewOf(w);
    const int len = q.num_frames;
    std::vector<float> qs;
    for (int keep : {1, 4, 16, -1}) {
      SearchOptions o = Options(0, keep < 0 ? 2 : keep, true);
      o.exclude_motions.clear();
      o.match_mode = MatchMode::kAuto;
      if (keep < 0) o.sketch_share = 0.3f, o.sketch_max = 0;
      std::vector<std::pair<float, int>> order = BruteForceOrder(q, o, &qs);
      const size_t want =
          keep > 0 ? keep
                   : std::max<size_t>(
                         2, static_cast<size_t>(std::ceil(0.3 * order.size())));
      order.resize(std::min(order.size(), want));
      SearchScratch scratch;
      SearchStats pruned_stats, full_stats;
      db_->Search(q, o, &scratch, &pruned_stats);
      ASSERT_GE(scratch.sketched.size(), order.size());
      const std::vector<std::pair<float, int>> got(
          scratch.sketched.begin(), scratch.sketched.begin() + order.size());
      EXPECT_EQ(got, order) << queries << " len " << len << " keep " << keep;
      SearchOptions full = o;
      full.short_clip_ratio = 1e-6f;
      full.short_route_share = 1.0f;
      SearchScratch full_scratch;
      db_->Search(q, full, &full_scratch, &full_stats);
      pruned_cells += pruned_stats.cells;
      full_cells += full_stats.cells;
    }
    ++queries;
  }
  EXPECT_GT(queries, 20);
  EXPECT_LT(pruned_cells, full_cells);
}

// On real sketches: sketch_at(pos) is the database's sketch of
// motion_at(pos) float for float, so SketchDistance from a cut window's
// sketch to either is the same float (the ring route scores clips by
// position).
TEST_F(PrunedRoute, SketchAtGivesTheDatabaseSketchsDistance) {
  const SketchBound* b = db_->sketch_bound();
  ASSERT_NE(b, nullptr);
  const int d = db_->motion(0).dims;
  const size_t bytes = static_cast<size_t>(kSketchFrames) * d * sizeof(float);
  for (int pos = 0; pos < b->num(); ++pos) {
    ASSERT_EQ(
        std::memcmp(b->sketch_at(pos), db_->sketch(b->motion_at(pos)), bytes),
        0)
        << pos;
  }
  int windows = 0;
  for (const AnalyzedMotion& w : CutWindows()) {
    const MotionView q = ViewOf(w);
    std::vector<float> qs(static_cast<size_t>(kSketchFrames) * d);
    ClipSketch(SeqView{q.features.data(), q.num_frames, d}, qs.data());
    for (int pos = 0; pos < b->num(); ++pos) {
      const float by_position = SketchDistance(qs.data(), b->sketch_at(pos), d);
      const float by_id =
          SketchDistance(qs.data(), db_->sketch(b->motion_at(pos)), d);
      ASSERT_EQ(std::memcmp(&by_position, &by_id, sizeof(float)), 0)
          << windows << " " << pos;
    }
    ++windows;
  }
  EXPECT_GT(windows, 20);
}

// The read budget (SearchOptions::sketch_read_max), on the live clip
// answer's case as above (windows cut a third into every file, kAuto, no
// exclusions: the ring route). A budget of at least every motion never
// binds: the route's keep best are the brute-force keep best by
// (SketchDistance, motion) over the clips that match as clips. A budget b
// of at most the keep binds exactly: the keep never fills, so every clip
// read is scored, and the route scores exactly min(b, clips) clips (there
// are no dirty sketches here), each with its true SketchDistance, the
// first min(keep, scored) sorted. A budget between the keep and the clips
// scores at most b, each with its true distance. A negative budget is
// invalid.
TEST_F(PrunedRoute, ReadBudgetBindsOnlyPastItsCount) {
  int queries = 0, bound_queries = 0;
  for (const AnalyzedMotion& w : CutWindows()) {
    const MotionView q = ViewOf(w);
    const int len = q.num_frames;
    const int d = q.dims;
    std::vector<float> qs;
    for (int keep : {1, 4, 16}) {
      SearchOptions o = Options(0, keep, true);
      o.exclude_motions.clear();
      o.match_mode = MatchMode::kAuto;
      std::vector<std::pair<float, int>> order = BruteForceOrder(q, o, &qs);
      const size_t clips = order.size();
      order.resize(std::min(order.size(), static_cast<size_t>(keep)));
      // Never binding.
      o.sketch_read_max = db_->num_motions();
      SearchScratch scratch;
      db_->Search(q, o, &scratch, nullptr);
      ASSERT_GE(scratch.sketched.size(), order.size());
      const std::vector<std::pair<float, int>> got(
          scratch.sketched.begin(), scratch.sketched.begin() + order.size());
      EXPECT_EQ(got, order) << queries << " len " << len << " keep " << keep;
      // Binding.
      for (int budget : {1, 2, keep, keep + 3}) {
        SearchOptions b = o;
        b.sketch_read_max = budget;
        SearchScratch bs;
        db_->Search(q, b, &bs, nullptr);
        const std::vector<std::pair<float, int>>& s = bs.sketched;
        if (budget <= keep) {
          EXPECT_EQ(s.size(), std::min(clips, static_cast<size_t>(budget)))
              << queries << " keep " << keep << " budget " << budget;
        } else {
          EXPECT_LE(s.size(), static_cast<size_t>(budget));
        }
        std::set<int> ids;
        for (const auto& [dist, id] : s) {
          ids.insert(id);
          EXPECT_TRUE(
              o.MatchesAsClip(q.num_frames, db_->extent(id).num_frames));
          EXPECT_EQ(dist, SketchDistance(qs.data(), db_->sketch(id), d));
        }
        EXPECT_EQ(ids.size(), s.size()) << "a clip scored twice";
        const size_t head = std::min(s.size(), static_cast<size_t>(keep));
        EXPECT_TRUE(std::is_sorted(s.begin(), s.begin() + head));
        if (head < s.size()) {
          EXPECT_LE(s[head - 1], *std::min_element(s.begin() + head, s.end()));
        }
        if (s.size() < clips) ++bound_queries;
      }
    }
    ++queries;
  }
  EXPECT_GT(queries, 20);
  EXPECT_GT(bound_queries, 20);
  SearchOptions bad;
  bad.sketch_read_max = -1;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("sketch_read_max"), std::string::npos);
}

}  // namespace
}  // namespace kinematch
