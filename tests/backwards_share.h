// tests/backwards_share.h: a ShareFn (core/share.h) for tests that runs the
// items last first on two threads, so that a later item finishes before an
// earlier one, as it may under MatchLanes::Share.
#ifndef KINEMATCH_TESTS_BACKWARDS_SHARE_H_
#define KINEMATCH_TESTS_BACKWARDS_SHARE_H_

#include <atomic>
#include <functional>
#include <thread>

#include "core/share.h"

namespace kinematch::testing {

inline ShareFn TwoThreadsBackwards() {
  return [](int count, const std::function<void(int)>& item) {
    std::atomic<int> next{count - 1};
    auto drain = [&] {
      for (int i; (i = next.fetch_sub(1)) >= 0;) item(i);
    };
    std::thread other(drain);
    drain();
    other.join();
  };
}

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_BACKWARDS_SHARE_H_
