// tests/core/real_body.h: the canonical body of a real file of the data
// (../shared/data or $KINEMATCH_DATA), for core tests on real motion.
#ifndef KINEMATCH_TESTS_CORE_REAL_BODY_H_
#define KINEMATCH_TESTS_CORE_REAL_BODY_H_

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "adapters/motion_io.h"
#include "core/analysis.h"
#include "core/database.h"
#include "core/motion.h"
#include "core/variants.h"
#include "tests/test_data.h"

namespace kinematch::testing {

// The file's body joints; a failed load or an unmappable rig is a test
// failure naming why, and gives an empty motion.
inline BodyMotion LoadBody(const std::string& relative) {
  StatusOr<Motion> m = LoadMotionFile(DataPath(relative));
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  if (!m.ok()) return BodyMotion();
  StatusOr<std::vector<int>> map = MapToBody(m->skeleton);
  EXPECT_TRUE(map.ok()) << map.status().ToString();
  if (!map.ok()) return BodyMotion();
  return ExtractBody(*m, *map);
}

// Adds `body` to *db as four takes named `name`: itself, its mirror and
// the two speeds `slow` and `fast` (ResampleSpeed), analysed with `options`
// (the database's own): takes of several lengths and of both sides.
inline void AddTakeAndVariants(Database* db, const std::string& name,
                               const BodyMotion& body, double slow, double fast,
                               const DatabaseOptions& options) {
  const BodyMotion variants[] = {body, MirrorLeftRight(body),
                                 ResampleSpeed(body, slow),
                                 ResampleSpeed(body, fast)};
  for (const BodyMotion& v : variants) {
    MotionInfo info;
    info.name = name;
    info.source_fps = v.fps;
    info.source_frames = v.num_frames;
    db->Add(info, AnalyzeMotion(v, options));
  }
}

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_CORE_REAL_BODY_H_
