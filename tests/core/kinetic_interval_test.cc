#include "core/kinetic_interval.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "tests/backwards_share.h"

namespace kinematch {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

// Point on the circle (plane n . p = d, sphere radius r) at angle t, with
// basis (a, b) of the plane.
Vector3d CirclePoint(const Vector3d& n, double d, double r, double t) {
  const Vector3d a = n.unitOrthogonal();
  const Vector3d b = n.cross(a);
  const double big_r = std::sqrt(r * r - d * d);
  return d * n + big_r * (a * std::cos(t) + b * std::sin(t));
}

std::vector<float> ToFloats(const std::vector<Vector3d>& pts) {
  std::vector<float> out;
  for (const Vector3d& p : pts) {
    out.push_back(static_cast<float>(p.x()));
    out.push_back(static_cast<float>(p.y()));
    out.push_back(static_cast<float>(p.z()));
  }
  return out;
}

// Oracle: RMS point-plane distance of the best plane through points [a, b),
// from the SVD of the centred points (no moments, no covariance).
double DirectBestPlaneRms(const std::vector<float>& pts, int stride, int a,
                          int b) {
  const int n = b - a;
  Eigen::MatrixXd m(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k)
      m(i, k) = pts[static_cast<size_t>(a + i) * stride + k];
  }
  const Eigen::RowVector3d mean = m.colwise().mean();
  m.rowwise() -= mean;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeThinV);
  const Vector3d normal = svd.matrixV().col(2);
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double dist = m.row(i).dot(normal);
    sum += dist * dist;
  }
  return std::sqrt(sum / n);
}

bool AllFinite(const ArcFeature& a) {
  bool ok = a.normal.allFinite() && a.u.allFinite() && a.v.allFinite() &&
            a.center.allFinite() && std::isfinite(a.radius) &&
            std::isfinite(a.sphere_radius) && a.p_start.allFinite() &&
            a.p_end.allFinite() && std::isfinite(a.theta_start) &&
            std::isfinite(a.theta_end) && std::isfinite(a.rms_error);
  for (float t : a.knot_thetas) ok = ok && std::isfinite(t);
  return ok;
}

TEST(KineticInterval, FitArcRecoversKnownArcWithNoise) {
  const Vector3d n0 = Vector3d(1, 2, 3).normalized();
  const double d0 = 0.1, r0 = 0.3;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::vector<Vector3d> pts;
  for (int i = 0; i < 60; ++i) {
    pts.push_back(CirclePoint(n0, d0, r0, 0.2 + 0.03 * i) +
                  Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  const std::vector<float> f = ToFloats(pts);
  for (bool lm : {false, true}) {
    bool converged = false;
    const ArcFeature arc = FitArc(f.data(), 60, 3, lm, &converged, 0.002);
    EXPECT_TRUE(converged);
    EXPECT_GT(std::abs(arc.normal.cast<double>().dot(n0)), 0.995);
    EXPECT_LT((arc.center.cast<double>() - d0 * n0).norm(), 0.003);
    EXPECT_NEAR(arc.radius, std::sqrt(r0 * r0 - d0 * d0), 0.003);
    EXPECT_NEAR(arc.sphere_radius, r0, 0.002);
    EXPECT_NEAR(arc.rms_error, 0.001, 0.0005);
    EXPECT_NEAR(arc.u.norm(), 1.0f, 1e-5f);
    EXPECT_NEAR(arc.v.norm(), 1.0f, 1e-5f);
    EXPECT_NEAR(arc.u.dot(arc.normal), 0.0f, 1e-5f);
    EXPECT_GE(arc.theta_end, arc.theta_start);  // orientation convention
    EXPECT_NEAR(arc.theta_end - arc.theta_start, 0.03 * 59, 0.05);
    EXPECT_EQ(arc.knot_frames.front(), 0);
    EXPECT_EQ(arc.knot_frames.back(), 59);
  }
}

TEST(KineticInterval, FitArcUnwrapsThetaPastPi) {
  const Vector3d n0 = Vector3d::UnitZ();  // exercises the basis fallback
  std::vector<Vector3d> pts;
  for (int i = 0; i < 100; ++i)
    pts.push_back(CirclePoint(n0, 0.05, 0.25, 0.1 * i));
  const std::vector<float> f = ToFloats(pts);
  const ArcFeature arc = FitArc(f.data(), 100, 3, true, nullptr, 1e-4);
  EXPECT_NEAR(arc.theta_end - arc.theta_start, 9.9, 1e-3);
  // Reconstruction at every frame stays within the knot tolerance (+ float).
  for (int i = 0; i < 100; ++i) {
    const Vector3f p = arc.Evaluate(i / 99.0f, 100);
    EXPECT_LT((p.cast<double>() - pts[i]).norm(), 1e-4 + 1e-5) << i;
  }
}

TEST(KineticInterval, FitArcRmsEqualsDirectPointPlaneDistances) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  std::vector<Vector3d> pts;
  for (int i = 0; i < 40; ++i)
    pts.push_back(Vector3d(u(rng), u(rng), 0.2 * u(rng)));
  const std::vector<float> f = ToFloats(pts);
  const ArcFeature arc = FitArc(f.data(), 40, 3, false, nullptr);
  EXPECT_NEAR(arc.rms_error, DirectBestPlaneRms(f, 3, 0, 40), 1e-6);
}

// A random walk on a sphere per track, smooth enough to give intervals of
// a few to tens of frames at tau = 5 mm.
std::vector<float> RandomMotion(int frames, int tracks, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<float> out;
  std::vector<Vector3d> dir(tracks), vel(tracks, Vector3d::Zero());
  for (int t = 0; t < tracks; ++t)
    dir[t] = Vector3d(g(rng), g(rng), g(rng)).normalized();
  for (int f = 0; f < frames; ++f) {
    for (int t = 0; t < tracks; ++t) {
      vel[t] = 0.9 * vel[t] + 0.01 * Vector3d(g(rng), g(rng), g(rng));
      dir[t] = (dir[t] + vel[t]).normalized();
      const Vector3d p = (0.1 + 0.05 * t) * dir[t];
      for (int k = 0; k < 3; ++k) out.push_back(static_cast<float>(p[k]));
    }
  }
  return out;
}

TEST(KineticInterval, BoundariesMatchDirectRmsOracle) {
  const int frames = 400, tracks = 3;
  const std::vector<float> pts = RandomMotion(frames, tracks, 11);
  KineticIntervalOptions opt;
  opt.tau = 0.005;
  opt.fit_arcs = false;
  const auto intervals =
      SegmentKineticIntervals(pts.data(), frames, tracks, opt, nullptr);
  // Oracle: grow each run until adding a frame makes some track's direct
  // best-plane RMS reach tau (once the run has min_frames frames).
  std::vector<std::pair<int, int>> oracle;
  int start = 0;
  for (int f = 1; f < frames; ++f) {
    if (f - start < opt.min_frames) continue;
    bool close = false;
    for (int t = 0; t < tracks && !close; ++t) {
      std::vector<float> track;
      for (int i = start; i <= f; ++i) {
        const float* p = &pts[(static_cast<size_t>(i) * tracks + t) * 3];
        track.insert(track.end(), p, p + 3);
      }
      close = DirectBestPlaneRms(track, 3, 0, f - start + 1) >= opt.tau;
    }
    if (close) {
      oracle.emplace_back(start, f);
      start = f;
    }
  }
  oracle.emplace_back(start, frames);
  ASSERT_GT(oracle.size(), 5u);
  ASSERT_EQ(intervals.size(), oracle.size());
  for (size_t i = 0; i < oracle.size(); ++i) {
    EXPECT_EQ(intervals[i].start, oracle[i].first) << i;
    EXPECT_EQ(intervals[i].end, oracle[i].second) << i;
  }
}

TEST(KineticInterval, BoundariesLandOnTrueChangeFrames) {
  // One track on three great-circle arcs (planes through the parent) of 40
  // frames each; each arc starts one step after the previous arc's last
  // point, in a perpendicular plane. A second track moves on one plane.
  const double r = 0.3, step = 0.05;
  std::vector<Vector3d> track;
  Vector3d a = Vector3d(1, 0, 0), normal = Vector3d(0, 0, 1);
  for (int seg = 0; seg < 3; ++seg) {
    const Vector3d b = normal.cross(a);
    for (int i = 1; i <= 40; ++i) {
      track.push_back(r * (a * std::cos(step * i) + b * std::sin(step * i)));
    }
    a = track.back().normalized();
    normal = a.cross(normal).normalized();  // perpendicular plane through a
  }
  std::vector<float> pts;
  for (int f = 0; f < 120; ++f) {
    for (int k = 0; k < 3; ++k) pts.push_back(static_cast<float>(track[f][k]));
    const Vector3d other = CirclePoint(Vector3d::UnitY(), 0.02, 0.2, 0.01 * f);
    for (int k = 0; k < 3; ++k) pts.push_back(static_cast<float>(other[k]));
  }
  KineticIntervalOptions opt;
  opt.tau = 0.0005;
  const auto intervals =
      SegmentKineticIntervals(pts.data(), 120, 2, opt, nullptr);
  ASSERT_EQ(intervals.size(), 3u);
  EXPECT_EQ(intervals[0].start, 0);
  EXPECT_EQ(intervals[0].end, 40);
  EXPECT_EQ(intervals[1].end, 80);
  EXPECT_EQ(intervals[2].end, 120);
  for (const auto& ki : intervals) {
    ASSERT_EQ(ki.arcs.size(), 2u);
    EXPECT_LT(ki.arcs[0].rms_error, 1e-5);
    EXPECT_NEAR(ki.arcs[0].radius, r, 1e-4);
    EXPECT_LT(ki.arcs[0].center.norm(), 1e-4);
  }
}

void ExpectSameArc(const ArcFeature& a, const ArcFeature& b) {
  EXPECT_EQ(std::memcmp(a.normal.data(), b.normal.data(), sizeof(float) * 3),
            0);
  EXPECT_EQ(std::memcmp(a.u.data(), b.u.data(), sizeof(float) * 3), 0);
  EXPECT_EQ(std::memcmp(a.center.data(), b.center.data(), sizeof(float) * 3),
            0);
  EXPECT_EQ(std::memcmp(&a.radius, &b.radius, sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(&a.theta_end, &b.theta_end, sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(&a.rms_error, &b.rms_error, sizeof(float)), 0);
  EXPECT_EQ(a.knot_frames, b.knot_frames);
  EXPECT_EQ(a.knot_thetas, b.knot_thetas);
}

TEST(KineticInterval, IncrementalEqualsBatchBitForBit) {
  const int frames = 300, tracks = 4;
  const std::vector<float> pts = RandomMotion(frames, tracks, 5);
  for (int max_frames : {0, 17}) {
    KineticIntervalOptions opt;
    opt.tau = 0.004;
    opt.max_frames = max_frames;
    KineticIntervalStats batch_stats;
    const auto batch =
        SegmentKineticIntervals(pts.data(), frames, tracks, opt, &batch_stats);
    // Frame by frame, popping only every 7th frame.
    KineticIntervalSegmenter seg(tracks, opt);
    std::vector<KineticInterval> inc;
    KineticInterval ki;
    for (int f = 0; f < frames; ++f) {
      seg.AddFrame(pts.data() + static_cast<size_t>(f) * tracks * 3);
      if (f % 7 == 0) {
        while (seg.PopInterval(&ki)) inc.push_back(ki);
      }
    }
    seg.Finish();
    while (seg.PopInterval(&ki)) inc.push_back(ki);
    ASSERT_EQ(inc.size(), batch.size());
    ASSERT_GT(batch.size(), 5u);
    EXPECT_EQ(batch_stats.intervals, static_cast<int>(batch.size()));
    EXPECT_EQ(batch_stats.frames, frames);
    for (size_t i = 0; i < batch.size(); ++i) {
      EXPECT_EQ(inc[i].start, batch[i].start);
      EXPECT_EQ(inc[i].end, batch[i].end);
      if (max_frames > 0) {
        EXPECT_LE(batch[i].length(), max_frames);
      }
      if (i + 1 < batch.size()) {
        EXPECT_GE(batch[i].length(), opt.min_frames);
      }
      ASSERT_EQ(inc[i].arcs.size(), static_cast<size_t>(tracks));
      for (int t = 0; t < tracks; ++t)
        ExpectSameArc(inc[i].arcs[t], batch[i].arcs[t]);
    }
    EXPECT_EQ(batch.front().start, 0);
    EXPECT_EQ(batch.back().end, frames);
    for (size_t i = 1; i < batch.size(); ++i)
      EXPECT_EQ(batch[i].start, batch[i - 1].end);
  }
}

// The arcs fitted after the boundaries, through a ShareFn that runs them
// last first on two threads, are the arcs fitted as each interval closes,
// bit for bit, with the same stats.
TEST(KineticInterval, SharedFitsEqualFitsAsIntervalsClose) {
  const int frames = 400, tracks = 5;
  const std::vector<float> pts = RandomMotion(frames, tracks, 11);
  const ShareFn backwards = testing::TwoThreadsBackwards();
  for (int max_frames : {0, 23}) {
    KineticIntervalOptions opt;
    opt.tau = 0.004;
    opt.max_frames = max_frames;
    KineticIntervalStats as_closed, shared_stats;
    const auto a =
        SegmentKineticIntervals(pts.data(), frames, tracks, opt, &as_closed);
    const auto b = SegmentKineticIntervals(pts.data(), frames, tracks, opt,
                                           &shared_stats, backwards);
    ASSERT_EQ(a.size(), b.size());
    ASSERT_GT(a.size(), 5u);
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(a[i].start, b[i].start);
      EXPECT_EQ(a[i].end, b[i].end);
      ASSERT_EQ(b[i].arcs.size(), static_cast<size_t>(tracks));
      for (int t = 0; t < tracks; ++t)
        ExpectSameArc(a[i].arcs[t], b[i].arcs[t]);
    }
    EXPECT_EQ(as_closed.intervals, shared_stats.intervals);
    EXPECT_EQ(as_closed.frames, shared_stats.frames);
    EXPECT_EQ(as_closed.lm_refinements, shared_stats.lm_refinements);
    EXPECT_EQ(as_closed.lm_not_converged, shared_stats.lm_not_converged);
    EXPECT_EQ(as_closed.lm_seed_optimal, shared_stats.lm_seed_optimal);
    EXPECT_GT(as_closed.lm_refinements + as_closed.lm_seed_optimal, 0);
  }
}

TEST(KineticInterval, LmNeverIncreasesErrorAndMatchesBruteForce) {
  std::mt19937 rng(21);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Vector3d n0 = Vector3d(g(rng), g(rng), g(rng)).normalized();
    std::vector<Vector3d> pts;
    const double noise = 0.0005 * (1 + trial % 5);
    for (int i = 0; i < 30; ++i) {
      pts.push_back(CirclePoint(n0, 0.05, 0.3, 0.05 * i) +
                    noise * Vector3d(g(rng), g(rng), g(rng)));
    }
    const std::vector<float> f = ToFloats(pts);
    bool converged = false;
    const ArcFeature seed = FitArc(f.data(), 30, 3, false, nullptr);
    const ArcFeature lm = FitArc(f.data(), 30, 3, true, &converged);
    EXPECT_TRUE(converged);
    EXPECT_LE(lm.rms_error, seed.rms_error * (1 + 1e-6) + 1e-9);
    EXPECT_NEAR(lm.rms_error, DirectBestPlaneRms(f, 3, 0, 30), 1e-6);
    // Brute force over a grid of normals (plane through the mean): none is
    // better than the fit.
    Vector3d mean = Vector3d::Zero();
    for (const auto& p : pts) mean += p;
    mean /= 30;
    double best = 1e9;
    for (int i = 0; i < 60; ++i) {
      for (int j = 0; j < 120; ++j) {
        const double el = -M_PI / 2 + M_PI * (i + 0.5) / 60,
                     az = 2 * M_PI * j / 120;
        const Vector3d n(std::cos(el) * std::cos(az), std::sin(el),
                         std::cos(el) * std::sin(az));
        double s = 0;
        for (const auto& p : pts) s += std::pow(n.dot(p - mean), 2);
        best = std::min(best, std::sqrt(s / 30));
      }
    }
    EXPECT_LE(lm.rms_error, best + 1e-7);
    EXPECT_GT(std::abs(lm.normal.cast<double>().dot(n0)), 0.98);
  }
}

TEST(KineticInterval, DegenerateInputsGiveFiniteOutputs) {
  std::vector<std::vector<Vector3d>> cases;
  cases.push_back(
      std::vector<Vector3d>(20, Vector3d(0.1, 0.2, 0.3)));       // constant
  cases.push_back(std::vector<Vector3d>(20, Vector3d::Zero()));  // zero bone
  std::vector<Vector3d> line, line0;
  for (int i = 0; i < 20; ++i) {
    line.push_back(Vector3d(0.1, 0.2, 0.3) + 0.01 * i * Vector3d(1, -1, 0.5));
    line0.push_back(0.01 * i * Vector3d(0, 0, 1));  // collinear through parent
  }
  cases.push_back(line);
  cases.push_back(line0);
  cases.push_back({Vector3d(0.1, 0, 0)});
  cases.push_back({Vector3d(0.1, 0, 0), Vector3d(0, 0.1, 0)});
  for (const auto& c : cases) {
    const std::vector<float> f = ToFloats(c);
    const int n = static_cast<int>(c.size());
    for (bool lm : {false, true}) {
      const ArcFeature arc = FitArc(f.data(), n, 3, lm, nullptr, 0.001);
      EXPECT_TRUE(AllFinite(arc));
      for (int i = 0; i < n; ++i) {
        EXPECT_TRUE(arc.Evaluate(n > 1 ? i / (n - 1.0f) : 0.0f, n).allFinite());
      }
    }
  }
  // Whole segmenter on a zero-length bone beside a moving one.
  std::vector<float> pts;
  for (int fr = 0; fr < 50; ++fr) {
    pts.insert(pts.end(), {0, 0, 0});
    const Vector3d p = CirclePoint(Vector3d::UnitX(), 0.0, 0.2, 0.05 * fr);
    pts.insert(pts.end(), {float(p.x()), float(p.y()), float(p.z())});
  }
  KineticIntervalOptions opt;
  const auto intervals =
      SegmentKineticIntervals(pts.data(), 50, 2, opt, nullptr);
  ASSERT_FALSE(intervals.empty());
  for (const auto& ki : intervals) {
    for (const auto& arc : ki.arcs) EXPECT_TRUE(AllFinite(arc));
  }
  const ArcFeature empty = FitArc(pts.data(), 0, 3, true, nullptr);
  EXPECT_TRUE(AllFinite(empty));
}

TEST(KineticInterval, OptionsValidation) {
  KineticIntervalOptions opt;
  std::string err;
  EXPECT_TRUE(opt.IsValid(&err));
  opt.tau = 0;
  EXPECT_FALSE(opt.IsValid(&err));
  EXPECT_FALSE(err.empty());
  opt.tau = 0.01;
  opt.max_frames = 2;
  EXPECT_FALSE(opt.IsValid(&err));
  opt.max_frames = 0;
  opt.min_frames = 0;
  EXPECT_FALSE(opt.IsValid(&err));
}

// Issue 9, defect 6: +-3e38 coordinates made Ceres print ~1.7 KB per failed fit
// through glog. The fit stays silent (and finite) whatever the input.
TEST(KineticInterval, FitArcOnHugeValuesPrintsNothing) {
  // What +-3e38 coordinates become after normalisation: infinities and NaN
  // among finite points.
  std::vector<float> points;
  for (int i = 0; i < 40; ++i) {
    const float s = (i % 2 ? 3e38f : -3e38f);
    points.insert(points.end(), {s, -s, s * 0.5f});
  }
  points[7] = std::numeric_limits<float>::infinity();
  points[20] = std::numeric_limits<float>::quiet_NaN();
  ::testing::internal::CaptureStderr();
  ::testing::internal::CaptureStdout();
  bool converged = true;
  for (int k = 0; k < 20; ++k) {
    FitArc(points.data(), 40, 3, /*refine_with_lm=*/true, &converged);
  }
  const std::string out = ::testing::internal::GetCapturedStdout() +
                          ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(out, "");
}

}  // namespace
}  // namespace kinematch
