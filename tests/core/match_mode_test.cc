// tests/core/match_mode_test.cc: clip and window matching (SearchOptions::
// match_mode) and the turn channel, on real HDM05 clips.
//
// Oracles: a motion matched against itself costs 0; a prefix crop's features
// are the prefix of the whole clip's (same first frame, causal channels), so
// window matching finds it at distance 0 and clip matching must charge the
// uncovered half, by exactly the whole-motion DTW of the frames (exhaustive);
// a mirror image turns the other way, so its yaw channel is the negative of
// the original's frame by frame.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/database.h"
#include "core/search.h"
#include "core/variants.h"
#include "tests/core/real_body.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::LoadBody;

MotionInfo Info(const std::string& name, const BodyMotion& body) {
  MotionInfo info;
  info.name = name;
  info.source_fps = body.fps;
  info.source_frames = body.num_frames;
  return info;
}

const Hit* Find(const std::vector<Hit>& hits, int motion) {
  for (const Hit& h : hits) {
    if (h.motion == motion) return &h;
  }
  return nullptr;
}

constexpr char kSquat[] = "hdm05/train/10/HDM_bd_squat1Reps_001_120.amc";
constexpr char kJogLeft1[] =
    "hdm05/train/5/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc";
constexpr char kJogLeft2[] =
    "hdm05/train/5/HDM_bk_jogLeftCircle4StepsRstart_003_120.amc";

TEST(MatchMode, ParsesNamesAndDecidesAutoFromTheLengths) {
  MatchMode mode;
  ASSERT_TRUE(ParseEnum("clip", &mode));
  EXPECT_EQ(mode, MatchMode::kClip);
  ASSERT_TRUE(ParseEnum("window", &mode));
  EXPECT_EQ(mode, MatchMode::kWindow);
  ASSERT_TRUE(ParseEnum("auto", &mode));
  EXPECT_EQ(mode, MatchMode::kAuto);
  ASSERT_TRUE(ParseEnum("prefix", &mode));
  EXPECT_EQ(mode, MatchMode::kPrefix);
  EXPECT_STREQ(EnumName(MatchMode::kPrefix), "prefix");
  EXPECT_FALSE(ParseEnum("Clip", &mode));
  EXPECT_STREQ(EnumName(MatchMode::kClip), "clip");
  SearchOptions o;
  o.match_mode = MatchMode::kAuto;
  o.clip_max_ratio = 2.0f;
  EXPECT_TRUE(o.MatchesAsClip(100, 200));
  EXPECT_FALSE(o.MatchesAsClip(100, 201));
  EXPECT_TRUE(o.MatchesAsClip(100, 10));
  o.match_mode = MatchMode::kWindow;
  EXPECT_FALSE(o.MatchesAsClip(100, 10));
  o.match_mode = MatchMode::kClip;
  EXPECT_TRUE(o.MatchesAsClip(100, 100000));
  EXPECT_EQ(SearchOptions::Live().match_mode, MatchMode::kWindow);
  std::string error;
  o.clip_max_ratio = -1;
  EXPECT_FALSE(o.IsValid(&error));
  // Prefix matching is two-level only, and never matches a whole clip.
  SearchOptions prefix;
  prefix.match_mode = MatchMode::kPrefix;
  EXPECT_TRUE(prefix.IsValid(&error)) << error;
  EXPECT_FALSE(prefix.MatchesAsClip(100, 10));
  prefix.method = SearchMethod::kExhaustive;
  EXPECT_FALSE(prefix.IsValid(&error));
  EXPECT_NE(error.find("prefix"), std::string::npos);
}

class MatchModeOnRealClips : public ::testing::Test {
 protected:
  void SetUp() override {
    whole_ = LoadBody(kSquat);
    ASSERT_GT(whole_.num_frames, 40);
    half_ = CropBody(whole_, 0, whole_.num_frames / 2);
    const DatabaseOptions options;
    query_ = AnalyzeMotion(half_, options);
    db_ = std::make_unique<Database>(options);
    // Motion 0: the query as a clip of its own; motion 1: the whole clip,
    // of which the query is the first half.
    db_->Add(Info("half", half_), AnalyzeMotion(half_, options));
    db_->Add(Info("whole", whole_), AnalyzeMotion(whole_, options));
    ASSERT_TRUE(db_->BuildIndex().ok());
  }

  std::vector<Hit> Search(SearchMethod method, MatchMode mode) {
    SearchOptions o;
    o.method = method;
    o.match_mode = mode;
    return db_->Search(ViewOf(query_), o, nullptr, nullptr);
  }

  BodyMotion whole_, half_;
  AnalyzedMotion query_;
  std::unique_ptr<Database> db_;
};

TEST_F(MatchModeOnRealClips, AClipMatchedAgainstItselfScoresZero) {
  for (SearchMethod method :
       {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
    for (MatchMode mode :
         {MatchMode::kClip, MatchMode::kWindow, MatchMode::kAuto}) {
      SCOPED_TRACE(std::string(EnumName(method)) + " " + EnumName(mode));
      const std::vector<Hit> hits = Search(method, mode);
      ASSERT_FALSE(hits.empty());
      const Hit* self = Find(hits, 0);
      ASSERT_NE(self, nullptr);
      EXPECT_EQ(self->distance, 0.0f);
      EXPECT_EQ(self->start_frame, 0);
      EXPECT_EQ(self->end_frame, half_.num_frames);
    }
  }
}

TEST_F(MatchModeOnRealClips, ClipModeChargesTheHalfTheQueryDoesNotCover) {
  for (SearchMethod method :
       {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
    SCOPED_TRACE(EnumName(method));
    const std::vector<Hit> hits = Search(method, MatchMode::kClip);
    const Hit* self = Find(hits, 0);
    const Hit* whole = Find(hits, 1);
    ASSERT_NE(self, nullptr);
    ASSERT_NE(whole, nullptr);
    EXPECT_EQ(hits[0].motion, 0);
    // Half of the clip unmatched: at least the step penalty for each of its
    // feature frames, spread over the query's.
    EXPECT_GT(whole->distance,
              self->distance + 0.5f * SearchOptions().match.frame_warp_penalty);
    // A clip match spans the whole motion.
    EXPECT_EQ(whole->start_frame, 0);
    EXPECT_EQ(whole->end_frame, whole_.num_frames);
  }
  // Exhaustive clip matching is the whole-motion DTW of the frames.
  const MotionView q = ViewOf(query_);
  const MotionView w = db_->motion(1);
  DtwOptions dtw;
  dtw.warp_penalty = SearchOptions().match.frame_warp_penalty;
  DtwScratch scratch;
  const float expected =
      DtwDistance(SeqView{q.features.data(), q.num_frames, q.dims},
                  SeqView{w.features.data(), w.num_frames, w.dims}, dtw,
                  &scratch, std::numeric_limits<float>::infinity(), nullptr) /
      q.num_frames;
  const std::vector<Hit> hits =
      Search(SearchMethod::kExhaustive, MatchMode::kClip);
  EXPECT_FLOAT_EQ(Find(hits, 1)->distance, expected);
}

TEST_F(MatchModeOnRealClips, WindowModeFindsTheQueryInsideTheWholeClip) {
  // The crop's features are the prefix of the whole clip's, so the best
  // window costs nothing.
  const std::vector<Hit> hits =
      Search(SearchMethod::kExhaustive, MatchMode::kWindow);
  const Hit* whole = Find(hits, 1);
  ASSERT_NE(whole, nullptr);
  EXPECT_EQ(whole->distance, 0.0f);
  EXPECT_EQ(whole->start_frame, 0);
  EXPECT_LT(whole->end_frame, whole_.num_frames * 3 / 4);
  // Auto with a ratio below 2 treats the whole clip (twice the query) as a
  // recording: its window (distance 0) plus the charge a clip of 1.5 x the
  // query would pay at least, 0.5 step penalties per query frame; at 2.5
  // as a clip.
  SearchOptions o;
  o.method = SearchMethod::kExhaustive;
  o.match_mode = MatchMode::kAuto;
  o.clip_max_ratio = 1.5f;
  EXPECT_FLOAT_EQ(
      Find(db_->Search(ViewOf(query_), o, nullptr, nullptr), 1)->distance,
      0.5f * o.match.frame_warp_penalty);
  o.clip_max_ratio = 2.5f;
  EXPECT_GT(Find(db_->Search(ViewOf(query_), o, nullptr, nullptr), 1)->distance,
            0.1f);
}

// Prefix matching (two-level): the query is the whole clip's first half,
// so the whole clip's prefix fits it as a window does, from the motion's
// first frame, and far below the clip match's charge for the uncovered
// half; the second half, which a window finds inside the whole clip, must
// pay for the first half's frames before it.
TEST_F(MatchModeOnRealClips, PrefixModeAlignsTheStartAndFreesTheEnd) {
  const std::vector<Hit> prefix =
      Search(SearchMethod::kTwoLevel, MatchMode::kPrefix);
  const std::vector<Hit> window =
      Search(SearchMethod::kTwoLevel, MatchMode::kWindow);
  const std::vector<Hit> clip =
      Search(SearchMethod::kTwoLevel, MatchMode::kClip);
  const Hit* whole = Find(prefix, 1);
  ASSERT_NE(whole, nullptr);
  ASSERT_NE(Find(window, 1), nullptr);
  ASSERT_NE(Find(clip, 1), nullptr);
  EXPECT_EQ(whole->start_frame, 0);
  EXPECT_LT(whole->end_frame, whole_.num_frames * 3 / 4);
  EXPECT_GE(whole->distance, Find(window, 1)->distance * (1 - 1e-5f));
  EXPECT_LT(whole->distance + 0.5f * SearchOptions().match.frame_warp_penalty,
            Find(clip, 1)->distance);
  EXPECT_EQ(Find(prefix, 0)->distance, 0.0f);

  const BodyMotion second =
      CropBody(whole_, whole_.num_frames / 2, whole_.num_frames);
  const AnalyzedMotion q = AnalyzeMotion(second, DatabaseOptions());
  SearchOptions o;
  o.match_mode = MatchMode::kWindow;
  const std::vector<Hit> inside = db_->Search(ViewOf(q), o, nullptr, nullptr);
  const Hit* in_window = Find(inside, 1);
  o.match_mode = MatchMode::kPrefix;
  const std::vector<Hit> late = db_->Search(ViewOf(q), o, nullptr, nullptr);
  const Hit* from_start = Find(late, 1);
  ASSERT_NE(in_window, nullptr);
  ASSERT_NE(from_start, nullptr);
  EXPECT_GT(in_window->start_frame, 0);
  EXPECT_EQ(from_start->start_frame, 0);
  EXPECT_GT(from_start->distance, in_window->distance + 0.05f);
}

// The yaw channel is the last feature dimension.
std::vector<float> YawChannel(const AnalyzedMotion& m) {
  std::vector<float> out;
  for (int f = 0; f < m.seq.num_frames; ++f) {
    out.push_back(m.seq.feature(f)[m.seq.dims - 1]);
  }
  return out;
}

TEST(TurnChannel, AMirrorTurnsTheOtherWay) {
  const BodyMotion left = LoadBody(kJogLeft1);
  ASSERT_GT(left.num_frames, 0);
  const DatabaseOptions options;
  const std::vector<float> a = YawChannel(AnalyzeMotion(left, options));
  const std::vector<float> b =
      YawChannel(AnalyzeMotion(MirrorLeftRight(left), options));
  ASSERT_EQ(a.size(), b.size());
  double sum = 0;
  for (size_t f = 0; f < a.size(); ++f) {
    EXPECT_NEAR(a[f], -b[f], 1e-4) << "frame " << f;
    sum += a[f];
  }
  // A jog in a left circle turns left (positive) on average.
  EXPECT_GT(sum / a.size(), 0.05);
}

// A real left-circle jog against another actor's and its mirror image (a
// right circle): the turn direction decides, in every mode and method.
TEST(TurnChannel, ATurningJogAndItsMirrorAreToldApart) {
  const DatabaseOptions options;
  const BodyMotion query_body = LoadBody(kJogLeft1);
  const BodyMotion left = LoadBody(kJogLeft2);
  ASSERT_GT(query_body.num_frames, 0);
  ASSERT_GT(left.num_frames, 0);
  const AnalyzedMotion query = AnalyzeMotion(query_body, options);
  Database db(options);
  db.Add(Info("mirror", left), AnalyzeMotion(MirrorLeftRight(left), options));
  db.Add(Info("left", left), AnalyzeMotion(left, options));
  ASSERT_TRUE(db.BuildIndex().ok());
  for (SearchMethod method :
       {SearchMethod::kTwoLevel, SearchMethod::kExhaustive}) {
    for (MatchMode mode : {MatchMode::kClip, MatchMode::kWindow}) {
      SCOPED_TRACE(std::string(EnumName(method)) + " " + EnumName(mode));
      SearchOptions o;
      o.method = method;
      o.match_mode = mode;
      const std::vector<Hit> hits =
          db.Search(ViewOf(query), o, nullptr, nullptr);
      ASSERT_EQ(hits.size(), 2u);
      EXPECT_EQ(db.info(hits[0].motion).name, "left");
      EXPECT_GT(hits[1].distance, 1.2f * hits[0].distance);
    }
  }
}

}  // namespace
}  // namespace kinematch
