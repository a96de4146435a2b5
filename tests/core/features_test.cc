#include "core/features.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "tests/core/standing_body.h"

namespace kinematch {
namespace {

// A plausible standing body (metres, facing +Z, left on +X) with a little
// per-frame motion of the arms, so frames differ.
BodyMotion MakeBody(int frames, double fps) {
  const auto& kRest = testing::kStandingBody;
  BodyMotion m;
  m.fps = fps;
  m.num_frames = frames;
  for (int f = 0; f < frames; ++f) {
    const float t = static_cast<float>(f / fps);
    for (int b = 0; b < kBodyJointCount; ++b) {
      float x = kRest[b][0], y = kRest[b][1], z = kRest[b][2];
      if (b == kLWrist || b == kRWrist) z += 0.2f * std::sin(3 * t + b);
      // Walk forward along +Z.
      z += 0.8f * t;
      m.positions.push_back(x);
      m.positions.push_back(y);
      m.positions.push_back(z);
    }
  }
  return m;
}

// Rigid transform: rotate about +Y by `yaw`, scale, then translate.
BodyMotion Transform(const BodyMotion& in, float yaw, float scale,
                     Eigen::Vector3f shift) {
  BodyMotion out = in;
  const float c = std::cos(yaw), s = std::sin(yaw);
  for (size_t i = 0; i < in.positions.size(); i += 3) {
    const float x = in.positions[i], y = in.positions[i + 1],
                z = in.positions[i + 2];
    out.positions[i] = scale * (c * x + s * z) + shift.x();
    out.positions[i + 1] = scale * y + shift.y();
    out.positions[i + 2] = scale * (-s * x + c * z) + shift.z();
  }
  return out;
}

TEST(FeatureSet, ParsesNamesAndSizes) {
  FeatureSet set;
  ASSERT_TRUE(ParseEnum("f30", &set));
  EXPECT_EQ(set, FeatureSet::kF30);
  EXPECT_FALSE(ParseEnum("F16", &set));
  EXPECT_EQ(FeatureJoints(FeatureSet::kF15).size() * 3, 15u);
  EXPECT_EQ(FeatureJoints(FeatureSet::kF30).size() * 3, 30u);
  EXPECT_EQ(FeatureJoints(FeatureSet::kF39).size() * 3, 39u);
  EXPECT_EQ(FeatureJoints(FeatureSet::kAll).size(),
            static_cast<size_t>(kBodyJointCount - 1));
}

TEST(NormalizeMotion, InvariantToPlacementHeadingAndSize) {
  const BodyMotion a = MakeBody(90, 30);
  const BodyMotion b = Transform(a, 2.1f, 1.25f, Eigen::Vector3f(3, 0.0f, -7));
  NormalizeOptions o;
  o.feature_set = FeatureSet::kAll;
  const FeatureSequence fa = NormalizeMotion(a, o);
  const FeatureSequence fb = NormalizeMotion(b, o);
  ASSERT_EQ(fa.num_frames, fb.num_frames);
  ASSERT_EQ(fa.features.size(), fb.features.size());
  EXPECT_NEAR(fb.body_size / fa.body_size, 1.25f, 1e-4);
  for (size_t i = 0; i < fa.features.size(); ++i) {
    ASSERT_NEAR(fa.features[i], fb.features[i], 2e-4) << "index " << i;
  }
  for (size_t i = 0; i < fa.tracks.size(); ++i) {
    ASSERT_NEAR(fa.tracks[i], fb.tracks[i], 2e-4) << "index " << i;
  }
}

TEST(NormalizeMotion, FacesPlusZAndMeasuresForwardSpeed) {
  // The body walks along +Z at 0.8 m/s while facing +Z; after rotating the
  // whole scene the forward channel must still read 0.8 m/s (in body sizes
  // per quarter second) and the lateral one zero.
  const BodyMotion a = Transform(MakeBody(60, 30), 0.7f, 1, {0, 0, 0});
  NormalizeOptions o;
  const FeatureSequence f = NormalizeMotion(a, o);
  const float size = f.body_size;
  const int d = f.dims;
  const float fwd = f.features[static_cast<size_t>(10) * d + d - 3];
  const float lat = f.features[static_cast<size_t>(10) * d + d - 2];
  EXPECT_NEAR(fwd, 0.8f * 0.25f / size, 1e-4);
  EXPECT_NEAR(lat, 0.0f, 1e-4);
  // Left wrist (first F15 joint) sits on +X.
  EXPECT_GT(f.features[0], 0.0f);
}

TEST(NormalizeMotion, ResamplesToTheFeatureRate) {
  const BodyMotion a = MakeBody(121, 120);  // exactly one second
  NormalizeOptions o;
  o.fps = 30;
  const FeatureSequence f = NormalizeMotion(a, o);
  EXPECT_EQ(f.num_frames, 31);
  // Frame 1 at 30 Hz is source frame 4 at 120 Hz: equal to normalising that
  // source frame alone (same body size, same pose).
  BodyMotion one;
  one.fps = 30;
  one.num_frames = 1;
  one.positions.assign(a.positions.begin() + 4 * kBodyJointCount * 3,
                       a.positions.begin() + 5 * kBodyJointCount * 3);
  NormalizeOptions o1 = o;
  const FeatureSequence g = NormalizeMotion(one, o1);
  // Pose channels only (root velocity needs a previous frame).
  for (int k = 0; k < 3 * o.num_joints(); ++k) {
    EXPECT_NEAR(f.features[f.dims + k], g.features[k], 1e-5);
  }
}

TEST(FrameNormalizer, IncrementalEqualsBatchBitForBit) {
  const BodyMotion a = MakeBody(50, 120);
  NormalizeOptions o;
  const FeatureSequence batch = NormalizeMotion(a, o);
  FrameNormalizer n(o, a.fps);
  std::vector<float> feats, tracks;
  for (int f = 0; f < a.num_frames; ++f) {
    n.Push(a.positions.data() + f * kBodyJointCount * 3, &feats, &tracks);
  }
  EXPECT_EQ(feats, batch.features);
  EXPECT_EQ(tracks, batch.tracks);
}

// Issue 9, defect 1: a resampler that emits fps / source_fps frames per
// source frame is unbounded at tiny rates; one Push() now emits at most
// ceil(fps / kMinSourceFps) + 2 frames, and at the bound itself (1 Hz into
// 30 Hz) exactly the 30 frames due.
TEST(FrameNormalizer, WorkPerSourceFrameIsBounded) {
  NormalizeOptions o;
  const BodyMotion m = MakeBody(3, 30);
  std::vector<float> features, tracks;
  FrameNormalizer tiny(o, 1e-5);
  int most = 0;
  for (int f = 0; f < 3; ++f) {
    most =
        std::max(most, tiny.Push(m.positions.data() + f * kBodyJointCount * 3,
                                 &features, &tracks));
  }
  EXPECT_LE(most, static_cast<int>(std::ceil(o.fps / kMinSourceFps)) + 2);
  EXPECT_EQ(features.size(), static_cast<size_t>(tiny.frames_out()) * o.dims());
  FrameNormalizer edge(o, kMinSourceFps);
  features.clear();
  tracks.clear();
  EXPECT_EQ(edge.Push(m.positions.data(), &features, &tracks), 1);
  EXPECT_EQ(
      edge.Push(m.positions.data() + kBodyJointCount * 3, &features, &tracks),
      30);
}

// The standing body, its pelvis carried along +Z at `speed` m/s while the
// whole body is turned about the pelvis' vertical axis by heading(t) radians
// (left positive) at time t: the path stays straight whatever the heading.
template <typename Heading>
BodyMotion TurnedBody(int frames, double fps, float speed, Heading heading) {
  const auto& kRest = testing::kStandingBody;
  BodyMotion m;
  m.fps = fps;
  m.num_frames = frames;
  for (int f = 0; f < frames; ++f) {
    const float t = static_cast<float>(f / fps);
    // A body facing +Z with its left on +X turns left (counter-clockwise
    // seen from above, +Y up) when its facing rotates from +Z towards +X.
    const float a = heading(f, t), c = std::cos(a), s = std::sin(a);
    for (int b = 0; b < kBodyJointCount; ++b) {
      const float x = kRest[b][0] - kRest[kPelvis][0];
      const float z = kRest[b][2] - kRest[kPelvis][2];
      m.positions.push_back(kRest[kPelvis][0] + c * x + s * z);
      m.positions.push_back(kRest[b][1]);
      m.positions.push_back(kRest[kPelvis][2] - s * x + c * z + speed * t);
    }
  }
  return m;
}

// Turning at `omega` rad/s: the heading changes at exactly omega.
BodyMotion TurningBody(int frames, double fps, float speed, float omega) {
  return TurnedBody(frames, fps, speed,
                    [omega](int, float t) { return omega * t; });
}

// Hand-computed: the yaw channel is turn_weight x omega x 0.25 s once the
// pelvis travels at >= 0.5 body sizes per second (the standing body is
// 1.47 m, so 0.8 m/s), proportionally less below, 0 on the spot; a mirror
// (X negated, so the heading turns the other way) flips its sign.
TEST(FrameNormalizer, YawChannelIsTheTurnRateOfTheTravellingPelvis) {
  NormalizeOptions o;
  const float omega = 0.6f;
  const int yaw = o.dims() - 1;
  auto channel = [&](const BodyMotion& body, int f) {
    return NormalizeMotion(body, o).feature(f)[yaw];
  };
  const BodyMotion walking = TurningBody(240, 120, 0.8f, omega);
  const FeatureSequence seq = NormalizeMotion(walking, o);
  ASSERT_GE(seq.num_frames, 50);
  EXPECT_EQ(seq.feature(0)[yaw], 0.0f);
  for (int f = 1; f < seq.num_frames; ++f) {
    EXPECT_NEAR(seq.feature(f)[yaw], o.turn_weight * omega * 0.25f, 1e-4)
        << "frame " << f;
  }
  BodyMotion mirror = walking;
  for (size_t i = 0; i < mirror.positions.size(); i += 3) {
    mirror.positions[i] = -mirror.positions[i];
  }
  EXPECT_NEAR(channel(mirror, 40), -o.turn_weight * omega * 0.25f, 1e-4);
  // Half the full speed: half the channel; on the spot: nothing.
  const float body_size = seq.body_size;
  const BodyMotion slow = TurningBody(240, 120, 0.25f * body_size, omega);
  EXPECT_NEAR(channel(slow, 40), 0.5f * o.turn_weight * omega * 0.25f, 1e-4);
  EXPECT_EQ(channel(TurningBody(240, 120, 0.0f, omega), 40), 0.0f);
  // turn_seconds 0: the old channel, the per-frame rate whatever the speed.
  o.turn_seconds = 0;
  o.turn_weight = 1;
  EXPECT_NEAR(channel(TurningBody(240, 120, 0.0f, omega), 40), omega * 0.25f,
              1e-4);
}

// The standing body at `fps` (the feature rate, so no resampling), its
// pelvis carried along +Z at 0.8 m/s (over the full-turn speed), facing +Z
// until frame `at`, then turned left by `snap` radians about the pelvis'
// vertical axis in one frame: the heading snaps between two frames, as at a
// join of two clips that face apart.
BodyMotion SnappingBody(int frames, double fps, int at, float snap) {
  return TurnedBody(frames, fps, 0.8f,
                    [at, snap](int f, float) { return f < at ? 0.0f : snap; });
}

// Hand-computed: a 2 rad snap between feature frames 29 and 30 at 30 Hz
// is a 60 rad/s turn for one frame. The 1 s channel (30 frames) reads it for
// the 30 frames whose window holds it: uncapped, turn_weight x 2 rad / 1 s
// x 0.25 s = 1.0; capped at 8 rad/s the frame counts 8 / 30 rad, so
// turn_weight x (8 / 30) / 1 s x 0.25 s = 0.1333. Then 0 either way. A turn
// slower than the cap (6.5 rad/s, the fastest walk turn of the real data,
// docs/design.md "A heading snap at a join") reads as without the cap; a
// turn faster than it (12 rad/s) reads as the cap.
TEST(FrameNormalizer, TurnRateCapBoundsAHeadingSnap) {
  NormalizeOptions o;
  o.turn_rate_cap = 0;
  const int yaw = o.dims() - 1;
  const BodyMotion snap = SnappingBody(90, 30, 30, 2.0f);
  const FeatureSequence raw = NormalizeMotion(snap, o);
  o.turn_rate_cap = 8;
  const FeatureSequence capped = NormalizeMotion(snap, o);
  ASSERT_EQ(raw.num_frames, 90);
  ASSERT_EQ(capped.num_frames, 90);
  for (int f = 0; f < 90; ++f) {
    SCOPED_TRACE(f);
    const bool inside = f >= 30 && f < 60;
    EXPECT_NEAR(raw.feature(f)[yaw], inside ? 1.0f : 0.0f, 1e-4);
    EXPECT_NEAR(capped.feature(f)[yaw], inside ? 2.0f * 8 / 30 * 0.25f : 0.0f,
                1e-4);
    // The cap touches only the yaw channel.
    for (int d = 0; d < yaw; ++d) {
      EXPECT_EQ(capped.feature(f)[d], raw.feature(f)[d]) << "dim " << d;
    }
  }
  // Real-sized and too-fast turns, 120 Hz in, 30 Hz features.
  auto channel_at_40 = [&](float omega, double cap) {
    o.turn_rate_cap = cap;
    return NormalizeMotion(TurningBody(240, 120, 0.8f, omega), o)
        .feature(40)[yaw];
  };
  EXPECT_NEAR(channel_at_40(6.5f, 8), o.turn_weight * 6.5f * 0.25f, 1e-3);
  EXPECT_EQ(channel_at_40(6.5f, 8), channel_at_40(6.5f, 0));
  EXPECT_NEAR(channel_at_40(12.0f, 8), o.turn_weight * 8.0f * 0.25f, 1e-3);
  EXPECT_NEAR(channel_at_40(-12.0f, 8), -o.turn_weight * 8.0f * 0.25f, 1e-3);
  // The old per-frame channel (turn_seconds 0) is capped the same way: the
  // snap frame reads 8 / 30 rad per frame x 30 Hz x 0.25 s.
  o.turn_seconds = 0;
  o.turn_weight = 1;
  o.turn_rate_cap = 8;
  EXPECT_NEAR(NormalizeMotion(snap, o).feature(30)[yaw], 8.0f * 0.25f, 1e-4);
  o.turn_rate_cap = 0;
  EXPECT_NEAR(NormalizeMotion(snap, o).feature(30)[yaw], 2.0f * 30 * 0.25f,
              1e-3);
}

TEST(NormalizeOptions, TurnRateCapMustBeFiniteAndNonNegative) {
  NormalizeOptions o;
  std::string error;
  for (double bad : {-1.0, std::numeric_limits<double>::infinity(),
                     std::numeric_limits<double>::quiet_NaN()}) {
    o.turn_rate_cap = bad;
    EXPECT_FALSE(o.IsValid(&error)) << bad;
    EXPECT_NE(error.find("turn_rate_cap"), std::string::npos) << error;
  }
  o.turn_rate_cap = 0;
  EXPECT_TRUE(o.IsValid(&error));
}

}  // namespace
}  // namespace kinematch
