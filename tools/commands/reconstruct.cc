// kinematch reconstruct IN --out OUT.bvh: compresses a motion into
// kinetic-interval features (core/reconstruction.h), rebuilds it, writes the
// rebuilt motion as a positions-only BVH and reports the joint position
// error, the compression ratio and plain keyframe interpolation at the same
// float budget.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/features.h"
#include "core/reconstruction.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {

struct ReconstructFlags {
  std::string out_path;
  double tau = 0.0065;  // ~1 cm on HDM05's and Bandai's bodies
  double knot = 0;
  double fps = kDefaultAmcFps;
  bool json = false;
  bool no_lm = false;
  bool open_loop = false;
  bool per_joint = false;
  bool radius_per_bone = false;
  JointMapFlag joint_map;

  void Register(Flags* flags) {
    flags->AddString("out", &out_path, "output BVH (positions only); optional");
    flags->AddDouble(
        "tau", &tau,
        "interval threshold, body sizes (RMS point-plane distance)");
    flags->AddDouble("knot-tol", &knot,
                     "knot tolerance along the arc, body sizes (0 = tau)");
    flags->AddDouble("amc-fps", &fps, "frame rate of AMC files");
    flags->AddAlias("fps", "amc-fps");
    joint_map.Register(flags);
    flags->AddBool("json", &json, "print one JSON object");
    flags->AddBool("no-lm", &no_lm,
                   "skip the Levenberg-Marquardt plane refinement");
    flags->AddBool("open-loop", &open_loop,
                   "fit arcs against the true parent (errors accumulate)");
    flags->AddBool("per-joint-boundaries", &per_joint,
                   "segment each joint on its own track (default: the paper's\n"
                   "shared boundaries)");
    flags->AddBool(
        "radius-per-bone", &radius_per_bone,
        "store the sphere radius once per rigid bone (default: per arc)");
  }
  // A usage message, or "".
  std::string Check() const {
    if (!(tau > 0)) return "--tau must be > 0";
    if (!(knot >= 0)) return "--knot-tol must be >= 0";
    if (!(fps > 0)) return "--amc-fps must be > 0";
    return "";
  }
};

// The body size (m) of the motion's first frame, through the body map.
StatusOr<double> FirstFrameBodySize(const Motion& motion,
                                    const JointMap* joint_map) {
  StatusOr<std::vector<int>> map = MapToBody(motion.skeleton, joint_map);
  if (!map.ok()) return map.status();
  Motion first;  // frame 0 only
  first.skeleton = motion.skeleton;
  first.fps = motion.fps;
  first.num_frames = 1;
  first.positions.assign(motion.frame(0),
                         motion.frame(0) + motion.num_joints() * 3);
  const BodyMotion first_body = ExtractBody(first, *map);
  return std::max(1e-3f, BodySize(first_body.positions.data()));
}

// What one run measured.
struct ReconstructReport {
  std::string path;
  int frames = 0, joints = 0;
  double fps = 0;
  double tau = 0, tau_cm = 0, body_size = 0;  // tau in body sizes
  CompressionStats stats;
  size_t stored = 0, raw = 0;  // floats
  ReconstructionError error;
  KeyframeResult keyframe;
  double us_per_frame = 0;  // compression time
};

void PrintReportJson(const ReconstructReport& r) {
  const Json line = {{"mean_cm", JsonNumber(r.error.mean_cm)},
                     {"max_cm", JsonNumber(r.error.max_cm)},
                     {"ratio", JsonNumber(r.error.ratio)},
                     {"stored_floats", r.stored},
                     {"raw_floats", r.raw},
                     {"keyframe_mean_cm", JsonNumber(r.keyframe.error.mean_cm)},
                     {"keyframe_max_cm", JsonNumber(r.keyframe.error.max_cm)},
                     {"keyframe_ratio", JsonNumber(r.keyframe.error.ratio)},
                     {"keyframes", r.keyframe.keyframes},
                     {"intervals", r.stats.segmentation.intervals},
                     {"arcs", r.stats.arcs},
                     {"knots", r.stats.knots},
                     {"lm_refinements", r.stats.lm_refinements},
                     {"lm_not_converged", r.stats.lm_not_converged},
                     {"lm_seed_optimal", r.stats.lm_seed_optimal},
                     {"compress_us_per_frame", JsonNumber(r.us_per_frame)},
                     {"frames", r.frames},
                     {"joints", r.joints},
                     {"tau", JsonNumber(r.tau)},
                     {"body_size_m", JsonNumber(r.body_size)},
                     {"tau_cm", JsonNumber(r.tau_cm)}};
  std::printf("%s\n", JsonDump(line).c_str());
}

void PrintReportText(const ReconstructReport& r, const std::string& out_path) {
  std::printf(
      "%s: %d frames, %d joints, %.0f Hz, tau %.3g body sizes (%.3g cm of "
      "a %.3f m body)\n",
      r.path.c_str(), r.frames, r.joints, r.fps, r.tau, r.tau_cm, r.body_size);
  std::printf("kinetic intervals: %d intervals, %d arcs, %d knots\n",
              r.stats.segmentation.intervals, r.stats.arcs, r.stats.knots);
  std::printf("  mean %.3f cm, max %.3f cm, ratio %.2f (%zu of %zu floats)\n",
              r.error.mean_cm, r.error.max_cm, r.error.ratio, r.stored, r.raw);
  std::printf(
      "keyframes (same budget): %d keys, mean %.3f cm, max %.3f cm, ratio "
      "%.2f\n",
      r.keyframe.keyframes, r.keyframe.error.mean_cm, r.keyframe.error.max_cm,
      r.keyframe.error.ratio);
  std::printf("LM: %d refined, %d not converged; compression %.2f us/frame\n",
              r.stats.lm_refinements, r.stats.lm_not_converged, r.us_per_frame);
  if (!out_path.empty()) std::printf("wrote %s\n", out_path.c_str());
}

}  // namespace

int RunReconstruct(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch reconstruct IN --out OUT.bvh [--tau T] [--json] [options]",
      "Compresses IN (.bvh or .amc) into kinetic-interval arcs (shared "
      "interval\n"
      "boundaries at RMS plane distance tau, angle knots), reconstructs it,\n"
      "writes OUT as a positions-only BVH and prints the mean and max joint\n"
      "position error (cm), the compression ratio (raw floats / stored "
      "floats)\n"
      "and keyframe interpolation with the same number of floats. With "
      "--json:\n"
      "{\"mean_cm\":M,\"max_cm\":X,\"ratio\":R,...}.\n"
      "As everywhere in kinematch, tau is in body sizes (the file's leg + "
      "spine\npath in its first frame, found through the body map; 0.01 is "
      "1.5 cm on a\n1.5 m body); the equivalent in cm is printed.");
  ReconstructFlags rf;
  rf.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().size() != 1)
    return flags.UsageError("expected one input file IN");
  if (std::string e = rf.Check(); !e.empty()) return flags.UsageError(e);
  if (int rc = rf.joint_map.Load(); rc >= 0) return rc;

  ReconstructReport report;
  report.path = flags.positional()[0];
  LoadOptions load;
  load.amc_fps = rf.fps;
  StatusOr<Motion> motion = LoadMotionFile(report.path, load);
  if (!motion.ok()) {
    std::fprintf(stderr, "error: %s\n", motion.status().ToString().c_str());
    return kExitBadInput;
  }
  if (motion->num_frames <= 0 || motion->num_joints() <= 0) {
    std::fprintf(stderr, "error: %s: no frames\n", report.path.c_str());
    return kExitBadInput;
  }
  // Body sizes -> metres with this file's body size.
  StatusOr<double> body_size = FirstFrameBodySize(*motion, rf.joint_map.get());
  if (!body_size.ok()) {
    std::fprintf(stderr,
                 "error: %s: %s\n(--tau is in body sizes, so reconstruct "
                 "needs the body map)\n",
                 report.path.c_str(), body_size.status().ToString().c_str());
    return kExitBadInput;
  }
  report.frames = motion->num_frames;
  report.joints = motion->num_joints();
  report.fps = motion->fps;
  report.tau = rf.tau;
  report.body_size = *body_size;
  report.tau_cm = rf.tau * report.body_size * 100;
  ReconstructionOptions options;
  options.ki.tau = rf.tau * report.body_size;
  options.ki.refine_with_lm = !rf.no_lm;
  options.knot_tolerance = rf.knot * report.body_size;
  options.closed_loop = !rf.open_loop;
  options.per_joint_intervals = rf.per_joint;
  options.radius_per_arc = !rf.radius_per_bone;
  std::string error;
  if (!options.IsValid(&error)) return flags.UsageError(error);

  const double t0 = NowSeconds();
  const CompressedMotion compressed =
      CompressMotion(*motion, options, &report.stats);
  const double compress_seconds = NowSeconds() - t0;
  const Motion rebuilt = ReconstructMotion(compressed);
  report.stored = compressed.StoredFloats();
  report.raw = compressed.RawFloats();
  report.error = MeasureError(*motion, rebuilt, report.stored);
  report.keyframe = KeyframeBaseline(*motion, report.stored);
  report.us_per_frame = compress_seconds * 1e6 / motion->num_frames;

  if (!rf.out_path.empty()) {
    const Status s = WriteBvhPositions(rebuilt, rf.out_path);
    if (!s.ok()) {
      std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
      return kExitBadInput;
    }
  }
  if (rf.json) {
    PrintReportJson(report);
  } else {
    PrintReportText(report, rf.out_path);
  }
  return kExitOk;
}

}  // namespace kinematch::tools
