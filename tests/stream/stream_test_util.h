// tests/stream/stream_test_util.h: real motions and small real indexes for
// the stream tests (one definition instead of one per test file).
#ifndef KINEMATCH_TESTS_STREAM_STREAM_TEST_UTIL_H_
#define KINEMATCH_TESTS_STREAM_STREAM_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/database.h"
#include "tests/test_data.h"

namespace kinematch::testing {

// The real file at DataPath(relative); EXPECTs it to load (an empty Motion
// otherwise).
inline Motion LoadDataMotion(const std::string& relative) {
  StatusOr<Motion> m = LoadMotionFile(DataPath(relative));
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return m.ok() ? std::move(m.value()) : Motion();
}

// An index over the real files dir + name for each name (the motion named
// `name`), analysed with `options`; EXPECTs every file to load and map.
inline std::unique_ptr<Database> IndexOfFiles(
    const std::string& dir, const std::vector<std::string>& names,
    const DatabaseOptions& options = DatabaseOptions()) {
  auto db = std::make_unique<Database>(options);
  for (const std::string& name : names) {
    const Motion m = LoadDataMotion(dir + name);
    StatusOr<std::vector<int>> map = MapToBody(m.skeleton);
    EXPECT_TRUE(map.ok()) << name;
    if (!map.ok()) continue;
    MotionInfo info;
    info.name = name;
    info.source_fps = m.fps;
    info.source_frames = m.num_frames;
    db->Add(info, AnalyzeMotion(ExtractBody(m, *map), db->options()));
  }
  const Status st = db->BuildIndex();
  EXPECT_TRUE(st.ok()) << st.ToString();
  return db;
}

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_STREAM_STREAM_TEST_UTIL_H_
