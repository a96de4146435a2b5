#include "core/reconstruction.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <string>
#include <vector>

namespace kinematch {
namespace {

using Eigen::Vector3d;

// root -> a (0.3 m) -> b (0.25 m) -> c (zero-length); root -> d (0.2 m).
// The root moves on two straight lines; a moves on three great-circle arcs
// (perpendicular planes), b on a small circle with varying speed, d is
// still. Everything a kinetic-interval arc can represent.
Motion SyntheticArcMotion(int frames) {
  Motion m;
  m.skeleton.names = {"root", "a", "b", "c", "d"};
  m.skeleton.parents = {-1, 0, 1, 2, 0};
  m.skeleton.offsets.assign(5, Eigen::Vector3f::Zero());
  m.fps = 120;
  m.num_frames = frames;
  const double step = 0.03;
  Vector3d axis_a(1, 0, 0), normal(0, 0, 1);
  std::vector<Vector3d> a_rel;
  while (static_cast<int>(a_rel.size()) < frames) {
    const Vector3d b = normal.cross(axis_a);
    for (int i = 1; i <= 40 && static_cast<int>(a_rel.size()) < frames; ++i) {
      a_rel.push_back(0.3 *
                      (axis_a * std::cos(step * i) + b * std::sin(step * i)));
    }
    axis_a = a_rel.back().normalized();
    normal = axis_a.cross(normal).normalized();
  }
  for (int f = 0; f < frames; ++f) {
    const Vector3d root = f < frames / 2 ? Vector3d(0.01 * f, 1.0, 0.0)
                                         : Vector3d(0.01 * (frames / 2), 1.0,
                                                    0.005 * (f - frames / 2));
    const Vector3d pa = root + a_rel[f];
    const double t = 0.5 * std::sin(0.05 * f);
    const Vector3d nb = Vector3d(0, 1, 1).normalized();
    const Vector3d ub = nb.unitOrthogonal(), vb = nb.cross(ub);
    const double db = 0.1, rb = std::sqrt(0.25 * 0.25 - db * db);
    const Vector3d pb =
        pa + db * nb + rb * (ub * std::cos(t) + vb * std::sin(t));
    const Vector3d pd = root + Vector3d(0, -0.2, 0);
    for (const Vector3d& p : {root, pa, pb, pb, pd}) {
      for (int k = 0; k < 3; ++k)
        m.positions.push_back(static_cast<float>(p[k]));
    }
  }
  return m;
}

TEST(Reconstruction, SyntheticArcMotionIsNearExact) {
  const Motion m = SyntheticArcMotion(120);
  ReconstructionOptions opt;
  opt.ki.tau = 0.001;
  opt.knot_tolerance = 0.0005;
  opt.per_joint_intervals = false;  // the paper's shared boundaries
  CompressionStats stats;
  const CompressedMotion c = CompressMotion(m, opt, &stats);
  ASSERT_EQ(c.track_intervals.size(), 4u);
  for (const auto& ivs : c.track_intervals) EXPECT_EQ(ivs.size(), 3u);
  EXPECT_EQ(c.tracked_joints, (std::vector<int>{1, 2, 3, 4}));
  const Motion r = ReconstructMotion(c);
  ASSERT_EQ(r.positions.size(), m.positions.size());
  const ReconstructionError e = MeasureError(m, r, c.StoredFloats());
  EXPECT_LT(e.mean_cm, 0.02);
  EXPECT_LT(e.max_cm, 0.2);  // measured 0.153 (RMS knot criterion)
  EXPECT_GT(e.ratio, 5.0);
  for (float x : r.positions) ASSERT_TRUE(std::isfinite(x));
  EXPECT_EQ(stats.arcs, 9);  // the zero-length bone stores no arc
  EXPECT_EQ(stats.root_knots, 3);
  EXPECT_EQ(stats.lm_not_converged, 0);
}

// Independent oracle: every float the decoder reads, from the contents.
size_t CountFloats(const CompressedMotion& c) {
  size_t n = 0;
  for (const FreeTrack& t : c.free_tracks) {
    n += 3 * t.xyz.size() / 3 + (t.frames.size() - 2);  // xyz + interior frames
  }
  if (!c.radius_per_arc) n += c.bone_lengths.size();
  for (size_t t = 0; t < c.track_intervals.size(); ++t) {
    const auto& ivs = c.track_intervals[t];
    if (!c.shared_boundaries || t == 0) n += ivs.size() - 1;  // last implied
    for (const KineticInterval& iv : ivs) {
      EXPECT_EQ(iv.arcs.size(), 1u);
      const ArcFeature& a = iv.arcs[0];
      if (a.sphere_radius == 0) continue;
      n += 2 + 1;  // normal angles, offset
      if (c.radius_per_arc) n += 1;
      n += a.knot_thetas.empty() ? 2 : 1 + a.knot_thetas.size();
      EXPECT_TRUE(a.knot_frames.empty());  // uniform knots: implied
    }
  }
  return n;
}

TEST(Reconstruction, StoredFloatsCountsEverything) {
  const Motion m = SyntheticArcMotion(120);
  for (bool per_joint : {true, false}) {
    for (bool per_arc : {true, false}) {
      ReconstructionOptions opt;
      opt.ki.tau = 0.001;
      opt.per_joint_intervals = per_joint;
      opt.radius_per_arc = per_arc;
      const CompressedMotion c = CompressMotion(m, opt);
      EXPECT_EQ(c.StoredFloats(), CountFloats(c));
      // Decoding reads exactly these: the round trip is deterministic.
      const Motion r1 = ReconstructMotion(c), r2 = ReconstructMotion(c);
      EXPECT_EQ(r1.positions, r2.positions);
      if (c.shared_boundaries) {
        for (const auto& ivs : c.track_intervals) {
          ASSERT_EQ(ivs.size(), c.track_intervals[0].size());
          for (size_t i = 0; i < ivs.size(); ++i) {
            EXPECT_EQ(ivs[i].start, c.track_intervals[0][i].start);
          }
        }
      }
      for (const auto& ivs : c.track_intervals) {
        ASSERT_FALSE(ivs.empty());
        EXPECT_EQ(ivs.front().start, 0);
        EXPECT_EQ(ivs.back().end, 120);
        for (size_t i = 1; i < ivs.size(); ++i)
          EXPECT_EQ(ivs[i].start, ivs[i - 1].end);
      }
    }
  }
  EXPECT_EQ(CompressMotion(m, ReconstructionOptions()).RawFloats(),
            120u * 5 * 3);
}

TEST(Reconstruction, ClosedLoopDoesNotAccumulateAlongTheChain) {
  const Motion m = SyntheticArcMotion(120);
  ReconstructionOptions opt;
  opt.ki.tau = 0.01;
  opt.knot_tolerance = 0.01;
  opt.closed_loop = false;
  const ReconstructionError open = EvaluateCompression(m, opt);
  opt.closed_loop = true;
  const ReconstructionError closed = EvaluateCompression(m, opt);
  EXPECT_LE(closed.mean_cm, open.mean_cm + 1e-6);
}

TEST(Reconstruction, PaperSchemeWithoutKnotsIsFinite) {
  const Motion m = SyntheticArcMotion(120);
  ReconstructionOptions opt;
  opt.store_knots = false;
  const ReconstructionError e = EvaluateCompression(m, opt);
  EXPECT_TRUE(std::isfinite(e.mean_cm));
  EXPECT_GT(e.ratio, 1.0);
}

TEST(Reconstruction, KeyframeBaselineIsExactOnLinearMotion) {
  Motion m;
  m.skeleton.names = {"root", "a"};
  m.skeleton.parents = {-1, 0};
  m.skeleton.offsets.assign(2, Eigen::Vector3f::Zero());
  m.fps = 30;
  m.num_frames = 31;
  for (int f = 0; f < 31; ++f) {
    m.positions.insert(m.positions.end(),
                       {0.01f * f, 1.0f, 0.0f, 0.01f * f, 1.5f, 0.02f * f});
  }
  const KeyframeResult k = KeyframeBaseline(m, 6 * 4);
  EXPECT_EQ(k.keyframes, 4);
  EXPECT_EQ(k.stored_floats, 24u);
  EXPECT_LT(k.error.max_cm, 1e-4);
  EXPECT_NEAR(k.error.ratio, 31.0 * 6 / 24, 1e-9);
  // A budget below two frames still stores the two end frames.
  EXPECT_EQ(KeyframeBaseline(m, 1).keyframes, 2);
}

TEST(Reconstruction, NonRigidJointBecomesAFreeTrack) {
  // A static root with a "hips" child that translates (its distance to the
  // root varies, as in Bandai's BVH), and a rigid child of the hips.
  Motion m;
  m.skeleton.names = {"root", "hips", "spine"};
  m.skeleton.parents = {-1, 0, 1};
  m.skeleton.offsets.assign(3, Eigen::Vector3f::Zero());
  m.fps = 30;
  m.num_frames = 60;
  for (int f = 0; f < 60; ++f) {
    const float x = -1.0f + 0.04f * f;
    m.positions.insert(m.positions.end(),
                       {0, 0, 0, x, 0.9f, 0, x + 0.2f * std::sin(0.05f * f),
                        0.9f, 0.2f * std::cos(0.05f * f)});
  }
  ReconstructionOptions opt;
  opt.ki.tau = 0.002;
  const CompressedMotion c = CompressMotion(m, opt);
  EXPECT_EQ(c.free_tracks.size(), 2u);  // root and hips
  EXPECT_EQ(c.tracked_joints, (std::vector<int>{2}));
  const ReconstructionError e =
      MeasureError(m, ReconstructMotion(c), c.StoredFloats());
  EXPECT_LT(e.max_cm, 0.3);
}

TEST(Reconstruction, OptionsValidation) {
  ReconstructionOptions opt;
  EXPECT_TRUE(opt.IsValid(nullptr));
  opt.knot_tolerance = -1;
  std::string err;
  EXPECT_FALSE(opt.IsValid(&err));
}

}  // namespace
}  // namespace kinematch
