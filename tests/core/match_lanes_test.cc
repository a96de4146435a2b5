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

}  // namespace
}  // namespace kinematch
