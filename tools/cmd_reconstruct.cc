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
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/json.h"

namespace kinematch::tools {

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
  std::string out_path;
  double tau = 0.0065;  // ~1 cm on HDM05's and Bandai's bodies
  double knot = 0;
  double fps = 120;
  bool json = false;
  bool no_lm = false;
  bool open_loop = false;
  bool per_joint = false;
  bool radius_per_bone = false;
  flags.AddString("out", &out_path, "output BVH (positions only); optional");
  flags.AddDouble("tau", &tau,
                  "interval threshold, body sizes (RMS point-plane distance)");
  flags.AddDouble("knot-tol", &knot,
                  "knot tolerance along the arc, body sizes (0 = tau)");
  flags.AddDouble("amc-fps", &fps, "frame rate of AMC files");
  flags.AddAlias("fps", "amc-fps");
  JointMapFlag joint_map;
  joint_map.Register(&flags);
  flags.AddBool("json", &json, "print one JSON object");
  flags.AddBool("no-lm", &no_lm,
                "skip the Levenberg-Marquardt plane refinement");
  flags.AddBool("open-loop", &open_loop,
                "fit arcs against the true parent (errors accumulate)");
  flags.AddBool("per-joint-boundaries", &per_joint,
                "segment each joint on its own track (default: the paper's\n"
                "shared boundaries)");
  flags.AddBool(
      "radius-per-bone", &radius_per_bone,
      "store the sphere radius once per rigid bone (default: per arc)");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().size() != 1)
    return flags.UsageError("expected one input file IN");
  if (!(tau > 0)) return flags.UsageError("--tau must be > 0");
  if (!(knot >= 0)) return flags.UsageError("--knot-tol must be >= 0");
  if (!(fps > 0)) return flags.UsageError("--amc-fps must be > 0");
  if (int rc = joint_map.Load(); rc >= 0) return rc;

  LoadOptions load;
  load.amc_fps = fps;
  StatusOr<Motion> motion = LoadMotionFile(flags.positional()[0], load);
  if (!motion.ok()) {
    std::fprintf(stderr, "error: %s\n", motion.status().ToString().c_str());
    return kExitBadInput;
  }
  if (motion->num_frames <= 0 || motion->num_joints() <= 0) {
    std::fprintf(stderr, "error: %s: no frames\n",
                 flags.positional()[0].c_str());
    return kExitBadInput;
  }

  // Body sizes -> metres with this file's body size.
  StatusOr<std::vector<int>> map = MapToBody(motion->skeleton, joint_map.get());
  if (!map.ok()) {
    std::fprintf(stderr,
                 "error: %s: %s\n(--tau is in body sizes, so reconstruct "
                 "needs the body map)\n",
                 flags.positional()[0].c_str(),
                 map.status().ToString().c_str());
    return kExitBadInput;
  }
  Motion first;  // frame 0 only
  first.skeleton = motion->skeleton;
  first.fps = motion->fps;
  first.num_frames = 1;
  first.positions.assign(motion->frame(0),
                         motion->frame(0) + motion->num_joints() * 3);
  const BodyMotion first_body = ExtractBody(first, *map);
  const double body_size =
      std::max(1e-3f, BodySize(first_body.positions.data()));
  const double tau_cm = tau * body_size * 100;
  ReconstructionOptions options;
  options.ki.tau = tau * body_size;
  options.ki.refine_with_lm = !no_lm;
  options.knot_tolerance = knot * body_size;
  options.closed_loop = !open_loop;
  options.per_joint_intervals = per_joint;
  options.radius_per_arc = !radius_per_bone;
  std::string error;
  if (!options.IsValid(&error)) return flags.UsageError(error);

  const double t0 = NowSeconds();
  CompressionStats stats;
  const CompressedMotion compressed = CompressMotion(*motion, options, &stats);
  const double compress_seconds = NowSeconds() - t0;
  const Motion rebuilt = ReconstructMotion(compressed);
  const size_t stored = compressed.StoredFloats();
  const ReconstructionError e = MeasureError(*motion, rebuilt, stored);
  const KeyframeResult keyframe = KeyframeBaseline(*motion, stored);

  if (!out_path.empty()) {
    const Status s = WriteBvhPositions(rebuilt, out_path);
    if (!s.ok()) {
      std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
      return kExitBadInput;
    }
  }
  const double us_per_frame = compress_seconds * 1e6 / motion->num_frames;
  if (json) {
    const Json line = {{"mean_cm", JsonNumber(e.mean_cm)},
                       {"max_cm", JsonNumber(e.max_cm)},
                       {"ratio", JsonNumber(e.ratio)},
                       {"stored_floats", stored},
                       {"raw_floats", compressed.RawFloats()},
                       {"keyframe_mean_cm", JsonNumber(keyframe.error.mean_cm)},
                       {"keyframe_max_cm", JsonNumber(keyframe.error.max_cm)},
                       {"keyframe_ratio", JsonNumber(keyframe.error.ratio)},
                       {"keyframes", keyframe.keyframes},
                       {"intervals", stats.segmentation.intervals},
                       {"arcs", stats.arcs},
                       {"knots", stats.knots},
                       {"lm_refinements", stats.lm_refinements},
                       {"lm_not_converged", stats.lm_not_converged},
                       {"lm_seed_optimal", stats.lm_seed_optimal},
                       {"compress_us_per_frame", JsonNumber(us_per_frame)},
                       {"frames", motion->num_frames},
                       {"joints", motion->num_joints()},
                       {"tau", JsonNumber(tau)},
                       {"body_size_m", JsonNumber(body_size)},
                       {"tau_cm", JsonNumber(tau_cm)}};
    std::printf("%s\n", JsonDump(line).c_str());
  } else {
    std::printf(
        "%s: %d frames, %d joints, %.0f Hz, tau %.3g body sizes (%.3g cm of "
        "a %.3f m body)\n",
        flags.positional()[0].c_str(), motion->num_frames, motion->num_joints(),
        motion->fps, tau, tau_cm, body_size);
    std::printf("kinetic intervals: %d intervals, %d arcs, %d knots\n",
                stats.segmentation.intervals, stats.arcs, stats.knots);
    std::printf("  mean %.3f cm, max %.3f cm, ratio %.2f (%zu of %zu floats)\n",
                e.mean_cm, e.max_cm, e.ratio, stored, compressed.RawFloats());
    std::printf(
        "keyframes (same budget): %d keys, mean %.3f cm, max %.3f cm, ratio "
        "%.2f\n",
        keyframe.keyframes, keyframe.error.mean_cm, keyframe.error.max_cm,
        keyframe.error.ratio);
    std::printf("LM: %d refined, %d not converged; compression %.2f us/frame\n",
                stats.lm_refinements, stats.lm_not_converged, us_per_frame);
    if (!out_path.empty()) std::printf("wrote %s\n", out_path.c_str());
  }
  return kExitOk;
}

}  // namespace kinematch::tools
