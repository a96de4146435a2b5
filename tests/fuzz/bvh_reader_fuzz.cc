// tests/fuzz/bvh_reader_fuzz.cc: libFuzzer harness for the BVH reader.
//
// Input: the bytes of a BVH file. ParseBvh must give a consistent Motion or
// an error, never crash, hang or allocate without bound (libFuzzer's
// -rss_limit_mb and -timeout catch the last two); a Motion it gives is then
// mapped onto the canonical body (adapters/joint_map.h), which must also
// either succeed or say why.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "adapters/bvh_reader.h"
#include "adapters/joint_map.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace kinematch;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  StatusOr<Motion> m = ParseBvh(text, "fuzz.bvh");
  if (!m.ok()) {
    fuzz::CheckError(m.status());
    return 0;
  }
  fuzz::CheckMotion(*m);
  StatusOr<std::vector<int>> map = MapToBody(m->skeleton);
  if (map.ok()) {
    KINEMATCH_FUZZ_CHECK(map->size() == kBodyJointCount);
    for (int j : *map) KINEMATCH_FUZZ_CHECK(j >= 0 && j < m->num_joints());
    BodyMotion body = ExtractBody(*m, *map);
    KINEMATCH_FUZZ_CHECK(body.num_frames == m->num_frames);
  } else {
    fuzz::CheckError(map.status());
  }
  return 0;
}
