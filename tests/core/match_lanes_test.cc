// tests/core/match_lanes_test.cc: MatchLanes against a count of what ran:
// every lane of every Run runs exactly once, lane 0 on the caller's thread
// and the others on helpers (started or lent); Stop ends lent helpers and
// later ones.

#include "core/match_lanes.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace kinematch {
namespace {

// Waits (a bounded while) for `helpers` helpers to serve.
bool WaitForHelpers(const MatchLanes& lanes, int helpers) {
  for (int i = 0; i < 20000 && lanes.helpers() < helpers; ++i) {
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  return lanes.helpers() >= helpers;
}

TEST(MatchLanes, EveryLaneOfEveryRunRunsOnceOnItsOwnThread) {
  MatchLanes lanes(/*spin_us=*/200);  // some Runs find the helpers asleep
  lanes.Start(3);
  ASSERT_TRUE(WaitForHelpers(lanes, 3));
  const std::thread::id caller = std::this_thread::get_id();
  for (int run = 0; run < 2000; ++run) {
    const int n = 1 + run % 4;
    std::vector<std::atomic<int>> ran(n);
    std::vector<std::thread::id> on(n);
    lanes.Run(n, [&](int l) {
      ran[l].fetch_add(1);
      on[l] = std::this_thread::get_id();
    });
    for (int l = 0; l < n; ++l) ASSERT_EQ(ran[l].load(), 1) << run << " " << l;
    EXPECT_EQ(on[0], caller);
    for (int l = 1; l < n; ++l) EXPECT_NE(on[l], caller) << run;
    if (run % 97 == 0)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  lanes.Stop();
  EXPECT_EQ(lanes.helpers(), 0);
}

TEST(MatchLanes, ALentThreadHelpsUntilStopAndOneLentAfterReturns) {
  MatchLanes lanes;
  std::thread lent([&] { lanes.Serve(); });
  ASSERT_TRUE(WaitForHelpers(lanes, 1));
  // Start counts the lent helper: no thread of its own.
  lanes.Start(1);
  EXPECT_EQ(lanes.helpers(), 1);
  std::atomic<int> sum{0};
  for (int run = 0; run < 500; ++run) {
    lanes.Run(2, [&](int l) { sum.fetch_add(l + 1); });
  }
  EXPECT_EQ(sum.load(), 500 * 3);
  lanes.Stop();
  lent.join();  // returned from Serve
  std::thread late([&] { lanes.Serve(); });
  late.join();  // at once: the group is stopped
  EXPECT_EQ(lanes.helpers(), 0);
  // One lane needs no helper.
  int ran = 0;
  lanes.Run(1, [&](int) { ++ran; });
  EXPECT_EQ(ran, 1);
}

TEST(MatchLanes, ShareRunsEveryItemOnceWithAndWithoutHelpers) {
  MatchLanes alone;
  std::vector<int> order;
  alone.Share(5, [&](int i) { order.push_back(i); });  // no helper: in order
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4}));
  alone.Share(0, [&](int) { ADD_FAILURE(); });

  MatchLanes lanes(/*spin_us=*/200);
  lanes.Start(2);
  ASSERT_TRUE(WaitForHelpers(lanes, 2));
  std::atomic<int> elsewhere{0};
  const std::thread::id caller = std::this_thread::get_id();
  for (int share = 0; share < 1000; ++share) {
    const int n = 1 + share % 37;
    std::vector<std::atomic<int>> ran(n);
    lanes.Share(n, [&](int i) {
      ran[i].fetch_add(1);
      if (std::this_thread::get_id() != caller) elsewhere.fetch_add(1);
    });
    for (int i = 0; i < n; ++i)
      ASSERT_EQ(ran[i].load(), 1) << share << " " << i;
    // Runs still work between Shares.
    if (share % 10 == 0) {
      std::atomic<int> lanes_ran{0};
      lanes.Run(3, [&](int) { lanes_ran.fetch_add(1); });
      ASSERT_EQ(lanes_ran.load(), 3);
    }
  }
  EXPECT_GT(elsewhere.load(), 0);
  lanes.Stop();
}

// A thread lent while a Share is under way takes part: here the caller is
// held in item 0 until an item has run elsewhere, which only the late
// helper can do.
TEST(MatchLanes, AHelperLentDuringAShareTakesItsItems) {
  MatchLanes lanes;
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> elsewhere{0};
  std::vector<std::atomic<int>> ran(50);
  std::thread late;
  lanes.Share(50, [&](int i) {
    ran[i].fetch_add(1);
    if (std::this_thread::get_id() != caller) {
      elsewhere.fetch_add(1);
      return;
    }
    if (i == 0) {
      late = std::thread([&] { lanes.Serve(); });
      for (int k = 0; k < 100000 && elsewhere.load() == 0; ++k) {
        std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
    }
  });
  EXPECT_GT(elsewhere.load(), 0);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(ran[i].load(), 1) << i;
  lanes.Stop();
  late.join();
}

}  // namespace
}  // namespace kinematch
