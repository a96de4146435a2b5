// adapters/motion_io.h: load any supported motion file; write positions as
// BVH.
//
// LoadMotionFile dispatches on the extension (case-insensitive): ".bvh" to
// ReadBvhFile, ".amc" to ReadAmcFile (the ASF found beside it unless
// LoadOptions::asf_path names one).
//
// WriteBvhPositions writes a BVH in which every joint has exactly three
// position channels (Xposition Yposition Zposition) and no rotations: a
// non-root joint's channels are its position minus its parent's, the root's
// are its position minus its OFFSET (the BVH root rule adds them back).
// Reading the file back with ReadBvhFile therefore reproduces the global
// positions up to float rounding. Values are written in centimetres (the
// BVH convention; metres * 100) with enough digits to round-trip a float,
// OFFSETs are the skeleton's rest offsets (or, when the skeleton has none,
// the first frame's bone vectors), and leaf joints get a zero End Site. The
// file is written to "<path>.tmp.<pid>" and renamed over `path`, so readers
// never see half a file. This is how `kinematch reconstruct` writes output.
//
// Thread safety: functions of their arguments and the file system; writing
// the same path from two threads at once leaves one of the two files.

#ifndef KINEMATCH_ADAPTERS_MOTION_IO_H_
#define KINEMATCH_ADAPTERS_MOTION_IO_H_

#include <string>

#include "adapters/asf_amc_reader.h"
#include "adapters/bvh_reader.h"
#include "core/motion.h"
#include "core/status.h"

namespace kinematch {

struct LoadOptions {
  // Frames per second of AMC files, which do not say (kDefaultAmcFps,
  // adapters/asf_amc_reader.h: HDM05's 120 Hz).
  double amc_fps = kDefaultAmcFps;
  // ASF skeleton for AMC files; "" = find it beside the AMC
  // (see FindAsfForAmc).
  std::string asf_path;
  // Options for BVH files (units, limits).
  BvhOptions bvh;
  // > 0: read only the first read_frames frames of a BVH or AMC file (the
  // rest is not parsed). 0 = every frame.
  int64_t read_frames = 0;

  // amc_fps as AmcOptions::IsValid wants it, bvh valid, read_frames >= 0.
  bool IsValid(std::string* error) const;
};

// Loads a .bvh or .amc file. Other extensions: Status::NotSupported;
// invalid options: Status::InvalidArgument.
StatusOr<Motion> LoadMotionFile(const std::string& path,
                                const LoadOptions& options = {});

// Writes `motion` as a positions-only BVH (see above), atomically.
// REQUIRES nothing: an inconsistent motion (positions of the wrong size, a
// parent after its child, fps <= 0) is Status::InvalidArgument.
Status WriteBvhPositions(const Motion& motion, const std::string& path);

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_MOTION_IO_H_
