// tests/fuzz/fuzz_check.h: what every harness checks of a successful parse.
//
// A harness fails (abort, which libFuzzer reports as a crash with the input
// saved) when a reader returns OK with an inconsistent value, or an error
// whose message is empty: both break the "clear error, never a bad value"
// contract as surely as a crash does.
#ifndef KINEMATCH_TESTS_FUZZ_FUZZ_CHECK_H_
#define KINEMATCH_TESTS_FUZZ_FUZZ_CHECK_H_

#include <cstdio>
#include <cstdlib>

#include "core/motion.h"
#include "core/status.h"

namespace kinematch::fuzz {

#define KINEMATCH_FUZZ_CHECK(cond)                                          \
  do {                                                                      \
    if (!(cond)) {                                                          \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, \
                   #cond);                                                  \
      std::abort();                                                         \
    }                                                                       \
  } while (0)

// An error names its problem.
inline void CheckError(const Status& status) {
  KINEMATCH_FUZZ_CHECK(!status.ok());
  KINEMATCH_FUZZ_CHECK(!status.ToString().empty());
}

// A Motion as core/motion.h states it: parents before children, positions
// sized frames x joints x 3, a positive rate.
inline void CheckMotion(const Motion& m) {
  const Skeleton& s = m.skeleton;
  KINEMATCH_FUZZ_CHECK(s.parents.size() == s.names.size());
  KINEMATCH_FUZZ_CHECK(m.num_joints() > 0);
  KINEMATCH_FUZZ_CHECK(m.num_frames >= 0);
  KINEMATCH_FUZZ_CHECK(m.fps > 0);
  for (int j = 0; j < m.num_joints(); ++j) {
    KINEMATCH_FUZZ_CHECK(s.parents[j] < j);
    KINEMATCH_FUZZ_CHECK(s.parents[j] >= -1);
  }
  KINEMATCH_FUZZ_CHECK(m.positions.size() ==
                       static_cast<size_t>(m.num_frames) * m.num_joints() * 3);
}

}  // namespace kinematch::fuzz

#endif  // KINEMATCH_TESTS_FUZZ_FUZZ_CHECK_H_
