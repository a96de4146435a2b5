// core/motion.h: the motion model every other part of kinematch shares.
//
// A Motion is a skeleton plus global joint positions over time, in metres with
// Y up, as produced by forward kinematics in adapters/ (BVH, ASF/AMC) or as
// received on the wire. Data layout, stated once: positions are
// frames x joints x 3, row-major, contiguous:
//   positions[(f * num_joints + j) * 3 + k], k = 0 (x), 1 (y), 2 (z).
//
// The canonical body (Body) is the small set of named joints that rigs are
// mapped onto so that queries and databases of different rigs compare. A
// BodyMotion holds positions of those joints only, in the same layout with
// num_joints == kBodyJointCount.
//
// Thread safety: plain values; const access from many threads is safe.

#ifndef KINEMATCH_CORE_MOTION_H_
#define KINEMATCH_CORE_MOTION_H_

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/status.h"

namespace kinematch {

// Limits on what outside input (files, the wire) may ask of memory and time.
// Every reader and the live session manager checks them and names the value
// and the bound when it refuses.
//   - Frame rates: [kMinSourceFps, kMaxSourceFps] Hz. The features are
//     resampled to at most 1000 Hz (NormalizeOptions::IsValid), so one source
//     frame yields at most 1000 feature frames; a rate of 1e-6 Hz would ask for
//     billions.
//   - Joints per skeleton: at most kMaxSkeletonJoints (a rig with fingers and
//     face has a few hundred).
//   - Positions: |coordinate| <= kMaxPositionMetres (a 10 km room): beyond it
//     squares and sums overflow float and results are meaningless.
inline constexpr double kMinSourceFps = 1.0;
inline constexpr double kMaxSourceFps = 1000.0;
inline constexpr int kMaxSkeletonJoints = 1000;
inline constexpr float kMaxPositionMetres = 1e4f;

// True when fps lies in [kMinSourceFps, kMaxSourceFps] (false for NaN).
inline bool SourceFpsInRange(double fps) {
  return fps >= kMinSourceFps && fps <= kMaxSourceFps;
}
// Index of the first of n floats that is not finite or beyond
// kMaxPositionMetres, or -1 when all are fine.
int64_t FindBadPosition(const float* p, size_t n);

// A double as a float, +-infinity beyond float range (a plain cast of an
// out-of-range double is undefined behaviour). Readers convert with it, then
// CheckMotionPositions() refuses what is out of bounds.
inline float ClampToFloat(double v) {
  constexpr double kMax = std::numeric_limits<float>::max();
  if (v > kMax) return std::numeric_limits<float>::infinity();
  if (v < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);
}

inline Eigen::Vector3f ClampToFloat(const Eigen::Vector3d& v) {
  return Eigen::Vector3f(ClampToFloat(v.x()), ClampToFloat(v.y()),
                         ClampToFloat(v.z()));
}

struct Motion;
// OK, or InvalidArgument naming the first frame, joint and value beyond
// kMaxPositionMetres (or not finite).
Status CheckMotionPositions(const Motion& motion);

// The rig as a tree of named points. parents[j] < j for every non-root joint
// (file order is a topological order), parents[root] == -1.
struct Skeleton {
  std::vector<std::string> names;
  std::vector<int> parents;
  // Rest offset of each joint from its parent, metres (root: its rest
  // position). Used for bone lengths and for writing BVH.
  std::vector<Eigen::Vector3f> offsets;

  int num_joints() const { return static_cast<int>(names.size()); }
  // Index of the joint called `name`, or -1.
  int Find(const std::string& name) const;
};

struct Motion {
  Skeleton skeleton;
  double fps = 0;  // frames per second
  int num_frames = 0;
  std::vector<float> positions;  // frames x joints x 3, metres, Y up

  int num_joints() const { return skeleton.num_joints(); }
  const float* frame(int f) const {
    return positions.data() + static_cast<size_t>(f) * num_joints() * 3;
  }
  Eigen::Vector3f joint(int f, int j) const {
    const float* p = frame(f) + 3 * j;
    return Eigen::Vector3f(p[0], p[1], p[2]);
  }
};

// Canonical body joints. Names follow anatomy: an ASF bone maps by its end
// point (lfemur ends at the knee), a BVH joint by its own position.
enum Body : int {
  kPelvis = 0,
  kLowerBack,
  kChest,
  kNeck,
  kHead,
  kLShoulder,
  kLElbow,
  kLWrist,
  kRShoulder,
  kRElbow,
  kRWrist,
  kLHip,
  kLKnee,
  kLAnkle,
  kLToe,
  kRHip,
  kRKnee,
  kRAnkle,
  kRToe,
  kBodyJointCount
};

// "pelvis", "lower_back", ..., "r_toe".
const char* BodyJointName(int body_joint);
// Parent in the canonical tree (-1 for the pelvis). Every parent index is
// smaller than its child's.
int BodyJointParent(int body_joint);

// A motion restricted to the canonical body: num_joints == kBodyJointCount,
// same layout and units as Motion::positions.
struct BodyMotion {
  double fps = 0;
  int num_frames = 0;
  std::vector<float> positions;  // frames x kBodyJointCount x 3

  Eigen::Vector3f joint(int f, int j) const {
    const float* p =
        positions.data() + (static_cast<size_t>(f) * kBodyJointCount + j) * 3;
    return Eigen::Vector3f(p[0], p[1], p[2]);
  }
};

// Copies the mapped joints: mapping[b] is the Motion joint index for body
// joint b. REQUIRES: mapping.size() == kBodyJointCount, every index valid.
BodyMotion ExtractBody(const Motion& motion, const std::vector<int>& mapping);

// Linear resampling in time to `fps` (the first frame is kept; the last
// output frame is the last one that does not extrapolate). REQUIRES: fps > 0.
BodyMotion Resample(const BodyMotion& motion, double fps);

// Frames [a, b) of a body motion, at its rate. REQUIRES: 0 <= a < b <=
// body.num_frames.
BodyMotion CropBody(const BodyMotion& body, int a, int b);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_MOTION_H_
