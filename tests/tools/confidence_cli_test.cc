// End-to-end: confidence through `kinematch build` and `query`: a build
// calibrates (same bytes twice), a clip queried against an index holding it
// scores distance 0 and confidence 1, --min-confidence keeps exactly the
// matches at or above it, and an index without a calibration answers
// confidence null and refuses --min-confidence with a message naming it.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::Describe;
using ::kinematch::testing::Kinematch;
using ::kinematch::testing::ReadAll;
using ::kinematch::testing::RunResult;
using ::kinematch::testing::TempDir;

const char* const kFiles[] = {
    "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc",
    "hdm05/train/8/HDM_bd_rotateArmsBothBackward1Reps_001_120.amc",
    "hdm05/train/10/HDM_bd_squat1Reps_001_120.amc",
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_bow_normal_001.bvh",
};

// The confidences of `query --json` lines, in rank order (-1 for null).
std::vector<double> Confidences(const std::string& out) {
  std::vector<double> c;
  const std::string key = "\"confidence\":";
  for (size_t at = out.find(key); at != std::string::npos;
       at = out.find(key, at + 1)) {
    const std::string v = out.substr(at + key.size(), 4);
    c.push_back(v == "null" ? -1 : std::stod(out.substr(at + key.size())));
  }
  return c;
}

TEST(ConfidenceCli, BuildCalibratesAndQueryReportsAndThresholds) {
  const std::string a = TempDir() + "/conf_a.kmi",
                    b = TempDir() + "/conf_b.kmi";
  for (const std::string& out : {a, b}) {
    std::vector<std::string> args = {"build", "--quiet", "--threads",
                                     "2",     "--out",   out};
    for (const char* f : kFiles) args.push_back(DataPath(f));
    const RunResult r = Kinematch(args);
    ASSERT_EQ(r.code, 0) << Describe(r);
  }
  EXPECT_TRUE(ReadAll(a) == ReadAll(b)) << "two builds differ";
  const RunResult all = Kinematch({"query", "--index", a, "--json", "--top",
                                   "4", "--quiet", DataPath(kFiles[2])});
  ASSERT_EQ(all.code, 0) << Describe(all);
  const std::vector<double> c = Confidences(all.out);
  ASSERT_EQ(c.size(), 4u) << all.out;
  const std::string first = all.out.substr(0, all.out.find('\n'));
  EXPECT_CONTAINS(first, DataPath(kFiles[2]));
  EXPECT_CONTAINS(first, "\"distance\":0,");
  EXPECT_EQ(c[0], 1.0);  // the clip itself
  for (size_t k = 1; k < c.size(); ++k) {
    EXPECT_GE(c[k], 0.0);
    EXPECT_LE(c[k], c[k - 1]);
  }
  // --min-confidence keeps the matches at or above it, in order.
  const double cut = (c[0] + c[1]) / 2;
  ASSERT_LT(c.back(), cut) << all.out;  // something is dropped
  std::vector<double> kept;
  for (double v : c) {
    if (v >= cut) kept.push_back(v);
  }
  const RunResult some =
      Kinematch({"query", "--index", a, "--json", "--top", "4", "--quiet",
                 "--min-confidence", std::to_string(cut), DataPath(kFiles[2])});
  ASSERT_EQ(some.code, 0) << Describe(some);
  EXPECT_EQ(Confidences(some.out), kept);
  const RunResult bad = Kinematch(
      {"query", "--index", a, "--min-confidence", "1.5", DataPath(kFiles[2])});
  EXPECT_EQ(bad.code, 2) << Describe(bad);
  EXPECT_CONTAINS(bad.err, "--min-confidence must be in [0, 1]");
}

TEST(ConfidenceCli, AnUncalibratedIndexSaysNullAndRefusesAThreshold) {
  // One motion: nothing unrelated to calibrate on, so no section is written.
  const std::string one = TempDir() + "/conf_one.kmi";
  const RunResult build =
      Kinematch({"build", "--out", one, DataPath(kFiles[0])});
  ASSERT_EQ(build.code, 0) << Describe(build);
  EXPECT_CONTAINS(build.err, "no confidence calibration");
  const RunResult q = Kinematch(
      {"query", "--index", one, "--json", "--quiet", DataPath(kFiles[0])});
  ASSERT_EQ(q.code, 0) << Describe(q);
  EXPECT_CONTAINS(q.out, "\"confidence\":null");
  const RunResult t = Kinematch({"query", "--index", one, "--min-confidence",
                                 "0.2", DataPath(kFiles[0])});
  EXPECT_EQ(t.code, 2) << Describe(t);
  EXPECT_CONTAINS(t.err, one);
  EXPECT_CONTAINS(t.err, "no confidence calibration");
}

}  // namespace
}  // namespace kinematch
