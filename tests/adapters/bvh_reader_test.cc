// Tests for adapters/bvh_reader: forward kinematics against hand-worked
// numbers, the facts another parser's suite checks on the peer files, bone
// lengths over real files, and every class of malformed input.
#include "adapters/bvh_reader.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "adapters/text_scanner.h"
#include "tests/backwards_share.h"
#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;

// Root at OFFSET (1,2,3) with six channels (Z X Y rotation order), a child
// Knee with rotations in X Y Z order, and Ankle below it.
constexpr char kTwoBone[] =
    "HIERARCHY\n"
    "ROOT Hips\n"
    "{\n"
    "  OFFSET 1 2 3\n"
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
    "Yrotation\n"
    "  JOINT Knee\n"
    "  {\n"
    "    OFFSET 0 -10 0\n"
    "    CHANNELS 3 Xrotation Yrotation Zrotation\n"
    "    JOINT Ankle\n"
    "    {\n"
    "      OFFSET 8 0 0\n"
    "      CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "      End Site\n"
    "      {\n"
    "        OFFSET 0 0 1\n"
    "      }\n"
    "    }\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.04\n"
    "10 20 30 90 90 0 0 90 90 0 0 0\n"
    "0 0 0 0 0 0 0 0 0 0 0 0\n";

void ExpectNear(const Eigen::Vector3f& got, const Eigen::Vector3f& want) {
  EXPECT_NEAR(got.x(), want.x(), 1e-5) << got.transpose();
  EXPECT_NEAR(got.y(), want.y(), 1e-5) << got.transpose();
  EXPECT_NEAR(got.z(), want.z(), 1e-5) << got.transpose();
}

TEST(BvhReader, ForwardKinematicsMatchesHandComputedTwoBoneCase) {
  // Worked by hand, scale 1. Rx90 = [1 0 0; 0 0 -1; 0 1 0],
  // Ry90 = [0 0 1; 0 1 0; -1 0 0], Rz90 = [0 -1 0; 1 0 0; 0 0 1].
  // Frame 0:
  //   Hips  = OFFSET + channels = (1,2,3) + (10,20,30) = (11,22,33);
  //           R_hips = Rz90 * Rx90 (channel order Z, X, Y; Y = 0).
  //   Knee  = Hips + Rz90 * Rx90 * (0,-10,0) = Hips + Rz90 * (0,0,-10)
  //         = (11,22,33) + (0,0,-10) = (11,22,23).
  //   R_knee = R_hips * Rx0 * Ry90 * Rz90.
  //   Ankle = Knee + R_hips * Ry90 * Rz90 * (8,0,0)
  //         : Rz90 (8,0,0) = (0,8,0); Ry90 -> (0,8,0); Rx90 -> (0,0,8);
  //           Rz90 -> (0,0,8); Ankle = (11,22,31).
  //   (The other order, Rz90 * Ry90, would give (3,22,23).)
  // Frame 1 (all zero): Hips (1,2,3), Knee (1,-8,3), Ankle (9,-8,3).
  BvhOptions options;
  options.scale_to_metres = 1;
  StatusOr<Motion> motion = ParseBvh(kTwoBone, "two_bone.bvh", options);
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  ASSERT_EQ(motion->num_joints(), 3);  // the End Site is not a joint
  ASSERT_EQ(motion->num_frames, 2);
  EXPECT_NEAR(motion->fps, 25.0, 1e-9);
  EXPECT_EQ(motion->skeleton.names[2], "Ankle");
  EXPECT_EQ(motion->skeleton.parents[2], 1);
  ExpectNear(motion->joint(0, 0), {11, 22, 33});
  ExpectNear(motion->joint(0, 1), {11, 22, 23});
  ExpectNear(motion->joint(0, 2), {11, 22, 31});
  ExpectNear(motion->joint(1, 0), {1, 2, 3});
  ExpectNear(motion->joint(1, 1), {1, -8, 3});
  ExpectNear(motion->joint(1, 2), {9, -8, 3});
  ExpectNear(motion->skeleton.offsets[1], {0, -10, 0});
}

TEST(BvhReader, CentimetresBecomeMetres) {
  BvhOptions options;
  options.scale_to_metres = 0.01;
  StatusOr<Motion> motion = ParseBvh(kTwoBone, "two_bone.bvh", options);
  ASSERT_TRUE(motion.ok());
  ExpectNear(motion->joint(0, 2), {0.11f, 0.22f, 0.31f});
}

TEST(BvhReader, NonRootPositionChannelsReplaceTheOffset) {
  // Bandai style: the child's position channels repeat its OFFSET; adding
  // them would put the child at 2 * OFFSET.
  const char text[] =
      "HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition "
      "Zposition\n JOINT B\n {\n  OFFSET 0 5 0\n  CHANNELS 6 Xposition "
      "Yposition Zposition Zrotation Xrotation Yrotation\n  End Site\n  {\n"
      "   OFFSET 0 1 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n"
      "0 0 0 0 5 0 0 0 0\n";
  BvhOptions options;
  options.scale_to_metres = 1;
  StatusOr<Motion> motion = ParseBvh(text, "replace.bvh", options);
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  ExpectNear(motion->joint(0, 1), {0, 5, 0});
}

TEST(BvhReader, ReadsCrlfTabsAndTabAfterFrames) {
  std::string text = kTwoBone;
  std::string crlf;
  for (char c : text) {
    if (c == '\n')
      crlf += "\r\n";
    else if (c == ' ')
      crlf += '\t';
    else
      crlf += c;
  }
  BvhOptions options;
  options.scale_to_metres = 1;
  StatusOr<Motion> motion = ParseBvh(crlf, "crlf.bvh", options);
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  ExpectNear(motion->joint(0, 2), {11, 22, 31});
}

std::string ScaledRig(double bone) {
  // A chain of four bones of length `bone` (file units): D = 4 * bone.
  const std::string b = std::to_string(bone);
  return "HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition "
         "Yposition Zposition\n JOINT A\n {\n  OFFSET 0 " +
         b + " 0\n  JOINT B\n  {\n   OFFSET 0 " + b +
         " 0\n   JOINT C\n   {\n"
         "    OFFSET 0 " +
         b + " 0\n    End Site\n    {\n     OFFSET 0 " + b +
         " 0\n    }\n   }\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n"
         "0 0 0\n";
}

TEST(BvhReader, AutoUnitsFollowTheRestSkeletonSize) {
  for (const auto& [bone, scale] :
       {std::pair{0.42, 1.0}, std::pair{16.5, 0.0254}, std::pair{42.0, 0.01},
        std::pair{5.0, 0.01}}) {
    StatusOr<BvhDocument> doc = ParseBvhDocument(ScaledRig(bone), "units.bvh");
    ASSERT_TRUE(doc.ok()) << doc.status().ToString();
    EXPECT_DOUBLE_EQ(DetectBvhScale(*doc), scale) << "bone " << bone;
  }
}

// ---- Peer files: facts from another parser's test suite (SOURCE.txt). ----

TEST(BvhReaderPeer, MocapbankMatchesThePeerSuiteFacts) {
  std::string text;
  const std::string path = DataPath("peer/test_mocapbank.bvh");
  ASSERT_TRUE(ReadTextFile(path, &text).ok());
  StatusOr<BvhDocument> doc = ParseBvhDocument(text, path);
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  ASSERT_EQ(doc->joints.size(), 19u);  // ROOT + 18 JOINT
  EXPECT_EQ(doc->num_frames, 455);
  EXPECT_DOUBLE_EQ(doc->frame_time, 0.033333);
  EXPECT_EQ(doc->joints[0].offset, Eigen::Vector3d::Zero());
  const int elbow = doc->FindJoint("RightElbow");
  ASSERT_GE(elbow, 0);
  EXPECT_EQ(doc->joints[elbow].offset,
            Eigen::Vector3d(-2.6865, -25.0857, 1.2959));
  using C = BvhChannel;
  EXPECT_EQ(doc->joints[doc->FindJoint("LeftElbow")].channels,
            (std::vector<C>{C::kZrotation, C::kXrotation, C::kYrotation}));
  EXPECT_EQ(doc->joints[0].channels,
            (std::vector<C>{C::kXposition, C::kYposition, C::kZposition,
                            C::kZrotation, C::kXrotation, C::kYrotation}));
  // Frame 22 (0-based); rotation channel index within each joint: Z X Y.
  EXPECT_DOUBLE_EQ(doc->value(22, 0, 4), -20.98);  // Hips X
  EXPECT_DOUBLE_EQ(doc->value(22, doc->FindJoint("Chest"), 1), 17.65);  // X
  EXPECT_DOUBLE_EQ(doc->value(22, doc->FindJoint("Neck"), 1), -6.77);   // X
  EXPECT_DOUBLE_EQ(doc->value(22, doc->FindJoint("Head"), 2), 8.47);    // Y
  double sum = 0;
  for (int f = 0; f < doc->num_frames; ++f) sum += doc->value(f, 0, 0);
  EXPECT_NEAR(sum, -19735.9027, 1e-6);
  EXPECT_EQ(doc->joints[17].name, "RightKnee");

  // And through forward kinematics: the root has OFFSET 0, so its global x
  // in metres sums to the same figure / 100.
  Motion motion = BvhToMotion(*doc, 0);
  double x_sum = 0;
  for (int f = 0; f < motion.num_frames; ++f) x_sum += motion.joint(f, 0).x();
  EXPECT_NEAR(x_sum * 100, -19735.9027, 1e-2);
  EXPECT_NEAR(motion.fps, 1 / 0.033333, 1e-9);
}

TEST(BvhReaderPeer, FreebvhMatchesThePeerSuiteFacts) {
  std::string text;
  const std::string path = DataPath("peer/test_freebvh.bvh");
  ASSERT_TRUE(ReadTextFile(path, &text).ok());
  StatusOr<BvhDocument> doc = ParseBvhDocument(text, path);
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  EXPECT_EQ(doc->num_frames, 69);
  EXPECT_DOUBLE_EQ(doc->frame_time, 0.0333333);
  EXPECT_DOUBLE_EQ(doc->value(22, doc->FindJoint("mixamorig:Hips"), 0), 4.3314);
  EXPECT_EQ(doc->joints[17].name, "mixamorig:LeftHandThumb2");
  EXPECT_EQ(doc->joints[22].name, "mixamorig:LeftHandRing1");
  EXPECT_EQ(doc->joints[30].name, "mixamorig:RightForeArm");
}

// ---- Real files: bone lengths and the floor. ----

// Every bone whose length the file fixes (joints without varying position
// channels; Bandai's repeat their OFFSETs to ~1e-6 cm) keeps its frame-0 length
// in every frame. Tolerance 0.1 mm: float positions a few metres from the
// origin carry ~1e-6 m of rounding.
void ExpectRigidBones(const std::string& relative) {
  std::string text;
  const std::string path = DataPath(relative);
  ASSERT_TRUE(ReadTextFile(path, &text).ok()) << path;
  StatusOr<BvhDocument> doc = ParseBvhDocument(text, path);
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  const Motion motion = BvhToMotion(*doc, 0);
  int checked = 0;
  for (int j = 1; j < motion.num_joints(); ++j) {
    const BvhJoint& joint = doc->joints[j];
    bool translating = false;
    for (size_t c = 0; c < joint.channels.size(); ++c) {
      if (joint.channels[c] > BvhChannel::kZposition) continue;
      for (int f = 1; f < doc->num_frames; ++f) {
        if (std::abs(doc->value(f, j, c) - doc->value(0, j, c)) > 1e-3) {
          translating = true;
        }
      }
    }
    if (translating) continue;  // Bandai's Hips carries the root motion
    const int p = motion.skeleton.parents[j];
    const float rest = (motion.joint(0, j) - motion.joint(0, p)).norm();
    for (int f = 0; f < motion.num_frames; ++f) {
      const float length = (motion.joint(f, j) - motion.joint(f, p)).norm();
      ASSERT_NEAR(length, rest, 1e-4)
          << relative << " joint " << joint.name << " frame " << f;
    }
    ++checked;
  }
  EXPECT_GE(checked, motion.num_joints() - 2) << relative;
}

constexpr char kBandaiWalk[] =
    "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
    "dataset-1_walk_normal_001.bvh";

TEST(BvhReaderRealFiles, BoneLengthsAreConstantOverEveryFrame) {
  ExpectRigidBones(kBandaiWalk);
  ExpectRigidBones("cmu-iclone/All_BVH/subjects/002/002_01.bvh");
  ExpectRigidBones("cmu-iclone/All_BVH/subjects/002/002_04.bvh");
  ExpectRigidBones("peer/test_mocapbank.bvh");
  ExpectRigidBones("peer/test_freebvh.bvh");
}

// The lowest point over the take is within a few cm of the floor: the CMU
// root OFFSET rule (CC_Base_Hip OFFSET adds 1.05 m) and the Bandai rule
// (position channels replace OFFSETs) both hold.
TEST(BvhReaderRealFiles, FeetTouchTheFloorInBandaiAndCmuRigs) {
  for (const char* relative :
       {kBandaiWalk, "cmu-iclone/All_BVH/subjects/002/002_01.bvh",
        "cmu-iclone/All_BVH/subjects/002/002_03.bvh",
        "peer/test_freebvh.bvh"}) {
    StatusOr<Motion> motion = ReadBvhFile(DataPath(relative));
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    float lowest = 1e9f, highest = -1e9f;
    for (int f = 0; f < motion->num_frames; ++f) {
      for (int j = 0; j < motion->num_joints(); ++j) {
        lowest = std::min(lowest, motion->joint(f, j).y());
        highest = std::max(highest, motion->joint(f, j).y());
      }
    }
    EXPECT_NEAR(lowest, 0.0f, 0.05f) << relative;
    EXPECT_GT(highest, 1.3f) << relative;
    EXPECT_LT(highest, 2.0f) << relative;
  }
}

TEST(BvhReaderRealFiles, CmuHipRootedFileHasItsPelvisAboveTheFloor) {
  // 002_04 has root CC_Base_Hip, OFFSET (0, 105.2, 0) cm; the channels alone
  // would put the hip near y = 0.06 m.
  StatusOr<Motion> motion =
      ReadBvhFile(DataPath("cmu-iclone/All_BVH/subjects/002/002_04.bvh"));
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  EXPECT_EQ(motion->skeleton.names[0], "CC_Base_Hip");
  EXPECT_NEAR(motion->joint(1, 0).y(), 1.1, 0.15);
  EXPECT_NEAR(motion->fps, 60.0, 0.01);
}

// ---- Malformed input: every error names the file, the line, the problem.

Status ParseError(const std::string& text) {
  StatusOr<Motion> motion = ParseBvh(text, "bad.bvh");
  EXPECT_FALSE(motion.ok());
  return motion.ok() ? Status::Ok() : motion.status();
}

std::string Replace(std::string text, const std::string& from,
                    const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

void ExpectError(const std::string& text, const std::string& line,
                 const std::string& problem) {
  Status s = ParseError(text);
  EXPECT_EQ(s.code(), Status::Code::kCorruption) << s.ToString();
  EXPECT_NE(s.message().find("bad.bvh:" + line + ":"), std::string::npos)
      << s.ToString();
  EXPECT_NE(s.message().find(problem), std::string::npos) << s.ToString();
}

TEST(BvhReaderMalformed, TruncatedHierarchyIsAnError) {
  const std::string text = kTwoBone;
  ExpectError(text.substr(0, text.find("    JOINT Ankle")), "10",
              "file ends inside joint Knee");
}

TEST(BvhReaderMalformed, TruncatedMotionIsAnError) {
  const std::string text = kTwoBone;
  ExpectError(text.substr(0, text.rfind("0 0 0 0 0 0 0 0 0 0 0 0")), "24",
              "file ends after 1 of 2 frames");
}

TEST(BvhReaderMalformed, GarbageIsAnError) {
  ExpectError("\x01\x02garbage\nmore", "1", "not a BVH file");
  ExpectError("", "1", "empty file");
  ExpectError(Replace(kTwoBone, "OFFSET 0 -10 0", "OFFSET 0 -1x0 0"), "8",
              "'-1x0' is not a number");
  ExpectError(Replace(kTwoBone, "  JOINT Knee", "  BONE Knee"), "6",
              "unexpected 'BONE'");
}

TEST(BvhReaderMalformed, WrongChannelCountIsAnError) {
  ExpectError(Replace(kTwoBone, "CHANNELS 3 Xrotation Yrotation Zrotation",
                      "CHANNELS 4 Xrotation Yrotation Zrotation"),
              "9", "CHANNELS of joint Knee says 4 channels but lists 3");
  ExpectError(Replace(kTwoBone, "CHANNELS 3 Xrotation", "CHANNELS 7 Xrotation"),
              "9", "a joint has 0 to 6 channels");
  ExpectError(Replace(kTwoBone, "Yrotation Zrotation", "Xrotation Zrotation"),
              "9", "lists Xrotation twice");
}

TEST(BvhReaderMalformed, WrongValueCountPerFrameIsAnError) {
  ExpectError(Replace(kTwoBone, "10 20 30 90 90 0 0 90 90 0 0 0",
                      "10 20 30 90 90 0 0 90 90 0 0"),
              "24",
              "frame 1: expected 12 channel values, got 11 (ran out in "
              "joint Ankle)");
  ExpectError(Replace(kTwoBone, "10 20 30 90 90 0 0 90 90 0 0 0",
                      "10 20 30 90 90 0 0 90 90 0 0 0 7"),
              "24", "expected 12 channel values, got 13");
  ExpectError(std::string(kTwoBone) + "1 2 3 4 5 6 7 8 9 10 11 12\n", "26",
              "more frame lines than 'Frames: 2'");
}

TEST(BvhReaderMalformed, NanAndInfinityAreRejected) {
  ExpectError(Replace(kTwoBone, "10 20 30 90", "10 20 30 nan"), "24",
              "'nan' is not a finite number");
  ExpectError(Replace(kTwoBone, "10 20 30 90", "10 -inf 30 90"), "24",
              "value 2 (joint Hips): '-inf' is not a finite number");
  ExpectError(Replace(kTwoBone, "OFFSET 1 2 3", "OFFSET 1 NaN 3"), "4",
              "'NaN' is not a finite number");
  ExpectError(Replace(kTwoBone, "10 20 30 90", "10 20 30 1e999"), "24",
              "out of range");
}

TEST(BvhReaderMalformed, BadFrameHeaderIsAnError) {
  ExpectError(Replace(kTwoBone, "Frame Time: 0.04", "Frame Time: 0"), "23",
              "Frame Time must be positive");
  ExpectError(Replace(kTwoBone, "Frames: 2", "Frames: -2"), "22",
              "Frames: '-2' is outside");
  // A huge frame count is refused before anything is allocated.
  ExpectError(Replace(kTwoBone, "Frames: 2", "Frames: 40000000"), "22",
              "cannot fit in a file of");
  // A missing label names what came instead.
  ExpectError(Replace(kTwoBone, "Frames: 2", "Count: 2"), "22",
              "expected 'Frames:' after MOTION, found 'Count:'");
  ExpectError(Replace(kTwoBone, "Frame Time: 0.04", "Frame Rate: 0.04"), "23",
              "expected 'Time:' after 'Frame', found 'Rate:'");
}

// Some writers glue a label and its value ("Frames:2"): the same motion.
TEST(BvhReader, GluedFrameHeaderLabelsReadTheSame) {
  StatusOr<Motion> spaced = ParseBvh(kTwoBone, "spaced.bvh");
  StatusOr<Motion> glued =
      ParseBvh(Replace(Replace(kTwoBone, "Frames: 2", "Frames:2"),
                       "Frame Time: 0.04", "Frame Time:0.04"),
               "glued.bvh");
  ASSERT_TRUE(spaced.ok()) << spaced.status().ToString();
  ASSERT_TRUE(glued.ok()) << glued.status().ToString();
  EXPECT_EQ(glued->num_frames, 2);
  EXPECT_EQ(glued->fps, spaced->fps);
  EXPECT_EQ(glued->positions, spaced->positions);
}

// ---- read_frames: the first frames only, the rest not parsed ----

TEST(BvhReader, ReadFramesKeepsTheFirstFramesAndIgnoresTheRest) {
  BvhOptions all;
  all.scale_to_metres = 1;
  StatusOr<Motion> full = ParseBvh(kTwoBone, "two_bone.bvh", all);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  ASSERT_EQ(full->num_frames, 2);
  // The second frame line is damaged: only a full read sees it.
  const std::string damaged = Replace(kTwoBone, "0 0 0 0 0 0 0 0 0 0 0 0\n",
                                      "0 0 zero 0 0 0 0 0 0 0 0 0\n");
  EXPECT_FALSE(ParseBvh(damaged, "d.bvh", all).ok());
  BvhOptions first = all;
  first.read_frames = 1;
  StatusOr<Motion> one = ParseBvh(damaged, "d.bvh", first);
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  ASSERT_EQ(one->num_frames, 1);
  const size_t stride = static_cast<size_t>(full->num_joints()) * 3;
  EXPECT_EQ(one->positions,
            std::vector<float>(full->positions.begin(),
                               full->positions.begin() + stride));
  first.read_frames = -1;
  EXPECT_FALSE(ParseBvh(kTwoBone, "two_bone.bvh", first).ok());
}

TEST(BvhReaderRealFiles, ReadFramesEqualsTheFirstFramesOfAFullRead) {
  const std::string path =
      DataPath("cmu-iclone/All_BVH/subjects/002/002_01.bvh");
  StatusOr<Motion> full = ReadBvhFile(path);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  for (int64_t k : {int64_t{1}, int64_t{300}, int64_t{full->num_frames},
                    int64_t{full->num_frames} + 7}) {
    SCOPED_TRACE(k);
    BvhOptions o;
    o.read_frames = k;
    StatusOr<Motion> part = ReadBvhFile(path, o);
    ASSERT_TRUE(part.ok()) << part.status().ToString();
    const int want = static_cast<int>(std::min<int64_t>(k, full->num_frames));
    ASSERT_EQ(part->num_frames, want);
    const size_t n = static_cast<size_t>(want) * full->num_joints() * 3;
    EXPECT_TRUE(std::equal(part->positions.begin(), part->positions.end(),
                           full->positions.begin(),
                           full->positions.begin() + n));
    EXPECT_EQ(part->fps, full->fps);
  }
}

// ---- Issue 9: bounds on what a file may ask for, and safe echoes.

// Defect 2: "Frame Time: 1e6" aborted build with bad_alloc (a ~315 GB
// reserve), 1e300 grew past 3.7 GB, 1000 took 23.6 s and 1.7 GB. Every rate
// outside [1, 1000] Hz is an error naming the value and the bound; the
// bounds themselves parse.
TEST(BvhReaderBounds, FrameRatesOutsideOneToAThousandHertzAreErrors) {
  for (const char* t : {"1e6", "1e300", "1000", "1.0001", "0.0009", "1e-300"}) {
    SCOPED_TRACE(t);
    const std::string text =
        Replace(kTwoBone, "Frame Time: 0.04", std::string("Frame Time: ") + t);
    Status s = ParseError(text);
    EXPECT_NE(s.message().find("bad.bvh:23:"), std::string::npos)
        << s.ToString();
    EXPECT_NE(s.message().find("outside [1, 1000] Hz"), std::string::npos)
        << s.ToString();
    char value[32];
    std::snprintf(value, sizeof(value), "Frame Time %g s", std::atof(t));
    EXPECT_NE(s.message().find(value), std::string::npos) << s.ToString();
  }
  for (const char* t : {"1", "0.001"}) {
    StatusOr<Motion> m = ParseBvh(
        Replace(kTwoBone, "Frame Time: 0.04", std::string("Frame Time: ") + t),
        "edge.bvh");
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    EXPECT_NEAR(m->fps, 1.0 / std::atof(t), 1e-9);
  }
}

// Defect 6: values of 1e300 gave an index no reader would load. Values
// beyond 1e9 are refused where they are read; positions beyond 1e4 m after
// forward kinematics (here 1e8 cm = 1e6 m) are refused with the frame and
// the joint.
TEST(BvhReaderBounds, HugeValuesAndPositionsAreErrors) {
  ExpectError(Replace(kTwoBone, "10 20 30 90", "1e300 20 30 90"), "24",
              "1e+300 is beyond +-1e+09");
  ExpectError(Replace(kTwoBone, "OFFSET 8 0 0", "OFFSET 8 0 1e300"), "12",
              "OFFSET of joint Ankle: 1e+300 is beyond");
  Status s = ParseError(Replace(kTwoBone, "10 20 30 90", "1e8 20 30 90"));
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("bad.bvh: frame 1, joint 0: coordinate"),
            std::string::npos)
      << s.ToString();
  EXPECT_NE(s.message().find("within +-10000 m"), std::string::npos)
      << s.ToString();
}

// Defect 8: a 100 MB token is not echoed in full; control, NUL and
// non-UTF-8 bytes are escaped; UTF-16 is named.
TEST(BvhReaderBounds, EchoedTextIsCappedAndEscaped) {
  const std::string huge(100 * 1000 * 1000, 'A');
  Status s = ParseError("HIERARCHY\nROOT Hips\n{\n  " + huge + " 1 2 3\n");
  EXPECT_LT(s.message().size(), 300u) << s.message().size();
  EXPECT_NE(s.message().find("found '" + std::string(64, 'A') + "...'"),
            std::string::npos)
      << s.message();
  s = ParseError(std::string("\x1b[31mHIER\0ARCHY\xff\xfe", 17) + "\n");
  EXPECT_NE(s.message().find("found '\\x1b[31mHIER\\x00ARCHY\\xff\\xfe'"),
            std::string::npos)
      << s.message();
  for (unsigned char c : s.message()) {
    EXPECT_TRUE(c >= 0x20 && c < 0x7f) << static_cast<int>(c);
  }
  // A joint name carrying a newline cannot forge a second line.
  s = ParseError(Replace(kTwoBone, "JOINT Knee",
                         "JOINT Kn\x1b"
                         "ee\r") +
                 "garbage");
  EXPECT_EQ(s.message().find('\x1b'), std::string::npos) << s.message();
  // UTF-16, with either byte order mark, and without one.
  std::string le = "\xff\xfe", be = "\xfe\xff", bare;
  for (char c : std::string(kTwoBone)) {
    le += c, le += '\0';
    be += '\0', be += c;
    bare += c, bare += '\0';
  }
  s = ParseError(le);
  EXPECT_NE(s.message().find("bad.bvh: the file is UTF-16 text (byte order "
                             "mark FF FE"),
            std::string::npos)
      << s.message();
  EXPECT_NE(ParseError(be).message().find("byte order mark FE FF"),
            std::string::npos);
  EXPECT_NE(ParseError(bare).message().find("UTF-16 text without a byte"),
            std::string::npos);
}

TEST(BvhReaderBounds, JointsAndJointNamesAreBounded) {
  EXPECT_EQ(BvhOptions().max_joints, kMaxSkeletonJoints);
  ExpectError(Replace(kTwoBone, "JOINT Knee", "JOINT " + std::string(300, 'k')),
              "6", "is 300 bytes, over the limit of 256");
}

// ---- Frames in chunks on several threads (BvhOptions::share).

TEST(BvhReaderShared, ChunkedFramesEqualTheSerialRead) {
  for (const char* relative :
       {kBandaiWalk, "cmu-iclone/All_BVH/subjects/002/002_01.bvh",
        "peer/test_mocapbank.bvh"}) {
    SCOPED_TRACE(relative);
    const std::string path = DataPath(relative);
    std::string text;
    ASSERT_TRUE(ReadTextFile(path, &text).ok());
    StatusOr<BvhDocument> serial = ParseBvhDocument(text, path);
    ASSERT_TRUE(serial.ok()) << serial.status().ToString();
    BvhOptions shared;
    shared.share = testing::TwoThreadsBackwards();
    StatusOr<BvhDocument> chunked = ParseBvhDocument(text, path, shared);
    ASSERT_TRUE(chunked.ok()) << chunked.status().ToString();
    EXPECT_GT(serial->num_frames, 100);
    EXPECT_EQ(chunked->values, serial->values);
    const Motion a = BvhToMotion(*serial, 0);
    const Motion b = BvhToMotion(*serial, 0, shared.share);
    EXPECT_EQ(a.positions, b.positions);
    StatusOr<Motion> read = ReadBvhFile(path, shared);
    ASSERT_TRUE(read.ok());
    EXPECT_EQ(read->positions, a.positions);
  }
}

// Two bad frames in different chunks: the error is the first one's, as a
// read in order gives, though the later chunk failed first.
TEST(BvhReaderShared, TheFirstBadFrameIsTheErrorWhateverFinishesFirst) {
  std::string text = kTwoBone;
  text = Replace(text, "Frames: 2", "Frames: 300");
  const std::string frames = "Frame Time: 0.04\n";
  std::string body;
  for (int f = 0; f < 300; ++f) {
    if (f == 41) {
      body += "1 2 3 4 5 6 7 8 9 10 11 1x2\n";
    } else if (f == 250) {
      body += "1 2 3 4 5 6 7 8 9 10 11\n";
    } else {
      // Wide enough that 300 frames would fit in 200 (the size check).
      body += "0.25 0.25 0.25 0.25 0.25 0.25 0.25 0.25 0.25 0.25 0.25 " +
              std::to_string(f) + "\n";
    }
  }
  text = text.substr(0, text.find(frames) + frames.size()) + body;
  BvhOptions shared;
  shared.share = testing::TwoThreadsBackwards();
  for (const BvhOptions& o : {BvhOptions(), shared}) {
    StatusOr<BvhDocument> d = ParseBvhDocument(text, "bad.bvh", o);
    ASSERT_FALSE(d.ok());
    // Frame 42 is on line 24 + 41.
    EXPECT_NE(d.status().message().find("bad.bvh:65: frame 42, value 12 "
                                        "(joint Ankle): '1x2' is not a "
                                        "number"),
              std::string::npos)
        << d.status().ToString();
  }
  // Truncated after a bad frame: the bad frame is the error; after good
  // ones, the truncation.
  const std::string cut =
      text.substr(0, text.find("0.25 200\n") - 10 * std::strlen("0.25 "));
  for (const BvhOptions& o : {BvhOptions(), shared}) {
    StatusOr<BvhDocument> d = ParseBvhDocument(cut, "bad.bvh", o);
    ASSERT_FALSE(d.ok());
    EXPECT_NE(d.status().message().find("frame 42"), std::string::npos)
        << d.status().ToString();
    const std::string fixed = Replace(cut, " 1x2", " 12");
    d = ParseBvhDocument(fixed, "bad.bvh", o);
    ASSERT_FALSE(d.ok());
    EXPECT_NE(d.status().message().find("file ends after 200 of 300 frames"),
              std::string::npos)
        << d.status().ToString();
  }
}

}  // namespace
}  // namespace kinematch
