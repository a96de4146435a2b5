// kinematch info FILE|INDEX: describes a motion file or an index.
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "adapters/index_file.h"
#include "adapters/joint_map.h"
#include "adapters/mapped_file.h"
#include "adapters/motion_io.h"
#include "adapters/text_scanner.h"
#include "core/features.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {

bool LooksLikeIndex(const std::string& path) {
  StatusOr<RegularFile> f = OpenRegularFile(path);
  char magic[8] = {};
  return f.ok() && ::pread(f->fd(), magic, sizeof(magic), 0) == 8 &&
         std::memcmp(magic, "KMINDEX", 7) == 0;
}

int DescribeIndex(const std::string& path, bool json, bool verify) {
  IndexLoadOptions load;
  load.verify_checksums = verify;
  load.sketch_bound = false;  // it searches nothing
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(path, load);
  if (!db.ok()) {
    std::fprintf(stderr, "error: %s\n", db.status().ToString().c_str());
    return kExitBadInput;
  }
  const Database& d = **db;
  const DatabaseOptions& o = d.options();
  int64_t intervals = 0, source_frames = 0;
  double seconds = 0;
  for (int i = 0; i < d.num_motions(); ++i) {
    intervals += d.motion(i).num_intervals();
    source_frames += d.info(i).source_frames;
    seconds += d.info(i).source_frames / d.info(i).source_fps;
  }
  StatusOr<std::string> writer = ReadIndexWriter(path);
  const std::string written_by =
      !writer.ok()      ? writer.status().ToString()
      : writer->empty() ? "unknown (a build before kinematch 0.1.0)"
                        : *writer;
  std::vector<std::string> joint_names;
  for (int b : FeatureJoints(o.normalize.feature_set)) {
    joint_names.push_back(BodyJointName(b));
  }
  if (json) {
    nlohmann::ordered_json j;
    j["kind"] = "index";
    j["path"] = path;
    j["format"] = kIndexFormatVersion;
    j["written_by"] = writer.ok() ? *writer : written_by;
    j["motions"] = d.num_motions();
    j["source_frames"] = source_frames;
    j["seconds"] = seconds;
    j["feature_set"] = EnumName(o.normalize.feature_set);
    j["dims"] = o.normalize.dims();
    j["feature_fps"] = o.normalize.fps;
    j["feature_frames"] = d.total_frames();
    j["joints"] = joint_names;
    j["intervals"] = intervals;
    j["tau"] = o.ki.tau;
    j["segments"] = d.total_segments();
    j["segment_range"] = o.segmenter.range;
    j["segment_min_seconds"] = o.segment_min_seconds;
    j["tree_branching"] = o.tree.branching;
    j["tree_leaf_size"] = o.tree.leaf_size;
    j["calibrated"] = d.calibration() != nullptr;
    j["clip_sketches"] = !d.sketches().empty();
    j["neighbour_radii"] = d.has_neighbour_radii();
    std::printf("%s\n", j.dump().c_str());
    return kExitOk;
  }
  std::printf("index %s (format %u)\n", path.c_str(), kIndexFormatVersion);
  std::printf("  written by     %s\n", written_by.c_str());
  std::printf("  motions        %d (%lld source frames, %.1f s of motion)\n",
              d.num_motions(), static_cast<long long>(source_frames), seconds);
  std::printf("  features       %s, %d dims at %g Hz (%lld frames)\n",
              EnumName(o.normalize.feature_set), o.normalize.dims(),
              o.normalize.fps, static_cast<long long>(d.total_frames()));
  std::string joints;
  for (const std::string& n : joint_names) {
    joints += std::string(joints.empty() ? "" : ",") + n;
  }
  std::printf("  joints         %s\n", joints.c_str());
  std::printf("  intervals      %lld (tau %g body sizes, %.2f per second)\n",
              static_cast<long long>(intervals), o.ki.tau,
              seconds > 0 ? intervals / seconds : 0.0);
  std::printf("  segments       %d (range %g, min %g s)\n", d.total_segments(),
              o.segmenter.range, o.segment_min_seconds);
  std::printf("  tree           branching %d, leaf size %d\n", o.tree.branching,
              o.tree.leaf_size);
  std::printf("  confidence     %s\n",
              d.calibration() != nullptr
                  ? "calibrated"
                  : "none (rebuild the index to calibrate it)");
  std::printf("  clip sketches  %s\n",
              !d.sketches().empty()
                  ? "yes"
                  : "none (rebuild the index: clip search then relies on "
                    "the tree alone)");
  std::printf("  hub radii      %s\n",
              d.has_neighbour_radii()
                  ? "yes"
                  : "none (rebuild the index: hits then rank by distance)");
  return kExitOk;
}

int DescribeFile(const std::string& path, double amc_fps, bool json,
                 const JointMap* joint_map) {
  LoadOptions lo;
  lo.amc_fps = amc_fps;
  StatusOr<Motion> m = LoadMotionFile(path, lo);
  if (!m.ok()) {
    std::fprintf(stderr, "error: %s\n", m.status().ToString().c_str());
    return kExitBadInput;
  }
  StatusOr<BodyMap> map = FindBodyMap(m->skeleton, joint_map);
  float body_size = 0;
  if (map.ok() && m->num_frames > 0) {
    body_size = BodySize(ExtractBody(*m, map->joints).positions.data());
  }
  const std::vector<UnmappedJoint> missing =
      map.ok() ? std::vector<UnmappedJoint>()
               : ClosestJointNames(m->skeleton, joint_map);
  if (json) {
    nlohmann::ordered_json j;
    j["kind"] = "motion";
    j["path"] = path;
    j["frames"] = m->num_frames;
    j["fps"] = m->fps;
    j["seconds"] = m->fps > 0 ? m->num_frames / m->fps : 0.0;
    j["joints"] = m->num_joints();
    if (map.ok()) {
      j["rig"] = map->rig;
      j["body_size_m"] = body_size;
      nlohmann::ordered_json body;
      for (int b = 0; b < kBodyJointCount; ++b) {
        body[BodyJointName(b)] = m->skeleton.names[map->joints[b]];
      }
      j["body_map"] = body;
    } else {
      j["rig"] = nullptr;
      j["error"] = map.status().message();
      nlohmann::ordered_json miss = nlohmann::ordered_json::array();
      for (const UnmappedJoint& u : missing) {
        miss.push_back(
            {{"body", BodyJointName(u.body)}, {"closest", u.closest}});
      }
      j["missing"] = miss;
    }
    std::printf("%s\n", j.dump().c_str());
    return map.ok() ? kExitOk : kExitBadInput;  // a rig it cannot use
  }
  std::printf("motion %s\n", path.c_str());
  std::printf("  frames   %d at %g Hz (%.2f s)\n", m->num_frames, m->fps,
              m->fps > 0 ? m->num_frames / m->fps : 0.0);
  std::printf("  joints   %d\n", m->num_joints());
  if (!map.ok()) {
    std::printf(
        "  body map FAILED: unknown rig; body joints not found, with "
        "the rig's closest names:\n");
    for (const UnmappedJoint& u : missing) {
      std::string closest;
      for (const std::string& c : u.closest) {
        closest += (closest.empty() ? "" : ", ") + c;
      }
      std::printf("    %-11s ?  closest: %s\n", BodyJointName(u.body),
                  closest.c_str());
    }
    std::printf(
        "  (give --joint-map FILE with lines `rig_joint,body_joint`; "
        "docs/rigs.md)\n");
    return kExitBadInput;  // a rig the service would drop
  }
  std::printf("  rig      %s%s\n", map->rig.c_str(),
              map->toes_from_ankles ? " (no toes: the ankles stand in)" : "");
  std::printf("  body size %.3f m (leg + spine path)\n", body_size);
  std::printf("  body map:\n");
  for (int b = 0; b < kBodyJointCount; ++b) {
    std::printf("    %-11s <- %s\n", BodyJointName(b),
                m->skeleton.names[map->joints[b]].c_str());
  }
  return map.ok() ? kExitOk : kExitBadInput;  // a rig it cannot use
}

}  // namespace

int RunInfo(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch info FILE|INDEX [--json] [--verify] [--joint-map FILE]",
      "Describes a motion file (frames, rate, joints, the canonical "
      "body map) or an index\n(motions, features, intervals, "
      "segments, tree). Exits 1 when a motion file's rig does not map onto "
      "the body.");
  double amc_fps = kDefaultAmcFps;
  bool json = false, verify = false;
  JointMapFlag joint_map;
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC files");
  flags.AddBool("json", &json, "print one JSON object");
  flags.AddBool("verify", &verify,
                "index: check the CRC-32C of every byte (by default the bulk "
                "value columns are not checked)");
  joint_map.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (int rc = joint_map.Load(); rc >= 0) return rc;
  if (flags.positional().size() != 1) {
    return flags.UsageError("expected one FILE or INDEX");
  }
  const std::string& path = flags.positional()[0];
  // Opening a FIFO would block until a writer comes, a device may never
  // end: refuse what is not a regular file (OpenRegularFile never blocks).
  if (StatusOr<RegularFile> f = OpenRegularFile(path); !f.ok()) {
    std::fprintf(stderr, "error: %s\n", f.status().message().c_str());
    return kExitBadInput;
  }
  if (LooksLikeIndex(path)) return DescribeIndex(path, json, verify);
  return DescribeFile(path, amc_fps, json, joint_map.get());
}

}  // namespace kinematch::tools
