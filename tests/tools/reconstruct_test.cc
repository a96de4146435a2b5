// `kinematch reconstruct` on real files (tools/commands/reconstruct.cc):
// kinetic-interval reconstruction (core/reconstruction.h) against keyframes
// with the same float budget, through the binary, which reaches the AMC and
// BVH readers that core_test does not link. Its --json line is read with
// nlohmann. Skipped when the data is absent.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::RunResult;

// `reconstruct FILE --tau TAU --json`: its one line as a JSON object (a
// test failure, and an empty object, when it is not one).
nlohmann::json Reconstruct(const std::string& file, const std::string& tau) {
  const RunResult r = Kinematch({"reconstruct", file, "--tau", tau, "--json"});
  EXPECT_EQ(r.code, 0) << Describe(r);
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, false);
  EXPECT_TRUE(j.is_object()) << r.out;
  return j.is_object() ? j : nlohmann::json::object();
}

// The number at key; a test failure (and NaN) when it is missing.
double Number(const nlohmann::json& j, const char* key) {
  if (!j.contains(key) || !j.at(key).is_number()) {
    ADD_FAILURE() << "no number \"" << key << "\" in " << j.dump();
    return std::nan("");
  }
  return j.at(key).get<double>();
}

// Shared boundaries, r per arc, tau 0.5 cm. Measured: mean 0.634 cm, max
// 4.20 cm, ratio 25.5; keyframes at the same budget 1.21 cm.
TEST(Reconstruction, RealHdm05FileBeatsKeyframesAtEqualBudget) {
  const std::string amc =
      DataPath("hdm05/train/1/HDM_bd_depositFloorR_001_120.amc");
  if (!std::ifstream(amc).good()) GTEST_SKIP() << "needs " << amc;
  const nlohmann::json out = Reconstruct(amc, "0.003608");
  const double mean = Number(out, "mean_cm"), max = Number(out, "max_cm");
  EXPECT_LT(mean, 0.75) << out;
  EXPECT_LT(max, 6.0) << out;
  EXPECT_GT(Number(out, "ratio"), 22.0) << out;
  EXPECT_LT(mean, 0.8 * Number(out, "keyframe_mean_cm")) << out;
  EXPECT_EQ(Number(out, "lm_not_converged"), 0) << out;
  // --tau is in body sizes: 0.003608 of this 1.386 m body is 0.5 cm.
  EXPECT_NEAR(Number(out, "tau_cm"), 0.5, 0.001) << out;
}

// Bandai (30 Hz BVH, 22 joints), default options. Measured (shared
// boundaries, r per arc): tau 2 cm -> 1.96 cm at 23.8x, keyframes with the
// same floats 9.42 cm.
TEST(Reconstruction, RealBandaiFileBeatsKeyframesAtEqualBudget) {
  const std::string bvh = DataPath(
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_walk_normal_001.bvh");
  if (!std::ifstream(bvh).good()) GTEST_SKIP() << "needs " << bvh;
  const nlohmann::json out = Reconstruct(bvh, "0.01567");
  const double mean = Number(out, "mean_cm");
  EXPECT_LT(mean, 2.3) << out;
  EXPECT_GT(Number(out, "ratio"), 20) << out;
  EXPECT_LT(mean, 0.5 * Number(out, "keyframe_mean_cm")) << out;
  EXPECT_NEAR(Number(out, "tau_cm"), 2.0, 0.001) << out;  // 1.276 m body
}

}  // namespace
}  // namespace kinematch
