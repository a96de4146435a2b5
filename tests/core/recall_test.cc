// tests/core/recall_test.cc: exact recall and epsilon-recall (core/recall.h)
// against hand-computed cases.

#include "core/recall.h"

#include <gtest/gtest.h>

#include <vector>

namespace kinematch {
namespace {

TEST(RecallTest, ExactRecallCountsSharedIds) {
  // Exhaustive top 4 = {1, 2, 3, 4}; we return 2, 4, 9, 7: 2 of 4 shared.
  EXPECT_DOUBLE_EQ(ExactRecall({1, 2, 3, 4}, {2, 4, 9, 7}), 0.5);
  EXPECT_DOUBLE_EQ(ExactRecall({1, 2, 3, 4}, {4, 3, 2, 1}), 1.0);
  EXPECT_DOUBLE_EQ(ExactRecall({1, 2}, {}), 0.0);
  EXPECT_DOUBLE_EQ(ExactRecall({}, {1}), 0.0);
}

TEST(RecallTest, EpsilonRecallHandComputed) {
  // Exhaustive 4th distance 1.0. Our hits' exhaustive distances: 0.5 and
  // 1.0 are within any eps; 1.008 is within 1 % (<= 1.01) and 5 %; 1.04 only
  // within 5 % (<= 1.05); 1.2 within neither. Five hits, k = 4.
  const std::vector<float> ours = {1.2f, 0.5f, 1.04f, 1.0f, 1.008f};
  EXPECT_DOUBLE_EQ(EpsilonRecall(ours, 1.0f, 4, 0.0), 2.0 / 4);
  EXPECT_DOUBLE_EQ(EpsilonRecall(ours, 1.0f, 4, 0.01), 3.0 / 4);
  // Four qualify within 5 %, capped at k.
  EXPECT_DOUBLE_EQ(EpsilonRecall(ours, 1.0f, 4, 0.05), 4.0 / 4);
  EXPECT_DOUBLE_EQ(EpsilonRecall(ours, 1.0f, 10, 0.05), 4.0 / 10);
}

TEST(RecallTest, EpsilonRecallIsAtLeastExactOnTheSameHits) {
  // The exhaustive top 3 distances 0.1, 0.2, 0.3; we return the motions at
  // 0.1 and 0.3 (exact recall 2/3) and one at 0.302, a near-tie of the 3rd.
  EXPECT_DOUBLE_EQ(ExactRecall({7, 8, 9}, {7, 9, 5}), 2.0 / 3);
  const std::vector<float> ours = {0.1f, 0.3f, 0.302f};
  EXPECT_DOUBLE_EQ(EpsilonRecall(ours, 0.3f, 3, 0.0), 2.0 / 3);
  EXPECT_DOUBLE_EQ(EpsilonRecall(ours, 0.3f, 3, 0.01), 1.0);
}

TEST(RecallTest, NoExhaustiveHitsGivesZero) {
  EXPECT_DOUBLE_EQ(EpsilonRecall({0.1f}, 0.1f, 0, 0.01), 0.0);
}

}  // namespace
}  // namespace kinematch
