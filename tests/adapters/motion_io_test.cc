// Tests for adapters/motion_io: extension dispatch and the positions-only
// BVH round trip.
#include "adapters/motion_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;
using ::kinematch::testing::TempDir;

float MaxDifference(const Motion& a, const Motion& b) {
  float worst = 0;
  for (size_t i = 0; i < a.positions.size(); ++i) {
    worst = std::max(worst, std::abs(a.positions[i] - b.positions[i]));
  }
  return worst;
}

void ExpectRoundTrip(const std::string& relative, const std::string& out) {
  StatusOr<Motion> original = LoadMotionFile(DataPath(relative));
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  const std::string path = TempDir() + "/" + out;
  Status s = WriteBvhPositions(*original, path);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_FALSE(
      std::filesystem::exists(path + ".tmp." + std::to_string(::getpid())));
  StatusOr<Motion> again = LoadMotionFile(path);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  ASSERT_EQ(again->num_frames, original->num_frames);
  ASSERT_EQ(again->skeleton.names, original->skeleton.names);
  ASSERT_EQ(again->skeleton.parents, original->skeleton.parents);
  EXPECT_NEAR(again->fps, original->fps, 1e-9);
  // Float rounding only: 1e-5 m = 0.01 mm.
  EXPECT_LT(MaxDifference(*original, *again), 1e-5f) << relative;
}

TEST(MotionIo, WriteBvhPositionsRoundTripsAsfAmc) {
  ExpectRoundTrip("hdm05/train/1/HDM_bd_depositFloorR_001_120.amc", "hdm.bvh");
}

TEST(MotionIo, WriteBvhPositionsRoundTripsBvh) {
  ExpectRoundTrip(
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_walk_normal_001.bvh",
      "bandai.bvh");
}

TEST(MotionIo, WriteBvhPositionsOverwritesAtomically) {
  StatusOr<Motion> motion = LoadMotionFile(DataPath("peer/test_mocapbank.bvh"));
  ASSERT_TRUE(motion.ok());
  const std::string path = TempDir() + "/twice.bvh";
  ASSERT_TRUE(WriteBvhPositions(*motion, path).ok());
  ASSERT_TRUE(WriteBvhPositions(*motion, path).ok());
  StatusOr<Motion> again = LoadMotionFile(path);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_LT(MaxDifference(*motion, *again), 1e-5f);
}

TEST(MotionIo, InconsistentMotionIsRejected) {
  Motion motion;
  motion.skeleton.names = {"a", "b"};
  motion.skeleton.parents = {-1, 0};
  motion.fps = 30;
  motion.num_frames = 2;
  motion.positions.resize(5);
  Status s = WriteBvhPositions(motion, TempDir() + "/bad.bvh");
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
}

TEST(MotionIo, UnknownExtensionIsNotSupported) {
  StatusOr<Motion> motion = LoadMotionFile("walk.c3d");
  ASSERT_FALSE(motion.ok());
  EXPECT_EQ(motion.status().code(), Status::Code::kNotSupported);
  EXPECT_NE(motion.status().message().find("walk.c3d"), std::string::npos);
}

TEST(MotionIo, MissingFileIsNotFound) {
  StatusOr<Motion> motion = LoadMotionFile(TempDir() + "/absent.bvh");
  ASSERT_FALSE(motion.ok());
  EXPECT_EQ(motion.status().code(), Status::Code::kNotFound);
}

TEST(LoadOptions, DefaultIsValidAndEachBadFieldIsRejected) {
  std::string error;
  EXPECT_TRUE(LoadOptions().IsValid(&error)) << error;
  EXPECT_EQ(LoadOptions().amc_fps, 120.0);  // HDM05's rate
  LoadOptions o;
  o.amc_fps = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o.amc_fps = std::nan("");
  EXPECT_FALSE(o.IsValid(&error));
  o = LoadOptions();
  o.read_frames = -1;
  EXPECT_FALSE(o.IsValid(&error));
  o = LoadOptions();
  o.bvh.scale_to_metres = -1;
  EXPECT_FALSE(o.IsValid(&error));
  // LoadMotionFile refuses them, naming the file, before opening it.
  o = LoadOptions();
  o.amc_fps = -5;
  StatusOr<Motion> m = LoadMotionFile("/nonexistent/x.amc", o);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(m.status().message().find("x.amc"), std::string::npos);
}

}  // namespace
}  // namespace kinematch
