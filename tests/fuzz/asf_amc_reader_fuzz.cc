// tests/fuzz/asf_amc_reader_fuzz.cc: libFuzzer harness for the ASF/AMC
// reader.
//
// Input: an ASF and an AMC in one buffer, split at the first NUL byte
// (kSeparator): "<asf text>\0<amc text>". Without a NUL the whole input is
// the ASF and the AMC is empty. ParseAsfAmc must give a consistent Motion or
// an error, never crash, hang or allocate without bound.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "adapters/asf_amc_reader.h"
#include "adapters/joint_map.h"
#include "tests/fuzz/fuzz_check.h"

namespace {
constexpr char kSeparator = '\0';
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace kinematch;
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  const size_t cut = all.find(kSeparator);
  const std::string_view asf = all.substr(0, cut);
  const std::string_view amc =
      cut == std::string_view::npos ? std::string_view() : all.substr(cut + 1);
  StatusOr<Motion> m = ParseAsfAmc(asf, amc, "fuzz.asf", "fuzz.amc");
  if (!m.ok()) {
    fuzz::CheckError(m.status());
    return 0;
  }
  fuzz::CheckMotion(*m);
  StatusOr<std::vector<int>> map = MapToBody(m->skeleton);
  if (map.ok()) {
    for (int j : *map) KINEMATCH_FUZZ_CHECK(j >= 0 && j < m->num_joints());
  } else {
    fuzz::CheckError(map.status());
  }
  return 0;
}
