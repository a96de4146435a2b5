#include "core/features.h"

#include <algorithm>
#include <cassert>
#include <cctype>
#include <cmath>

#include "core/enum_names.h"

namespace kinematch {

namespace {

// Root channels are scaled to a quarter second: a walking pelvis moves about
// 0.3 body sizes in that time, comparable with the pose coordinates.
constexpr float kRootSeconds = 0.25f;
constexpr float kPi = 3.14159265358979f;
// Pelvis speed over the turn window (body sizes per second) from which a
// heading change counts fully as a turn (a walk is 0.5-0.9; measured, see
// docs/design.md "Turns").
constexpr float kTurnFullSpeed = 0.5f;

float Dist(const float* body, int a, int b) {
  const float dx = body[3 * a] - body[3 * b];
  const float dy = body[3 * a + 1] - body[3 * b + 1];
  const float dz = body[3 * a + 2] - body[3 * b + 2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

float WrapAngle(float a) {
  while (a > kPi) a -= 2 * kPi;
  while (a < -kPi) a += 2 * kPi;
  return a;
}

// Heading (yaw about +Y) of the body's facing direction: perpendicular to
// the sum of the hip and shoulder lines (left minus right), in the XZ plane.
float Heading(const float* body) {
  const float lx = (body[3 * kLHip] - body[3 * kRHip]) +
                   (body[3 * kLShoulder] - body[3 * kRShoulder]);
  const float lz = (body[3 * kLHip + 2] - body[3 * kRHip + 2]) +
                   (body[3 * kLShoulder + 2] - body[3 * kRShoulder + 2]);
  // In a Y-up right-handed frame a body facing +Z has its left side on +X.
  // Rotating (x, z) by the returned yaw (see Emit) maps `left` onto +X.
  return std::atan2(-lz, lx);
}

// Heading of the pelvis alone (the hip line), for the turn channel: the
// shoulders twist against the hips in many actions (elbow to knee, throws),
// which is not a turn of the body.
float PelvisHeading(const float* body) {
  const float lx = body[3 * kLHip] - body[3 * kRHip];
  const float lz = body[3 * kLHip + 2] - body[3 * kRHip + 2];
  return std::atan2(-lz, lx);
}

}  // namespace

const std::vector<int>& FeatureJoints(FeatureSet set) {
  static const std::vector<int> f15 = {kLWrist, kRWrist, kLAnkle, kRAnkle,
                                       kHead};
  static const std::vector<int> f30 = {kLWrist, kRWrist, kLAnkle, kRAnkle,
                                       kHead,   kLElbow, kRElbow, kLKnee,
                                       kRKnee,  kChest};
  static const std::vector<int> f39 = {
      kLWrist, kRWrist, kLAnkle, kRAnkle,    kHead,      kLElbow,   kRElbow,
      kLKnee,  kRKnee,  kChest,  kLShoulder, kRShoulder, kLowerBack};
  static const std::vector<int> all = [] {
    std::vector<int> v;
    for (int b = 1; b < kBodyJointCount; ++b) v.push_back(b);
    return v;
  }();
  switch (set) {
    case FeatureSet::kF15:
      return f15;
    case FeatureSet::kF30:
      return f30;
    case FeatureSet::kF39:
      return f39;
    case FeatureSet::kAll:
      return all;
  }
  return f15;
}

bool NormalizeOptions::IsValid(std::string* error) const {
  if (!(fps > 0 && fps <= 1000)) {
    *error = "feature fps must be in (0, 1000]";
    return false;
  }
  if (!(root_weight >= 0 && std::isfinite(root_weight))) {
    *error = "root_weight must be finite and >= 0";
    return false;
  }
  if (!(turn_weight >= 0 && std::isfinite(turn_weight))) {
    *error = "turn_weight must be finite and >= 0";
    return false;
  }
  if (!(turn_seconds >= 0 && turn_seconds <= 10)) {
    *error = "turn_seconds must be in [0, 10]";
    return false;
  }
  if (!(turn_rate_cap >= 0 && std::isfinite(turn_rate_cap))) {
    *error = "turn_rate_cap must be finite and >= 0 (0 = no cap)";
    return false;
  }
  return true;
}

float BodySize(const float* body) {
  const float leg =
      0.5f * (Dist(body, kLHip, kLKnee) + Dist(body, kLKnee, kLAnkle) +
              Dist(body, kRHip, kRKnee) + Dist(body, kRKnee, kRAnkle));
  const float spine = Dist(body, kPelvis, kLowerBack) +
                      Dist(body, kLowerBack, kChest) +
                      Dist(body, kChest, kNeck) + Dist(body, kNeck, kHead);
  return leg + spine;
}

FrameNormalizer::FrameNormalizer(const NormalizeOptions& options,
                                 double source_fps)
    : options_(options), source_fps_(source_fps) {
  assert(source_fps > 0);
  prev_in_.resize(kBodyJointCount * 3);
  interp_.resize(kBodyJointCount * 3);
  prev_body_.resize(kBodyJointCount * 3);
  turn_frames_ = std::max(
      1, static_cast<int>(std::lround(options.turn_seconds * options.fps)));
  yaw_ring_.assign(turn_frames_ + 1, 0.0);
  turn_step_cap_ = static_cast<float>(options.turn_rate_cap / options.fps);
  pelvis_ring_.assign(2 * (turn_frames_ + 1), 0.0f);
}

int FrameNormalizer::Push(const float* body, std::vector<float>* features,
                          std::vector<float>* tracks) {
  const int k = frames_in_++;
  const int before = frames_out_;
  if (k == 0) {
    body_size_ = std::max(BodySize(body), 1e-3f);
  }
  if (std::abs(source_fps_ - options_.fps) < 1e-9) {
    Emit(body, features, tracks);
  } else {
    // Output frame i sits at source frame t_i = i * source_fps / fps. Emit
    // every output whose time lies in (k-1, k], interpolating linearly.
    const double step = source_fps_ / options_.fps;
    // Bounded work per source frame whatever the rates (callers keep
    // source_fps in [kMinSourceFps, kMaxSourceFps], so this never binds
    // for them): a backlog is emitted by the following pushes.
    const int max_out =
        static_cast<int>(std::ceil(options_.fps / kMinSourceFps) + 2);
    while (frames_out_ - before < max_out) {
      const double t = frames_out_ * step;
      if (t > k + 1e-9) break;
      if (k == 0 || t <= k - 1) {
        // Only frame 0 (t == 0) takes this branch: t > k - 1 otherwise.
        Emit(body, features, tracks);
        continue;
      }
      const float w = static_cast<float>(t - (k - 1));
      for (int i = 0; i < kBodyJointCount * 3; ++i) {
        interp_[i] = prev_in_[i] + w * (body[i] - prev_in_[i]);
      }
      Emit(interp_.data(), features, tracks);
    }
    std::copy(body, body + kBodyJointCount * 3, prev_in_.begin());
  }
  return frames_out_ - before;
}

float FrameNormalizer::CapTurn(float delta) const {
  if (turn_step_cap_ <= 0) return delta;
  return std::clamp(delta, -turn_step_cap_, turn_step_cap_);
}

void FrameNormalizer::Emit(const float* body, std::vector<float>* features,
                           std::vector<float>* tracks) {
  const std::vector<int>& joints = FeatureJoints(options_.feature_set);
  const float inv = 1.0f / body_size_;
  const float yaw = Heading(body);
  const float pelvis_yaw = PelvisHeading(body);
  const float c = std::cos(yaw), s = std::sin(yaw);
  // Rotation by -yaw about +Y applied to (x, z).
  auto rotate = [c, s](float x, float z, float* ox, float* oz) {
    *ox = c * x - s * z;
    *oz = s * x + c * z;
  };
  const float px = body[3 * kPelvis], py = body[3 * kPelvis + 1],
              pz = body[3 * kPelvis + 2];
  for (int b : joints) {
    float x, z;
    rotate(body[3 * b] - px, body[3 * b + 2] - pz, &x, &z);
    features->push_back(x * inv);
    features->push_back((body[3 * b + 1] - py) * inv);
    features->push_back(z * inv);
  }
  for (int b : joints) {
    const int p = BodyJointParent(b);
    float x, z;
    rotate(body[3 * b] - body[3 * p], body[3 * b + 2] - body[3 * p + 2], &x,
           &z);
    tracks->push_back(x * inv);
    tracks->push_back((body[3 * b + 1] - body[3 * p + 1]) * inv);
    tracks->push_back(z * inv);
  }
  // Root channels.
  const float w = options_.root_weight;
  const float floor_y = std::min(body[3 * kLAnkle + 1], body[3 * kRAnkle + 1]);
  float fwd = 0, lat = 0, yaw_rate = 0;
  if (frames_out_ > 0) {
    const float scale = static_cast<float>(options_.fps) * kRootSeconds * inv;
    rotate(px - prev_body_[3 * kPelvis], pz - prev_body_[3 * kPelvis + 2], &lat,
           &fwd);
    fwd *= scale;
    lat *= scale;
    if (turn_frames_ == 1) {
      yaw_rate = CapTurn(WrapAngle(yaw - prev_yaw_)) *
                 static_cast<float>(options_.fps) * kRootSeconds;
    } else {
      // Mean rate over the last min(frames_out_, turn_frames_) frames.
      unwrapped_yaw_ += CapTurn(WrapAngle(pelvis_yaw - prev_pelvis_yaw_));
      const int k = std::min(frames_out_, turn_frames_);
      const int ring = turn_frames_ + 1;
      const int back = (frames_out_ - k) % ring;
      const double before = yaw_ring_[back];
      yaw_rate = static_cast<float>((unwrapped_yaw_ - before) / k *
                                    options_.fps * kRootSeconds);
      // A turn is a change of the direction of travel: turning on the spot
      // (a throw, a twist) counts in proportion to the pelvis' speed over
      // the window, in full from kTurnFullSpeed on.
      const float dx = px - pelvis_ring_[2 * back];
      const float dz = pz - pelvis_ring_[2 * back + 1];
      const float speed = std::sqrt(dx * dx + dz * dz) * inv *
                          static_cast<float>(options_.fps) / k;
      yaw_rate *= std::min(1.0f, speed / kTurnFullSpeed);
    }
    yaw_rate *= options_.turn_weight;
  }
  yaw_ring_[frames_out_ % (turn_frames_ + 1)] = unwrapped_yaw_;
  pelvis_ring_[2 * (frames_out_ % (turn_frames_ + 1))] = px;
  pelvis_ring_[2 * (frames_out_ % (turn_frames_ + 1)) + 1] = pz;
  features->push_back(w * (py - floor_y) * inv);
  features->push_back(w * fwd);
  features->push_back(w * lat);
  features->push_back(w * yaw_rate);
  std::copy(body, body + kBodyJointCount * 3, prev_body_.begin());
  prev_yaw_ = yaw;
  prev_pelvis_yaw_ = pelvis_yaw;
  ++frames_out_;
}

FeatureSequence NormalizeMotion(const BodyMotion& motion,
                                const NormalizeOptions& options) {
  FeatureSequence out;
  out.fps = options.fps;
  out.dims = options.dims();
  out.num_tracks = options.num_joints();
  out.source_fps = motion.fps;
  if (motion.num_frames == 0 || motion.fps <= 0) return out;
  FrameNormalizer normalizer(options, motion.fps);
  // A reservation, not a limit: capped so that a wild rate cannot ask for
  // terabytes up front (readers bound the rate; see core/motion.h).
  const double expect = std::min(
      motion.num_frames * options.fps / motion.fps + 2, double{1 << 22});
  out.features.reserve(static_cast<size_t>(expect) * out.dims);
  out.tracks.reserve(static_cast<size_t>(expect) * out.num_tracks * 3);
  for (int f = 0; f < motion.num_frames; ++f) {
    normalizer.Push(
        motion.positions.data() + static_cast<size_t>(f) * kBodyJointCount * 3,
        &out.features, &out.tracks);
  }
  out.num_frames = normalizer.frames_out();
  out.body_size = normalizer.body_size();
  return out;
}

}  // namespace kinematch
