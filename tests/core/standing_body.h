// tests/core/standing_body.h: a hand-made standing body for synthetic tests.
#ifndef KINEMATCH_TESTS_CORE_STANDING_BODY_H_
#define KINEMATCH_TESTS_CORE_STANDING_BODY_H_

#include <cmath>

#include "core/motion.h"

namespace kinematch::testing {

// Canonical body joints of a standing adult (metres, Y up, facing +Z, left
// side on +X), in Body order.
inline constexpr float kStandingBody[kBodyJointCount][3] = {
    {0, 1.0f, 0},         {0, 1.1f, 0},          {0, 1.35f, 0},
    {0, 1.5f, 0},         {0, 1.6f, 0},          {0.18f, 1.45f, 0},
    {0.2f, 1.15f, 0},     {0.22f, 0.9f, 0.05f},  {-0.18f, 1.45f, 0},
    {-0.2f, 1.15f, 0},    {-0.22f, 0.9f, 0.05f}, {0.1f, 0.95f, 0},
    {0.1f, 0.5f, 0.02f},  {0.1f, 0.08f, 0},      {0.1f, 0.02f, 0.12f},
    {-0.1f, 0.95f, 0},    {-0.1f, 0.5f, 0.02f},  {-0.1f, 0.08f, 0},
    {-0.1f, 0.02f, 0.12f}};

// A synthetic body (metres, Y up) whose arms and legs swing at a per-motion
// frequency and amplitude, walking forward: distinct motions with known
// structure. Synthetic data tests the mechanics only; retrieval quality is
// measured on real data (kinematch eval). `head_bob` moves the head with the
// swing (0: a still head).
inline BodyMotion SwingBody(int frames, double fps, float freq, float amp,
                            float phase, float head_bob = 0.05f) {
  BodyMotion m;
  m.fps = fps;
  m.num_frames = frames;
  for (int f = 0; f < frames; ++f) {
    const float t = static_cast<float>(f / fps);
    // A chirp, so that no stretch repeats, and out-of-plane components at
    // other rates, so that kinetic intervals close now and then.
    const float w = amp * std::sin(freq * t * (1 + 0.25f * t) + phase);
    const float wx = 0.5f * amp * std::sin(0.37f * freq * t * t + phase);
    const float wy = 0.5f * amp * std::cos(1.9f * freq * t);
    for (int b = 0; b < kBodyJointCount; ++b) {
      float x = kStandingBody[b][0], y = kStandingBody[b][1],
            z = kStandingBody[b][2];
      if (b == kLWrist || b == kLElbow) z += w * (b == kLWrist ? 1.0f : 0.5f);
      if (b == kRWrist || b == kRElbow) z -= w * (b == kRWrist ? 1.0f : 0.5f);
      if (b == kLWrist || b == kRWrist) {
        x += wx;
        y += wy;
      }
      if (b == kLAnkle || b == kLToe) z -= 0.6f * w;
      if (b == kRAnkle || b == kRToe) z += 0.6f * w;
      if (b == kHead) y += head_bob * w;
      m.positions.insert(m.positions.end(), {x, y, z + 0.5f * t});
    }
  }
  return m;
}

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_CORE_STANDING_BODY_H_
