// core/share.h: ShareFn, a caller's threads lent to a loop of independent
// items.
//
// A ShareFn runs item(i) for each i in [0, count), each once, possibly on
// several threads at once, and returns when every call has returned.
// MatchLanes::Share (core/match_lanes.h) is one; an empty ShareFn means one
// thread, the caller's. The readers take one (BvhOptions::share) to parse a
// file's frames in chunks on threads the caller has idle.

#ifndef KINEMATCH_CORE_SHARE_H_
#define KINEMATCH_CORE_SHARE_H_

#include <functional>

namespace kinematch {

using ShareFn =
    std::function<void(int count, const std::function<void(int)>& item)>;

// item(0), ..., item(count - 1) through `share`, or in order on this thread
// when `share` is empty or there is one item.
inline void ShareItems(const ShareFn& share, int count,
                       const std::function<void(int)>& item) {
  if (share && count > 1) {
    share(count, item);
  } else {
    for (int i = 0; i < count; ++i) item(i);
  }
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_SHARE_H_
