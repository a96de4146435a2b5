// Tests for adapters/joint_map: every rig in the data maps, and the mapped
// body is anatomically sane; an unknown rig fails naming what is missing.
#include "adapters/joint_map.h"

#include <gtest/gtest.h>

#include <map>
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

// A chain skeleton with these names (the hierarchy does not matter to the
// map, which goes by names).
Skeleton Named(const std::vector<std::string>& names) {
  Skeleton s;
  for (const std::string& n : names) {
    s.names.push_back(n);
    s.parents.push_back(static_cast<int>(s.parents.size()) - 1);
    s.offsets.push_back(Eigen::Vector3f::Zero());
  }
  return s;
}

// Body joint -> the name the map chose.
std::map<std::string, std::string> Chosen(const Skeleton& s,
                                          const BodyMap& map) {
  std::map<std::string, std::string> out;
  for (int b = 0; b < kBodyJointCount; ++b) {
    out[BodyJointName(b)] = s.names[map.joints[b]];
  }
  return out;
}

// Full rigs as their tools export them (twist bones, clavicles, fingers, the
// intermediate spine joints), against the joints chosen by hand.
TEST(JointMap, FullUnrealMannequinUe5PicksTheDocumentedJoints) {
  std::vector<std::string> names = {
      "root",     "pelvis",   "spine_01", "spine_02", "spine_03",
      "spine_04", "spine_05", "neck_01",  "neck_02",  "head"};
  for (const char* side : {"_l", "_r"}) {
    for (const char* b :
         {"clavicle", "upperarm", "upperarm_twist_01", "lowerarm",
          "lowerarm_twist_01", "hand", "index_01", "thigh", "thigh_twist_01",
          "calf", "calf_twist_01", "foot", "ball", "ik_foot"}) {
      names.push_back(std::string(b) + side);
    }
  }
  const Skeleton s = Named(names);
  StatusOr<BodyMap> map = FindBodyMap(s);
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->rig, "Unreal Mannequin (UE5)");
  const auto c = Chosen(s, *map);
  EXPECT_EQ(c.at("pelvis"), "pelvis");
  EXPECT_EQ(c.at("lower_back"), "spine_01");
  EXPECT_EQ(c.at("chest"), "spine_05");
  EXPECT_EQ(c.at("neck"), "neck_01");
  EXPECT_EQ(c.at("l_shoulder"), "upperarm_l");
  EXPECT_EQ(c.at("r_elbow"), "lowerarm_r");
  EXPECT_EQ(c.at("l_wrist"), "hand_l");
  EXPECT_EQ(c.at("r_hip"), "thigh_r");
  EXPECT_EQ(c.at("l_knee"), "calf_l");
  EXPECT_EQ(c.at("r_ankle"), "foot_r");
  EXPECT_EQ(c.at("l_toe"), "ball_l");
}

TEST(JointMap, FullXsensAndPrefixedMotiveRigs) {
  std::vector<std::string> xsens = {"Pelvis", "L5",   "L3",  "T12",
                                    "T8",     "Neck", "Head"};
  for (const char* side : {"Right", "Left"}) {
    for (const char* b : {"Shoulder", "UpperArm", "ForeArm", "Hand", "UpperLeg",
                          "LowerLeg", "Foot", "Toe"}) {
      xsens.push_back(std::string(side) + b);
    }
  }
  const Skeleton x = Named(xsens);
  StatusOr<BodyMap> xm = FindBodyMap(x);
  ASSERT_TRUE(xm.ok()) << xm.status().ToString();
  EXPECT_EQ(xm->rig, "Xsens MVN");
  EXPECT_EQ(Chosen(x, *xm).at("lower_back"), "L5");
  EXPECT_EQ(Chosen(x, *xm).at("chest"), "T8");
  EXPECT_EQ(Chosen(x, *xm).at("l_shoulder"), "LeftUpperArm");
  EXPECT_EQ(Chosen(x, *xm).at("r_toe"), "RightToe");

  std::vector<std::string> motive = {"Actor_Hip", "Actor_Ab", "Actor_Chest",
                                     "Actor_Neck", "Actor_Head"};
  for (const char* side : {"L", "R"}) {
    for (const char* b :
         {"Shoulder", "UArm", "FArm", "Hand", "Thigh", "Shin", "Foot", "Toe"}) {
      motive.push_back(std::string("Actor_") + side + b);
    }
  }
  const Skeleton m = Named(motive);
  StatusOr<BodyMap> mm = FindBodyMap(m);
  ASSERT_TRUE(mm.ok()) << mm.status().ToString();
  EXPECT_EQ(mm->rig, "OptiTrack Motive");
  EXPECT_EQ(Chosen(m, *mm).at("pelvis"), "Actor_Hip");
  EXPECT_EQ(Chosen(m, *mm).at("lower_back"), "Actor_Ab");
  EXPECT_EQ(Chosen(m, *mm).at("l_shoulder"), "Actor_LUArm");
  EXPECT_EQ(Chosen(m, *mm).at("r_knee"), "Actor_RShin");
}

TEST(JointMap, HumanIkTakesTheHighestSpineAsTheChest) {
  std::vector<std::string> names = {"Reference", "Hips",   "Spine",
                                    "Spine1",    "Spine2", "Spine3",
                                    "Neck",      "Neck1",  "Head"};
  for (const char* side : {"Left", "Right"}) {
    for (const char* b : {"Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg",
                          "Foot", "ToeBase"}) {
      names.push_back(std::string(side) + b);
    }
  }
  const Skeleton s = Named(names);
  StatusOr<BodyMap> map = FindBodyMap(s);
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->rig, "Mixamo / HumanIK / Vicon");
  EXPECT_EQ(Chosen(s, *map).at("lower_back"), "Spine");
  EXPECT_EQ(Chosen(s, *map).at("chest"), "Spine3");
  EXPECT_EQ(Chosen(s, *map).at("neck"), "Neck");
}

TEST(JointMap, UserMapEntriesWinAndTheTablesFillTheRest) {
  // Mixamo names with the knees called something else.
  std::vector<std::string> names = {"Hips",   "Spine", "Spine1",
                                    "Spine2", "Neck",  "Head"};
  for (const char* side : {"Left", "Right"}) {
    for (const char* b :
         {"Arm", "ForeArm", "Hand", "UpLeg", "Kn33", "Foot", "ToeBase"}) {
      names.push_back(std::string(side) + b);
    }
  }
  const Skeleton s = Named(names);
  ASSERT_FALSE(FindBodyMap(s).ok());
  StatusOr<JointMap> user = ParseJointMap(
      "rig_joint,body_joint\nLeftKn33,l_knee\nRightKn33,R_KNEE\n"
      "NotInThisRig,neck\n",
      "knees.csv");
  ASSERT_TRUE(user.ok()) << user.status().ToString();
  EXPECT_EQ(user->entries.size(), 3u);
  StatusOr<BodyMap> map = FindBodyMap(s, &*user);
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->rig, "joint map knees.csv + Mixamo / HumanIK / Vicon");
  EXPECT_EQ(Chosen(s, *map).at("l_knee"), "LeftKn33");
  EXPECT_EQ(Chosen(s, *map).at("r_knee"), "RightKn33");
  EXPECT_EQ(Chosen(s, *map).at("neck"), "Neck");
}

TEST(JointMap, ClosestNamesRankByEditDistance) {
  const Skeleton s = Named({"Hips", "Spine", "Chest", "Nek", "Head", "Tail"});
  const std::vector<UnmappedJoint> u = ClosestJointNames(s, nullptr, 2);
  ASSERT_FALSE(u.empty());
  bool saw_neck = false;
  for (const UnmappedJoint& j : u) {
    if (j.body != kNeck) continue;
    saw_neck = true;
    ASSERT_EQ(j.closest.size(), 2u);
    EXPECT_EQ(j.closest[0], "Nek");  // one deletion from "neck"
  }
  EXPECT_TRUE(saw_neck);
  EXPECT_TRUE(ClosestJointNames(Named({"Hips"}), nullptr).size() == 18u);
}

}  // namespace
}  // namespace kinematch
