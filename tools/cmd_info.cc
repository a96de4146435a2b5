// kinematch info FILE|INDEX: describes a motion file or an index.
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "adapters/index_file.h"
#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/text_scanner.h"
#include "core/features.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"

namespace kinematch::tools {

namespace {

bool LooksLikeIndex(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char magic[8] = {};
  f.read(magic, sizeof(magic));
  return f.gcount() == 8 && std::memcmp(magic, "KMINDEX", 7) == 0;
}

int DescribeIndex(const std::string& path) {
  StatusOr<std::unique_ptr<Database>> db = LoadIndex(path);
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
  std::printf("index %s (format %u)\n", path.c_str(), kIndexFormatVersion);
  std::printf("  motions        %d (%lld source frames, %.1f s of motion)\n",
              d.num_motions(), static_cast<long long>(source_frames), seconds);
  std::printf("  features       %s, %d dims at %g Hz (%lld frames)\n",
              FeatureSetName(o.normalize.feature_set), o.normalize.dims(),
              o.normalize.fps, static_cast<long long>(d.total_frames()));
  std::string joints;
  for (int b : FeatureJoints(o.normalize.feature_set)) {
    joints += std::string(joints.empty() ? "" : ",") + BodyJointName(b);
  }
  std::printf("  joints         %s\n", joints.c_str());
  std::printf("  intervals      %lld (tau %g body sizes, %.2f per second)\n",
              static_cast<long long>(intervals), o.ki.tau,
              seconds > 0 ? intervals / seconds : 0.0);
  std::printf("  segments       %d (range %g, min %g s)\n", d.total_segments(),
              o.segment_range, o.segment_min_seconds);
  std::printf("  tree           branching %d, leaf size %d\n", o.tree_branching,
              o.tree_leaf_size);
  return kExitOk;
}

int DescribeFile(const std::string& path, double amc_fps) {
  LoadOptions lo;
  lo.amc_fps = amc_fps;
  StatusOr<Motion> m = LoadMotionFile(path, lo);
  if (!m.ok()) {
    std::fprintf(stderr, "error: %s\n", m.status().ToString().c_str());
    return kExitBadInput;
  }
  std::printf("motion %s\n", path.c_str());
  std::printf("  frames   %d at %g Hz (%.2f s)\n", m->num_frames, m->fps,
              m->fps > 0 ? m->num_frames / m->fps : 0.0);
  std::printf("  joints   %d\n", m->num_joints());
  StatusOr<std::vector<int>> map = MapToBody(m->skeleton);
  if (!map.ok()) {
    std::printf("  body map FAILED: %s\n", map.status().message().c_str());
    return kExitOk;
  }
  const BodyMotion body = ExtractBody(*m, *map);
  std::printf("  body size %.3f m (leg + spine path)\n",
              body.num_frames > 0 ? BodySize(body.positions.data()) : 0.0f);
  std::printf("  body map:\n");
  for (int b = 0; b < kBodyJointCount; ++b) {
    std::printf("    %-11s <- %s\n", BodyJointName(b),
                m->skeleton.names[(*map)[b]].c_str());
  }
  return kExitOk;
}

}  // namespace

int RunInfo(const std::vector<std::string>& args) {
  Flags flags("kinematch info FILE|INDEX",
              "Describes a motion file (frames, rate, joints, the canonical "
              "body map) or an index\n(motions, features, intervals, "
              "segments, tree).");
  double amc_fps = 120;
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC files");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().size() != 1) {
    return flags.UsageError("expected one FILE or INDEX");
  }
  const std::string& path = flags.positional()[0];
  // Opening a FIFO would block until a writer comes, a device may never
  // end: refuse what is not a regular file before opening it.
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) {
    std::fprintf(stderr, "error: %s: cannot stat: %s\n", path.c_str(),
                 std::strerror(errno));
    return kExitBadInput;
  }
  if (!S_ISREG(st.st_mode)) {
    std::fprintf(stderr, "error: %s: not a regular file (%s)\n", path.c_str(),
                 FileTypeName(st.st_mode));
    return kExitBadInput;
  }
  if (LooksLikeIndex(path)) return DescribeIndex(path);
  return DescribeFile(path, amc_fps);
}

}  // namespace kinematch::tools
