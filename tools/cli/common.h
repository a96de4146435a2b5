// tools/cli/common.h: what several kinematch commands share: finding input
// files, loading a file onto the canonical body, building a database in
// parallel, labels, JSON output.
//
// Thread safety: BuildDatabase runs its own worker threads; the rest is
// plain functions.

#ifndef KINEMATCH_TOOLS_CLI_COMMON_H_
#define KINEMATCH_TOOLS_CLI_COMMON_H_

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "core/database.h"
#include "core/features.h"
#include "core/motion.h"
#include "core/share.h"
#include "core/status.h"
#include "tools/cli/flags.h"

namespace kinematch::tools {

// One input file: the path as the user gave it (or as the CSV has it), the
// path to open, and its label when known.
struct InputFile {
  std::string name;
  std::string path;
  std::string label;
};

// $KINEMATCH_DATA, else ../shared/data beside the current directory's
// checkout (the layout the README describes).
std::string DefaultDataRoot();

// Expands files, folders (searched recursively for .bvh and .amc) and CSV
// files with a `path` column (resolved against `root`; a `label` column is
// used when present). Unknown or missing paths are an error naming them.
Status CollectInputs(const std::vector<std::string>& args,
                     const std::string& root, std::vector<InputFile>* out);

// Label from a file name when no CSV gives one: HDM05 class, Bandai content,
// else the file's stem.
std::string GuessLabel(const std::string& path);
// The performer (HDM05 actor, Bandai style), or "" when unknown.
std::string GuessPerformer(const std::string& path);

struct LoadedBody {
  Motion motion;    // as read
  BodyMotion body;  // mapped onto the canonical body
};

// Reads a BVH or AMC file and maps it onto the canonical body.
// -1 when --amc-fps `amc_fps` lies in [kMinSourceFps, kMaxSourceFps], else
// flags.UsageError naming the value and the range.
int CheckAmcFpsFlag(const Flags& flags, double amc_fps);

// amc_fps: the frame rate of AMC files (they carry none).
// read_frames > 0: only the first read_frames frames are read (see
// LoadOptions::read_frames).
// joint_map: a user's joint map (--joint-map), or null (adapters/joint_map.h).
// share: threads for a BVH file's frames (BvhOptions::share), or empty.
StatusOr<LoadedBody> LoadBody(const std::string& path, double amc_fps,
                              int64_t read_frames = 0,
                              const JointMap* joint_map = nullptr,
                              const ShareFn& share = {});

// --joint-map FILE, shared by every command that reads motion.
struct JointMapFlag {
  std::string path;
  std::optional<JointMap> map;

  void Register(Flags* flags) {
    flags->AddString("joint-map", &path,
                     "rig joint -> body joint map for other rigs: CSV lines "
                     "`rig_joint,body_joint` or a JSON object "
                     "(docs/rigs.md)");
  }
  // Reads the file named by --joint-map, if any. Returns -1 to go on, or
  // the exit code after printing the error (kExitBadInput).
  int Load() {
    if (path.empty()) return -1;
    StatusOr<JointMap> m = ReadJointMapFile(path);
    if (!m.ok()) {
      std::fprintf(stderr, "error: %s\n", m.status().ToString().c_str());
      return kExitBadInput;
    }
    map = std::move(m).value();
    return -1;
  }
  const JointMap* get() const { return map ? &*map : nullptr; }
};

// Runs fn(i) for i in [0, n) on `threads` workers (at least one, at most
// n), each taking the next i; returns when every fn(i) has.
template <typename Fn>
void ParallelFor(int n, int threads, Fn fn) {
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int i = next.fetch_add(1); i < n; i = next.fetch_add(1)) fn(i);
  };
  threads = std::max(1, std::min(threads, n));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}

struct BuildReport {
  int indexed = 0;
  std::vector<std::pair<std::string, std::string>> bad;  // name, error
  double seconds = 0;
};

// The hub correction's neighbourhood radii (core/hubness.h) of a built
// database, measured with `search` (the options its queries will use) on
// `threads` workers, installed in *db. On an error the database keeps none
// (its searches rank by distance).
Status AddNeighbourRadii(Database* db, const SearchOptions& search,
                         int threads);

// Loads and analyses every input on `threads` workers, adds the good ones in
// input order, then builds the index. `progress` (may be empty) is called
// after each file with (done, total).
StatusOr<std::unique_ptr<Database>> BuildDatabase(
    const std::vector<InputFile>& inputs, const DatabaseOptions& options,
    double amc_fps, int threads, const std::function<void(int, int)>& progress,
    BuildReport* report, const JointMap* joint_map = nullptr);

// Flags that shape the analysis (build, match, eval, view, plot, bench):
// bound to the fields of `options`, so the defaults are DatabaseOptions'.
// A command may change `options` before Register (a different default).
struct AnalysisFlags {
  DatabaseOptions options;
  std::string feature_set = EnumName(options.normalize.feature_set);
  int ki_max_frames = -1;  // >= 0 overrides interval_max_seconds
  bool no_lm = !options.ki.refine_with_lm;

  void Register(Flags* flags) {
    flags->AddString("feature-set", &feature_set, "F15, F30, F39 or all");
    flags->AddDouble("tau", &options.ki.tau,
                     "kinetic-interval threshold, body sizes (0.01 ~ 1.5 cm)");
    flags->AddDouble("fps", &options.normalize.fps, "feature frame rate, Hz");
    flags->AddDouble("segment-range", &options.segmenter.range,
                     "Gaussian segmentation range (sigmas)");
    flags->AddDouble("segment-min-seconds", &options.segment_min_seconds,
                     "minimum Gaussian segment length (epsilon), seconds");
    flags->AddInt("branching", &options.tree.branching,
                  "k-means tree branching factor");
    flags->AddInt("leaf-size", &options.tree.leaf_size,
                  "k-means tree leaf size");
    flags->AddDouble("interval-max-seconds", &options.interval_max_seconds,
                     "close a kinetic interval after this long (0 = only by "
                     "tau)");
    flags->AddInt("ki-max-frames", &ki_max_frames,
                  "the same cap in frames at the feature rate (0 = only by "
                  "tau; overrides --interval-max-seconds)");
    flags->AddBool("no-lm", &no_lm,
                   "skip the Levenberg-Marquardt plane refinement");
    flags->AddDouble("turn-seconds", &options.normalize.turn_seconds,
                     "yaw-rate channel: heading change over this long");
    flags->AddFloat("turn-weight", &options.normalize.turn_weight,
                    "yaw-rate channel weight");
    flags->AddDouble("turn-rate-cap", &options.normalize.turn_rate_cap,
                     "yaw-rate channel: count a heading turning faster than "
                     "this (rad/s) as this (0 = no cap)");
    flags->AddFloat("root-weight", &options.normalize.root_weight,
                    "weight of the four root channels (height, speeds, yaw "
                    "rate) against the pose");
  }
  // Returns an error message, or "" when fine.
  std::string ToOptions(DatabaseOptions* o) const {
    *o = options;
    if (!ParseEnum(feature_set, &o->normalize.feature_set)) {
      return "--feature-set must be F15, F30, F39 or all, got '" + feature_set +
             "'";
    }
    o->ki.refine_with_lm = !no_lm;
    if (ki_max_frames >= 0) {
      o->interval_max_seconds = ki_max_frames / o->normalize.fps;
    }
    std::string error;
    if (!o->IsValid(&error)) return error;
    return "";
  }
};

// "" when `endpoint` names a ZeroMQ transport (tcp://, ipc://, inproc://);
// otherwise a usage message for --`flag` naming what is missing, e.g. for
// "127.0.0.1:5855": "... has no transport: did you mean
// tcp://127.0.0.1:5855?".
std::string EndpointError(const std::string& flag, const std::string& endpoint);

// The feature frames [*f0, *f1) covering source frames [start, end) of a
// motion stored as `num_frames` feature frames at `fps` (source rate
// source_fps; <= 0: the same as fps). At least one frame, within the motion.
void FeatureWindow(int start, int end, double source_fps, double fps,
                   int num_frames, int* f0, int* f1);

// "frames S-E of N (a-b s)": a hit's window in its motion's source frames
// and seconds, `dash` ("-" or an en dash) between the ends.
std::string HitWindowText(const Hit& h, const MotionInfo& info,
                          const char* dash);

// The items of a comma-separated list, in order: "a,b" -> {"a", "b"}.
// Empty items ("a,,b", "a,") are dropped, unless keep_empty ("a," -> {"a",
// ""}); "" gives none either way.
std::vector<std::string> SplitComma(const std::string& s,
                                    bool keep_empty = false);

// JSON string literal with escapes (tools/cli/json.h; bytes that are not UTF-8
// become U+FFFD).
std::string JsonString(const std::string& s);

// Seconds on a monotonic clock.
double NowSeconds();

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_COMMON_H_
