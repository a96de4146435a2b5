// Tests for adapters/asf_amc_reader: forward kinematics against a
// hand-worked two-bone case, units, real HDM05 files, and malformed input.
#include "adapters/asf_amc_reader.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "tests/test_data.h"

namespace kinematch {
namespace {

using ::kinematch::testing::DataPath;

// `length 0.0254`: one file unit is one metre. thigh: axis rotated 90 deg
// about z, one dof rx; shin: no axis rotation, dofs rx then rz.
constexpr char kAsf[] =
    ":version 1.10\n"
    ":name two_bone\n"
    ":units\n"
    "  mass 1.0\n"
    "  length 0.0254\n"
    "  angle deg\n"
    ":documentation\n"
    "  hand made\n"
    ":root\n"
    "  order TX TY TZ RX RY RZ\n"
    "  axis XYZ\n"
    "  position 0 0 0\n"
    "  orientation 0 0 0\n"
    ":bonedata\n"
    "  begin\n"
    "    id 1\n"
    "    name thigh\n"
    "    direction 1 0 0\n"
    "    length 2\n"
    "    axis 0 0 90 XYZ\n"
    "    dof rx\n"
    "    limits (-180 180)\n"
    "  end\n"
    "  begin\n"
    "    id 2\n"
    "    name shin\n"
    "    direction 1 0 0\n"
    "    length 3\n"
    "    axis 0 0 0 XYZ\n"
    "    dof rx rz\n"
    "    limits (-180 180)\n"
    "           (-180 180)\n"
    "  end\n"
    ":hierarchy\n"
    "  begin\n"
    "    root thigh\n"
    "    thigh shin\n"
    "  end\n";

constexpr char kAmc[] =
    "# hand made\n"
    ":FULLY-SPECIFIED\n"
    ":DEGREES\n"
    "1\n"
    "root 1 2 3 90 90 0\n"
    "thigh 90\n"
    "shin 90 90\n"
    "2\n"
    "root 0 0 0 0 0 0\n"
    "thigh 0\n"
    "shin 0 0\n";

void ExpectNear(const Eigen::Vector3f& got, const Eigen::Vector3f& want,
                float tolerance = 1e-5f) {
  EXPECT_NEAR(got.x(), want.x(), tolerance) << got.transpose();
  EXPECT_NEAR(got.y(), want.y(), tolerance) << got.transpose();
  EXPECT_NEAR(got.z(), want.z(), tolerance) << got.transpose();
}

TEST(AsfAmcReader, ForwardKinematicsMatchesHandComputedTwoBoneCase) {
  // Worked by hand. Rx90 (x,y,z) = (x,-z,y), Ry90 (x,y,z) = (z,y,-x),
  // Rz90 (x,y,z) = (-y,x,z). Rotations apply in listed order, so "RX RY"
  // with 90 90 is M_root = Ry90 * Rx90; L_root = M_root (no orientation).
  // thigh: C = Rz90, M = Rx90, L = L_root * Rz90 * Rx90 * Rz90^-1.
  //   Rz90^-1 (2,0,0) = (0,-2,0); Rx90 -> (0,0,-2); Rz90 -> (0,0,-2);
  //   Rx90 -> (0,2,0); Ry90 -> (0,2,0). Thigh end = (1,2,3) + (0,2,0)
  //   = (1,4,3). (With Rx90 * Ry90 instead it would be (-1,2,3).)
  // shin: C = I, M = Rz90 * Rx90 (rx first), L = L_thigh * M.
  //   M (3,0,0) = Rz90 (3,0,0) = (0,3,0); L_thigh's inner part leaves y
  //   alone: (0,3,0); Rx90 -> (0,0,3); Ry90 -> (3,0,0). Shin end = (4,4,3).
  // Frame 2 (all zero): root (0,0,0), thigh (2,0,0), shin (5,0,0).
  StatusOr<Motion> motion = ParseAsfAmc(kAsf, kAmc, "two.asf", "two.amc", {});
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  ASSERT_EQ(motion->num_joints(), 3);
  ASSERT_EQ(motion->num_frames, 2);
  EXPECT_EQ(motion->fps, 120);
  EXPECT_EQ(motion->skeleton.names,
            (std::vector<std::string>{"root", "thigh", "shin"}));
  EXPECT_EQ(motion->skeleton.parents, (std::vector<int>{-1, 0, 1}));
  ExpectNear(motion->joint(0, 0), {1, 2, 3});
  ExpectNear(motion->joint(0, 1), {1, 4, 3});
  ExpectNear(motion->joint(0, 2), {4, 4, 3});
  ExpectNear(motion->joint(1, 1), {2, 0, 0});
  ExpectNear(motion->joint(1, 2), {5, 0, 0});
  ExpectNear(motion->skeleton.offsets[2], {3, 0, 0});
}

TEST(AsfAmcReader, RadiansGiveTheSameAnswer) {
  std::string asf = kAsf;
  asf.replace(asf.find("angle deg"), 9, "angle rad");
  asf.replace(asf.find("axis 0 0 90 XYZ"), 15,
              "axis 0 0 1.5707963267948966 XYZ");
  const std::string amc =
      "1\nroot 1 2 3 1.5707963267948966 1.5707963267948966 0\n"
      "thigh 1.5707963267948966\nshin 1.5707963267948966 "
      "1.5707963267948966\n";
  StatusOr<Motion> motion = ParseAsfAmc(asf, amc, "rad.asf", "rad.amc", {});
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  ExpectNear(motion->joint(0, 2), {4, 4, 3});
}

TEST(AsfAmcReader, LengthUnitConvertsToMetres) {
  // :units length 0.45 -> metres = value / 0.45 * 0.0254.
  std::string asf = kAsf;
  asf.replace(asf.find("length 0.0254"), 13, "length 0.45");
  AmcOptions options;
  options.fps = 30;
  StatusOr<Motion> motion = ParseAsfAmc(asf, kAmc, "u.asf", "u.amc", options);
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  const float k = 0.0254f / 0.45f;
  ExpectNear(motion->joint(0, 2), {4 * k, 4 * k, 3 * k});
  EXPECT_EQ(motion->fps, 30);
}

// ---- Real HDM05 files ----

constexpr const char* kHdmFiles[] = {
    "hdm05/train/1/HDM_bd_depositFloorR_001_120.amc",
    "hdm05/train/1/HDM_bk_depositFloorR_007_120.amc",
    "hdm05/train/5/HDM_dg_jogLeftCircle4StepsRstart_008_120.amc",
};

TEST(AsfAmcReaderRealFiles, FindsTheActorsAsfBesideTheAmc) {
  StatusOr<std::string> asf = FindAsfForAmc(DataPath(kHdmFiles[1]));
  ASSERT_TRUE(asf.ok()) << asf.status().ToString();
  EXPECT_EQ(std::filesystem::path(*asf).filename(), "HDM_bk.asf");
}

// Bone length = |end - start| stays at its ASF length in every frame.
// Tolerance 0.1 mm (float positions).
TEST(AsfAmcReaderRealFiles, BoneLengthsAreConstantOverEveryFrame) {
  for (const char* relative : kHdmFiles) {
    StatusOr<Motion> motion = ReadAmcFile(DataPath(relative));
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    ASSERT_EQ(motion->num_joints(), 31);
    EXPECT_GT(motion->num_frames, 100);
    for (int j = 1; j < motion->num_joints(); ++j) {
      const int p = motion->skeleton.parents[j];
      const float rest = motion->skeleton.offsets[j].norm();
      for (int f = 0; f < motion->num_frames; ++f) {
        const float length = (motion->joint(f, j) - motion->joint(f, p)).norm();
        ASSERT_NEAR(length, rest, 1e-4)
            << relative << " " << motion->skeleton.names[j] << " frame " << f;
      }
    }
  }
}

TEST(AsfAmcReaderRealFiles, StandsOnTheFloorWithHumanHeight) {
  for (const char* relative : kHdmFiles) {
    StatusOr<Motion> motion = ReadAmcFile(DataPath(relative));
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    const Skeleton& sk = motion->skeleton;
    float lowest = 1e9f;
    for (int f = 0; f < motion->num_frames; ++f) {
      for (int j = 0; j < motion->num_joints(); ++j) {
        lowest = std::min(lowest, motion->joint(f, j).y());
      }
    }
    EXPECT_NEAR(lowest, 0.0f, 0.05f) << relative;
    // First frame: skull base (end of upperneck) 1.3-1.8 m up, above the
    // pelvis, above the ankles.
    const float head = motion->joint(0, sk.Find("upperneck")).y();
    const float pelvis = motion->joint(0, 0).y();
    const float ankle = motion->joint(0, sk.Find("ltibia")).y();
    EXPECT_GT(head, 1.3f) << relative;
    EXPECT_LT(head, 1.8f) << relative;
    EXPECT_GT(head, pelvis);
    EXPECT_GT(pelvis, ankle);
  }
}

// ---- Malformed input: errors name the file, the line and the problem ----

void ExpectError(const std::string& asf, const std::string& amc,
                 const std::string& where, const std::string& problem) {
  StatusOr<Motion> motion = ParseAsfAmc(asf, amc, "bad.asf", "bad.amc", {});
  ASSERT_FALSE(motion.ok());
  const std::string& m = motion.status().message();
  EXPECT_NE(m.find(where), std::string::npos) << m;
  EXPECT_NE(m.find(problem), std::string::npos) << m;
}

std::string Replace(std::string text, const std::string& from,
                    const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(AsfAmcReaderMalformed, UnknownBoneInAmcIsAnError) {
  ExpectError(kAsf, Replace(kAmc, "thigh 0\n", "femur 0\n"),
              "bad.amc:10:", "unknown bone 'femur'");
}

TEST(AsfAmcReaderMalformed, WrongValueCountIsAnError) {
  ExpectError(kAsf, Replace(kAmc, "shin 90 90", "shin 90"),
              "bad.amc:7:", "expected 2 values for bone shin, got 1");
  ExpectError(kAsf, Replace(kAmc, "root 1 2 3 90 90 0", "root 1 2 3 90 90"),
              "bad.amc:5:", "expected 6 values for bone root, got 5");
}

TEST(AsfAmcReaderMalformed, FrameMissingABoneIsAnError) {
  ExpectError(kAsf, Replace(kAmc, "thigh 0\n", ""),
              "bad.amc:8:", "frame 2 is missing bone thigh");
}

TEST(AsfAmcReaderMalformed, TruncatedFilesAreErrors) {
  const std::string asf = kAsf;
  ExpectError(asf.substr(0, asf.find(":hierarchy")), kAmc,
              "bad.asf:", "missing section :hierarchy");
  ExpectError(asf.substr(0, asf.find("    dof rx rz")), kAmc,
              "bad.asf:29:", "file ends inside bone shin");
  const std::string amc = kAmc;
  ExpectError(kAsf, amc.substr(0, amc.rfind(" 0\n")),
              "bad.amc:11:", "expected 2 values for bone shin, got 1");
  ExpectError(kAsf, ":FULLY-SPECIFIED\n", "bad.amc:", "no frames");
}

TEST(AsfAmcReaderMalformed, GarbageIsAnError) {
  ExpectError("garbage\n", kAmc, "bad.asf:1:", "not an ASF file");
  ExpectError(kAsf, "hello world\n", "bad.amc:1:", "not an AMC file");
  ExpectError(kAsf, Replace(kAmc, "thigh 90", "thigh 9o"),
              "bad.amc:6:", "'9o' is not a number");
  ExpectError(kAsf, Replace(kAmc, "2\nroot", "3\nroot"),
              "bad.amc:8:", "frame 3 follows frame 1");
}

TEST(AsfAmcReaderMalformed, NanAndInfinityAreRejected) {
  ExpectError(kAsf, Replace(kAmc, "thigh 90", "thigh nan"),
              "bad.amc:6:", "'nan' is not a finite number");
  ExpectError(Replace(kAsf, "length 2", "length inf"), kAmc,
              "bad.asf:19:", "'inf' is not a finite number");
}

TEST(AsfAmcReaderMalformed, BadUnitsAreErrors) {
  ExpectError(Replace(kAsf, "length 0.0254", "length 0"), kAmc,
              "bad.asf:5:", "bad units: 'length' needs one positive number");
  ExpectError(Replace(kAsf, "length 0.0254", "length abc"), kAmc,
              "bad.asf:5:", "bad units");
  ExpectError(Replace(kAsf, "angle deg", "angle grad"), kAmc, "bad.asf:6:",
              "bad units: 'angle' must be deg or rad, got 'grad'");
}

TEST(AsfAmcReaderMalformed, BadSkeletonIsAnError) {
  ExpectError(Replace(kAsf, "thigh shin", "thigh calf"), kAmc,
              "bad.asf:37:", "unknown bone 'calf'");
  ExpectError(Replace(kAsf, "    thigh shin\n", ""), kAmc,
              "bad.asf:24:", "bone shin is not in :hierarchy");
  ExpectError(Replace(kAsf, "axis 0 0 90 XYZ", "axis 0 0 90 XYQ"), kAmc,
              "bad.asf:20:", "axis order of bone thigh");
}

TEST(AsfAmcReaderMalformed, MissingAsfIsNotFound) {
  const std::string dir = ::kinematch::testing::TempDir() + "/no_asf";
  std::filesystem::create_directories(dir);
  const std::string amc_path = dir + "/HDM_zz_walk_001_120.amc";
  std::ofstream(amc_path) << kAmc;
  StatusOr<Motion> motion = ReadAmcFile(amc_path);
  ASSERT_FALSE(motion.ok());
  EXPECT_EQ(motion.status().code(), Status::Code::kNotFound);
  EXPECT_NE(motion.status().message().find(amc_path), std::string::npos);
  EXPECT_NE(motion.status().message().find("HDM_zz.asf"), std::string::npos)
      << motion.status().message();
  motion = ReadAmcFile(amc_path, dir + "/absent.asf");
  ASSERT_FALSE(motion.ok());
  EXPECT_NE(motion.status().message().find("absent.asf"), std::string::npos);
}

// ---- read_frames: the first frames only, the rest not parsed ----

TEST(AsfAmcReader, ReadFramesKeepsTheFirstFramesAndIgnoresTheRest) {
  AmcOptions all;
  StatusOr<Motion> full = ParseAsfAmc(kAsf, kAmc, "a.asf", "a.amc", all);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  ASSERT_EQ(full->num_frames, 2);
  AmcOptions first;
  first.read_frames = 1;
  // Frame 2 is damaged: only a full read sees it.
  const std::string damaged = Replace(kAmc, "thigh 0\n", "femur 0\n");
  EXPECT_FALSE(ParseAsfAmc(kAsf, damaged, "a.asf", "a.amc", all).ok());
  StatusOr<Motion> one = ParseAsfAmc(kAsf, damaged, "a.asf", "a.amc", first);
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  ASSERT_EQ(one->num_frames, 1);
  const size_t stride = static_cast<size_t>(full->num_joints()) * 3;
  EXPECT_EQ(std::vector<float>(one->positions.begin(), one->positions.end()),
            std::vector<float>(full->positions.begin(),
                               full->positions.begin() + stride));
}

TEST(AsfAmcReaderRealFiles, ReadFramesEqualsTheFirstFramesOfAFullRead) {
  StatusOr<Motion> full = ReadAmcFile(DataPath(kHdmFiles[0]));
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  for (int64_t k : {int64_t{1}, int64_t{100}, int64_t{full->num_frames},
                    int64_t{full->num_frames} + 50}) {
    SCOPED_TRACE(k);
    AmcOptions o;
    o.read_frames = k;
    StatusOr<Motion> part = ReadAmcFile(DataPath(kHdmFiles[0]), "", o);
    ASSERT_TRUE(part.ok()) << part.status().ToString();
    const int want = static_cast<int>(std::min<int64_t>(k, full->num_frames));
    ASSERT_EQ(part->num_frames, want);
    const size_t n = static_cast<size_t>(want) * full->num_joints() * 3;
    EXPECT_TRUE(std::equal(part->positions.begin(), part->positions.end(),
                           full->positions.begin(),
                           full->positions.begin() + n));
    EXPECT_EQ(part->skeleton.names, full->skeleton.names);
  }
}

// ---- Issue 9: bounds and safe echoes.

// Defect 2: --amc-fps 1e-6 aborted build with bad_alloc. The AMC rate must
// lie in [1, 1000] Hz; the message names the value and the bound.
TEST(AsfAmcReaderBounds, FrameRatesOutsideOneToAThousandHertzAreRefused) {
  for (double fps : {1e-6, 0.5, 1000.5, 1e300}) {
    SCOPED_TRACE(fps);
    AmcOptions o;
    o.fps = fps;
    StatusOr<Motion> m = ParseAsfAmc(kAsf, kAmc, "a.asf", "a.amc", o);
    ASSERT_FALSE(m.ok());
    EXPECT_EQ(m.status().code(), Status::Code::kInvalidArgument);
    char want[64];
    std::snprintf(want, sizeof(want), "AMC frame rate %g Hz is outside", fps);
    EXPECT_NE(m.status().message().find(want), std::string::npos)
        << m.status().message();
    EXPECT_NE(m.status().message().find("[1, 1000] Hz"), std::string::npos);
  }
  for (double fps : {1.0, 1000.0}) {
    AmcOptions o;
    o.fps = fps;
    StatusOr<Motion> m = ParseAsfAmc(kAsf, kAmc, "a.asf", "a.amc", o);
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    EXPECT_EQ(m->fps, fps);
  }
}

// Defect 6: a root translation of 1e300 (or a length unit that scales
// inches to 1e300 m) is refused after forward kinematics, naming the frame.
TEST(AsfAmcReaderBounds, PositionsBeyondTenKilometresAreErrors) {
  StatusOr<Motion> m =
      ParseAsfAmc(kAsf, Replace(kAmc, "root 1 2 3", "root 1e300 2 3"), "a.asf",
                  "a.amc", {});
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("a.amc: frame 1, joint 0: coordinate"),
            std::string::npos)
      << m.status().message();
  EXPECT_NE(m.status().message().find("within +-10000 m"), std::string::npos);
}

// Defect 8: echoed text is escaped and cut; UTF-16 is named.
TEST(AsfAmcReaderBounds, EchoedTextIsCappedAndEscaped) {
  const std::string evil =
      std::string("\x1b[2J\0", 5) + std::string(5000, 'z') + "\n";
  StatusOr<Motion> m = ParseAsfAmc(evil, kAmc, "a.asf", "a.amc", {});
  ASSERT_FALSE(m.ok());
  const std::string& msg = m.status().message();
  EXPECT_NE(msg.find("found '\\x1b[2J\\x00zzz"), std::string::npos) << msg;
  EXPECT_LT(msg.size(), 200u) << msg;
  m = ParseAsfAmc(kAsf, Replace(kAmc, "thigh 0\n", "th\x07igh 0\n"), "a.asf",
                  "a.amc", {});
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("unknown bone 'th\\x07igh'"),
            std::string::npos)
      << m.status().message();
  std::string utf16 = "\xff\xfe";
  for (char c : std::string(kAsf)) utf16 += c, utf16 += '\0';
  m = ParseAsfAmc(utf16, kAmc, "a.asf", "a.amc", {});
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("a.asf: the file is UTF-16 text"),
            std::string::npos)
      << m.status().message();
}

}  // namespace
}  // namespace kinematch
