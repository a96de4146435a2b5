// Tests for adapters/joint_map: every rig in the data maps, and the mapped
// body is anatomically sane; an unknown rig fails naming what is missing.
#include "adapters/joint_map.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "adapters/motion_io.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;

// Maps one file and checks, in its first frame: every body joint distinct
// (except a toe standing in for an ankle), head above pelvis above ankles,
// head 1.2-1.9 m above the lowest foot point, shoulders above hips.
void ExpectSaneMapping(const std::string& relative, int frame = 0) {
  StatusOr<Motion> motion = LoadMotionFile(DataPath(relative));
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  StatusOr<std::vector<int>> mapping = MapToBody(motion->skeleton);
  ASSERT_TRUE(mapping.ok()) << relative << ": " << mapping.status().ToString();
  ASSERT_EQ(mapping->size(), static_cast<size_t>(kBodyJointCount));
  std::set<int> distinct(mapping->begin(), mapping->end());
  EXPECT_GE(distinct.size(), static_cast<size_t>(kBodyJointCount - 2));
  auto y = [&](int body) { return motion->joint(frame, (*mapping)[body]).y(); };
  const float floor = std::min(y(kLAnkle), y(kRAnkle));
  EXPECT_GT(y(kHead), y(kNeck)) << relative;
  EXPECT_GT(y(kNeck), y(kPelvis)) << relative;
  EXPECT_GT(y(kPelvis), y(kLKnee)) << relative;
  EXPECT_GT(y(kLKnee), y(kLAnkle)) << relative;
  EXPECT_GT(y(kRKnee), y(kRAnkle)) << relative;
  EXPECT_GT(y(kLShoulder), y(kLHip)) << relative;
  const float height = y(kHead) - floor;
  EXPECT_GT(height, 1.2f) << relative;
  EXPECT_LT(height, 1.9f) << relative;
}

TEST(JointMap, MapsHdm05AsfRig) {
  ExpectSaneMapping("hdm05/train/1/HDM_bd_depositFloorR_001_120.amc");
}

TEST(JointMap, MapsBandaiRigWithHipsAsPelvis) {
  const std::string file =
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_walk_normal_001.bvh";
  ExpectSaneMapping(file);
  StatusOr<Motion> motion = LoadMotionFile(DataPath(file));
  ASSERT_TRUE(motion.ok());
  StatusOr<std::vector<int>> mapping = MapToBody(motion->skeleton);
  ASSERT_TRUE(mapping.ok());
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kPelvis]], "Hips");
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kHead]], "Head");
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kLToe]], "Toes_L");
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kRShoulder]], "UpperArm_R");
}

TEST(JointMap, MapsCmuReallusionRigs) {
  // Frame 1: frame 0 of these files is the prepended T-pose.
  ExpectSaneMapping("cmu-iclone/All_BVH/subjects/002/002_01.bvh", 1);
  ExpectSaneMapping("cmu-iclone/All_BVH/subjects/002/002_04.bvh", 1);
}

TEST(JointMap, MapsMixamoRig) {
  ExpectSaneMapping("peer/test_freebvh.bvh");
  StatusOr<Motion> motion = LoadMotionFile(DataPath("peer/test_freebvh.bvh"));
  ASSERT_TRUE(motion.ok());
  StatusOr<std::vector<int>> mapping = MapToBody(motion->skeleton);
  ASSERT_TRUE(mapping.ok());
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kLShoulder]],
            "mixamorig:LeftArm");
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kChest]], "mixamorig:Spine2");
}

TEST(JointMap, MapsMocapbankRigWithAnklesStandingInForToes) {
  ExpectSaneMapping("peer/test_mocapbank.bvh");
  StatusOr<Motion> motion = LoadMotionFile(DataPath("peer/test_mocapbank.bvh"));
  ASSERT_TRUE(motion.ok());
  StatusOr<std::vector<int>> mapping = MapToBody(motion->skeleton);
  ASSERT_TRUE(mapping.ok());
  EXPECT_EQ((*mapping)[kLToe], (*mapping)[kLAnkle]);
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kLowerBack]], "Chest");
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kChest]], "Chest2");
  EXPECT_EQ(motion->skeleton.names[(*mapping)[kLShoulder]], "LeftShoulder");
}

TEST(JointMap, NormalisesPrefixesSidesAndCase) {
  EXPECT_EQ(NormaliseJointName("mixamorig:LeftArm"), "leftarm");
  EXPECT_EQ(NormaliseJointName("CC_Base_L_Thigh"), "lthigh");
  EXPECT_EQ(NormaliseJointName("UpperArm_L"), "upperarml");
}

TEST(JointMap, UnknownRigFailsListingTheMissingBodyJoints) {
  Skeleton skeleton;
  for (const char* name : {"Hips", "Spine", "Chest", "Neck", "Head", "Tail"}) {
    skeleton.names.push_back(name);
    skeleton.parents.push_back(static_cast<int>(skeleton.parents.size()) - 1);
    skeleton.offsets.push_back(Eigen::Vector3f::Zero());
  }
  StatusOr<std::vector<int>> mapping = MapToBody(skeleton);
  ASSERT_FALSE(mapping.ok());
  EXPECT_EQ(mapping.status().code(), Status::Code::kNotFound);
  const std::string& message = mapping.status().message();
  EXPECT_NE(message.find("l_shoulder"), std::string::npos) << message;
  EXPECT_NE(message.find("r_toe"), std::string::npos) << message;
  EXPECT_EQ(message.find("pelvis"), std::string::npos) << message;
}

}  // namespace
}  // namespace kinematch
