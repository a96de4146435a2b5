#include "core/motion.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>

#include "core/escape.h"

namespace kinematch {

int64_t FindBadPosition(const float* p, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    // Written so that NaN fails too.
    if (!(std::abs(p[i]) <= kMaxPositionMetres)) return static_cast<int64_t>(i);
  }
  return -1;
}

Status CheckMotionPositions(const Motion& motion) {
  const int64_t bad =
      FindBadPosition(motion.positions.data(), motion.positions.size());
  if (bad < 0) return Status::Ok();
  const int joints = std::max(1, motion.num_joints());
  const int64_t frame = bad / (3 * joints);
  const int joint = static_cast<int>(bad / 3 % joints);
  char buffer[160];
  std::snprintf(
      buffer, sizeof(buffer),
      "frame %lld, joint %d: coordinate %g m is %s (positions must "
      "lie within +-%g m)",
      static_cast<long long>(frame + 1), joint,
      static_cast<double>(motion.positions[bad]),
      std::isfinite(motion.positions[bad]) ? "too far out" : "not finite",
      static_cast<double>(kMaxPositionMetres));
  std::string message = buffer;
  if (joint < static_cast<int>(motion.skeleton.names.size())) {
    message += " [joint " + EscapeText(motion.skeleton.names[joint]) + "]";
  }
  return Status::InvalidArgument(message);
}

int Skeleton::Find(const std::string& name) const {
  for (int j = 0; j < num_joints(); ++j) {
    if (names[j] == name) return j;
  }
  return -1;
}

namespace {
struct BodyInfo {
  const char* name;
  int parent;
};
constexpr std::array<BodyInfo, kBodyJointCount> kBodyInfo = {{
    {"pelvis", -1},          {"lower_back", kPelvis}, {"chest", kLowerBack},
    {"neck", kChest},        {"head", kNeck},         {"l_shoulder", kChest},
    {"l_elbow", kLShoulder}, {"l_wrist", kLElbow},    {"r_shoulder", kChest},
    {"r_elbow", kRShoulder}, {"r_wrist", kRElbow},    {"l_hip", kPelvis},
    {"l_knee", kLHip},       {"l_ankle", kLKnee},     {"l_toe", kLAnkle},
    {"r_hip", kPelvis},      {"r_knee", kRHip},       {"r_ankle", kRKnee},
    {"r_toe", kRAnkle},
}};
}  // namespace

const char* BodyJointName(int body_joint) {
  assert(body_joint >= 0 && body_joint < kBodyJointCount);
  return kBodyInfo[body_joint].name;
}

int BodyJointParent(int body_joint) {
  assert(body_joint >= 0 && body_joint < kBodyJointCount);
  return kBodyInfo[body_joint].parent;
}

BodyMotion ExtractBody(const Motion& motion, const std::vector<int>& mapping) {
  assert(static_cast<int>(mapping.size()) == kBodyJointCount);
  BodyMotion out;
  out.fps = motion.fps;
  out.num_frames = motion.num_frames;
  out.positions.resize(static_cast<size_t>(motion.num_frames) *
                       kBodyJointCount * 3);
  for (int f = 0; f < motion.num_frames; ++f) {
    const float* src = motion.frame(f);
    float* dst =
        out.positions.data() + static_cast<size_t>(f) * kBodyJointCount * 3;
    for (int b = 0; b < kBodyJointCount; ++b) {
      assert(mapping[b] >= 0 && mapping[b] < motion.num_joints());
      for (int k = 0; k < 3; ++k) dst[3 * b + k] = src[3 * mapping[b] + k];
    }
  }
  return out;
}

BodyMotion CropBody(const BodyMotion& body, int a, int b) {
  BodyMotion out;
  out.fps = body.fps;
  out.num_frames = b - a;
  const size_t stride = kBodyJointCount * 3;
  out.positions.assign(body.positions.begin() + a * stride,
                       body.positions.begin() + b * stride);
  return out;
}

BodyMotion Resample(const BodyMotion& motion, double fps) {
  assert(fps > 0);
  BodyMotion out;
  out.fps = fps;
  if (motion.num_frames == 0 || motion.fps <= 0) return out;
  if (std::abs(motion.fps - fps) < 1e-9) return motion;
  const double duration = (motion.num_frames - 1) / motion.fps;
  const int n = static_cast<int>(std::floor(duration * fps + 1e-9)) + 1;
  const int stride = kBodyJointCount * 3;
  out.num_frames = n;
  out.positions.resize(static_cast<size_t>(n) * stride);
  for (int i = 0; i < n; ++i) {
    const double src = i * motion.fps / fps;
    int a = static_cast<int>(std::floor(src));
    if (a >= motion.num_frames - 1) a = motion.num_frames - 1;
    const int b = a + 1 < motion.num_frames ? a + 1 : a;
    const float w = static_cast<float>(src - a);
    const float* pa = motion.positions.data() + static_cast<size_t>(a) * stride;
    const float* pb = motion.positions.data() + static_cast<size_t>(b) * stride;
    float* dst = out.positions.data() + static_cast<size_t>(i) * stride;
    for (int k = 0; k < stride; ++k) dst[k] = pa[k] + w * (pb[k] - pa[k]);
  }
  return out;
}

}  // namespace kinematch
