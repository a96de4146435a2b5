// tests/core/standing_body.h: a hand-made standing body for synthetic tests.
#ifndef KINEMATCH_TESTS_CORE_STANDING_BODY_H_
#define KINEMATCH_TESTS_CORE_STANDING_BODY_H_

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

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_CORE_STANDING_BODY_H_
