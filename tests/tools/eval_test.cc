// The metric functions of tools/eval/eval.h against hand-computed cases and
// brute-force oracles written from the definitions, and Evaluate itself on
// the real HDM05 data (through a labels.csv cut down to a few clips).
#include "tools/eval/eval.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "core/confidence.h"
#include "tests/test_data.h"

namespace kinematch::tools {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::TempDir;

// The definition, term by term: the mean, over the relevant entries among the
// first `top`, of the share of relevant entries up to and including it, with
// the sum divided by min(total_relevant, top).
double AveragePrecisionOracle(const std::vector<bool>& rel, int total,
                              int top) {
  const int denom = std::min(total, top);
  if (denom <= 0) return 0;
  double sum = 0;
  for (int k = 0; k < top && k < static_cast<int>(rel.size()); ++k) {
    if (!rel[k]) continue;
    const int upto =
        static_cast<int>(std::count(rel.begin(), rel.begin() + k + 1, true));
    sum += upto / static_cast<double>(k + 1);
  }
  return sum / denom;
}

TEST(EvalMetricsTest, AveragePrecisionHandComputed) {
  // Relevant at ranks 1, 3 and 11 of 3 relevant motions.
  const std::vector<bool> rel = {true,  false, true,  false, false, false,
                                 false, false, false, false, true};
  // AP@10: (1/1 + 2/3) / min(3, 10).
  EXPECT_NEAR(AveragePrecision(rel, 3, 10), (1.0 + 2.0 / 3) / 3, 1e-12);
  // Over 50: rank 11 counts too, 3/11.
  EXPECT_NEAR(AveragePrecision(rel, 3, 50), (1.0 + 2.0 / 3 + 3.0 / 11) / 3,
              1e-12);
  // 12 relevant motions: AP@10 divides by 10, not 12.
  EXPECT_NEAR(AveragePrecision(rel, 12, 10), (1.0 + 2.0 / 3) / 10, 1e-12);
  // A perfect list of 10 relevant of 30: 1.
  EXPECT_DOUBLE_EQ(AveragePrecision(std::vector<bool>(10, true), 30, 10), 1.0);
  // Nothing relevant in the database.
  EXPECT_EQ(AveragePrecision(rel, 0, 10), 0.0);
  // Shorter list than top: the missing entries are not relevant.
  EXPECT_NEAR(AveragePrecision({false, true}, 4, 10), 0.5 / 4, 1e-12);
}

TEST(EvalMetricsTest, AveragePrecisionMatchesDefinitionOnRandomLists) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 500; ++trial) {
    const int n = static_cast<int>(rng() % 60);
    std::vector<bool> rel(n);
    int count = 0;
    for (int i = 0; i < n; ++i) count += (rel[i] = rng() % 3 == 0);
    const int total = count + static_cast<int>(rng() % 5);
    for (int top : {1, 5, 10, 50}) {
      EXPECT_NEAR(AveragePrecision(rel, total, top),
                  AveragePrecisionOracle(rel, total, top), 1e-12)
          << "trial " << trial << " top " << top;
    }
  }
}

TEST(EvalMetricsTest, PrecisionAt) {
  const std::vector<bool> rel = {true, false, true};
  EXPECT_DOUBLE_EQ(PrecisionAt(rel, 1), 1.0);
  EXPECT_DOUBLE_EQ(PrecisionAt(rel, 2), 0.5);
  EXPECT_DOUBLE_EQ(PrecisionAt(rel, 5), 2.0 / 5);  // missing = not relevant
  EXPECT_DOUBLE_EQ(PrecisionAt({false, true}, 1), 0.0);
  EXPECT_DOUBLE_EQ(PrecisionAt({}, 5), 0.0);
}

// Every (positive, negative) pair: 1 when ordered right, 1/2 when tied.
double AucOracle(const std::vector<double>& pos,
                 const std::vector<double>& neg) {
  double right = 0;
  for (double p : pos) {
    for (double n : neg) right += p > n ? 1 : p == n ? 0.5 : 0;
  }
  return right / (pos.size() * neg.size());
}

TEST(EvalMetricsTest, RocAucHandComputed) {
  // Perfectly separated, perfectly reversed, all tied.
  EXPECT_DOUBLE_EQ(RocAuc({3, 4}, {1, 2}), 1.0);
  EXPECT_DOUBLE_EQ(RocAuc({1, 2}, {3, 4}), 0.0);
  EXPECT_DOUBLE_EQ(RocAuc({5, 5}, {5}), 0.5);
  // pos {0.9, 0.4}, neg {0.5, 0.1}: pairs (0.9,0.5) (0.9,0.1) (0.4,0.1) right,
  // (0.4,0.5) wrong: 3/4.
  EXPECT_DOUBLE_EQ(RocAuc({0.9, 0.4}, {0.5, 0.1}), 0.75);
  // A -inf score (no hit at all) ranks lowest.
  EXPECT_DOUBLE_EQ(RocAuc({-1}, {-HUGE_VAL}), 1.0);
  EXPECT_TRUE(std::isnan(RocAuc({}, {1})));
  EXPECT_TRUE(std::isnan(RocAuc({1}, {})));
}

TEST(EvalMetricsTest, RocAucMatchesPairCountOnRandomScores) {
  std::mt19937 rng(13);
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<double> pos(1 + rng() % 40), neg(1 + rng() % 40);
    // Few distinct values, so that ties are common.
    for (double& v : pos) v = static_cast<double>(rng() % 12);
    for (double& v : neg) v = static_cast<double>(rng() % 10);
    EXPECT_NEAR(RocAuc(pos, neg), AucOracle(pos, neg), 1e-12)
        << "trial " << trial;
  }
}

TEST(EvalProtocolsTest, KnowsTheThreeProtocols) {
  EXPECT_TRUE(IsEvalProtocol("hdm05-xsubject"));
  EXPECT_TRUE(IsEvalProtocol("bandai2-content"));
  EXPECT_TRUE(IsEvalProtocol("mixed"));
  EXPECT_FALSE(IsEvalProtocol("hdm05"));
  EvalConfig config;
  config.protocol = "nonsense";
  EvalResult result;
  EXPECT_EQ(Evaluate(config, &result).code(), Status::Code::kInvalidArgument);
}

// Evaluate on 12 real HDM05 clips (two classes, two clips of each actor),
// through a labels.csv of its own: the per-query records (eval --per-query)
// against the protocol's definition.
TEST(EvalPerQueryTest, RecordsEveryQueryWithItsHitsAndTheClassLeftOut) {
  namespace fs = std::filesystem;
  const std::string root = TempDir() + "/eval_per_query";
  fs::remove_all(root);
  fs::create_directories(root);
  fs::create_directory_symlink(DataPath("hdm05"), root + "/hdm05");
  const char* const clips[] = {
      "3/HDM_bd_grabHighR_001_120.amc",   "3/HDM_bd_grabHighR_002_120.amc",
      "10/HDM_bd_squat1Reps_001_120.amc", "10/HDM_bd_squat1Reps_002_120.amc",
      "3/HDM_bk_grabHighR_005_120.amc",   "3/HDM_bk_grabHighR_006_120.amc",
      "10/HDM_bk_squat1Reps_013_120.amc", "10/HDM_bk_squat1Reps_014_120.amc",
      "3/HDM_dg_grabHighR_011_120.amc",   "3/HDM_dg_grabHighR_012_120.amc",
      "10/HDM_dg_squat1Reps_025_120.amc", "10/HDM_dg_squat1Reps_026_120.amc"};
  {
    std::ofstream csv(root + "/labels.csv");
    csv << "path,label\n";
    for (const char* c : clips) csv << "hdm05/train/" << c << ",x\n";
  }
  EvalConfig config;
  config.root = root;
  config.protocol = "hdm05-xsubject";
  config.search = EvalSearchDefaults();
  EvalResult result;
  const Status s = Evaluate(config, &result);
  ASSERT_TRUE(s.ok()) << s.ToString();
  // whole-clip DTW, exhaustive, exhaustive without the hub correction,
  // two-level.
  ASSERT_EQ(result.methods.size(), 4u);
  EXPECT_EQ(result.methods[2].name, "exhaustive, no hub");
  for (const EvalMethod& m : result.methods) {
    SCOPED_TRACE(m.name);
    ASSERT_EQ(m.queries.size(), 12u);  // every clip a query once
    int first_right = 0;
    std::set<std::string> queries;
    for (const EvalQuery& q : m.queries) {
      queries.insert(q.query);
      EXPECT_EQ(q.source, "hdm05");
      ASSERT_FALSE(q.hits.empty());
      EXPECT_LE(q.hits.size(), kEvalQueryHits);
      // The fold's database: the other two actors' 8 clips.
      EXPECT_LE(q.hits.size(), 8u);
      const std::string actor = q.query.substr(q.query.find("HDM_") + 4, 2);
      for (const EvalQueryHit& h : q.hits) {
        EXPECT_EQ(h.name.find("HDM_" + actor + "_"), std::string::npos)
            << h.name << " shares the query's actor";
        EXPECT_EQ(h.relevant, h.label == q.label) << h.name;
      }
      first_right += q.hits[0].relevant;
    }
    EXPECT_EQ(queries.size(), 12u);
    // P@1 is the share of first hits that are relevant.
    EXPECT_NEAR(m.overall.p1, first_right / 12.0, 1e-9);
  }
  // With its class left out, no hit shares the query's label.
  const std::vector<EvalQuery>& absent = result.null_rejection.absent_queries;
  ASSERT_EQ(absent.size(), 12u);
  for (const EvalQuery& q : absent) {
    for (const EvalQueryHit& h : q.hits) {
      EXPECT_NE(h.label, q.label) << q.query << " -> " << h.name;
      EXPECT_FALSE(h.relevant);
    }
  }
  // The rejected shares, recounted from the recorded top hits: a query is
  // rejected when its top hit's confidence is below the default threshold
  // (or it has no hit).
  auto rejected = [](const std::vector<EvalQuery>& qs) {
    int n = 0;
    for (const EvalQuery& q : qs) {
      n += q.hits.empty() || !(q.hits[0].confidence >= kDefaultMinConfidence);
    }
    return static_cast<double>(n) / qs.size();
  };
  const EvalNullRejection& null = result.null_rejection.overall;
  EXPECT_EQ(null.absent, 12);
  EXPECT_DOUBLE_EQ(null.rejected_absent, rejected(absent));
  EXPECT_DOUBLE_EQ(null.rejected_present, rejected(result.methods[3].queries));
  fs::remove_all(root);
}

}  // namespace
}  // namespace kinematch::tools
