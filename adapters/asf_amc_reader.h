// adapters/asf_amc_reader.h: Acclaim skeleton (ASF) + motion (AMC) to a
// Motion.
//
// The ASF gives the skeleton: :units (length, angle), :root (the order of
// the root's six AMC values, its axis order, position and orientation),
// :bonedata (per bone: direction, length, axis angles with their rotation
// order, dof) and :hierarchy. The AMC gives, per frame, a frame number
// followed by one line per bone with degrees of freedom: "lfemur rx ry rz".
//
// Output joints: joint 0 is the root (named "root"), then one joint per bone,
// placed at the bone's END point and named after the bone (lfemur ends at
// the knee, ltibia at the ankle). Order: depth first through :hierarchy, so
// parents come first.
//
// Forward kinematics (the Acclaim convention, as in CMU's viewer):
//   C_b = the bone's `axis` rotation, composed in its order ("XYZ": X first,
//         so C = Rz * Ry * Rx);
//   M_b = the frame's dof rotations, composed in dof order the same way;
//   L_b = L_parent * C_b * M_b * C_b^-1   (L_root = C_r * M_r * C_r^-1);
//   end_b = end_parent + L_b * (direction_b * length_b)
//   root  = ASF root position + AMC root translation.
// Units: metres = value / (:units length) * 0.0254 (the length factor says
// how many file units make an inch); angles in :units angle (deg or rad),
// which an AMC ":RADIANS" or ":DEGREES" line overrides for the AMC values.
// AMC files carry no frame rate: AmcOptions::fps (HDM05 is 120 Hz).
//
// Bounds (core/motion.h): the frame rate must lie in [1, 1000] Hz, at most
// max_bones bones, every position within 1e4 m; text from the files is
// echoed escaped and cut, a UTF-16 file is named as such.
//
// Thread safety: pure functions of their arguments.

#ifndef KINEMATCH_ADAPTERS_ASF_AMC_READER_H_
#define KINEMATCH_ADAPTERS_ASF_AMC_READER_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "core/motion.h"
#include "core/status.h"

namespace kinematch {

// Frames per second of AMC files, which do not say: HDM05's 120 Hz (the
// default of LoadOptions and of every command's --amc-fps).
constexpr double kDefaultAmcFps = 120;

struct AmcOptions {
  // Frames per second of the AMC (the files do not say). Must lie in
  // [kMinSourceFps, kMaxSourceFps] (core/motion.h).
  double fps = kDefaultAmcFps;
  // Limits checked before allocating anything sized by the file.
  int max_bones = 1000;
  int64_t max_frames = int64_t{10} * 1000 * 1000;
  // > 0: read only the first read_frames frames and stop reading there (see
  // BvhOptions::read_frames). 0 = every frame.
  int64_t read_frames = 0;

  bool IsValid(std::string* error) const;
};

// Parses an ASF and an AMC held in memory. Errors name the file (`asf_name`
// or `amc_name`), the line and the problem.
StatusOr<Motion> ParseAsfAmc(std::string_view asf, std::string_view amc,
                             const std::string& asf_name,
                             const std::string& amc_name,
                             const AmcOptions& options = {});

// The ASF that goes with `amc_path`: HDM_<actor>.asf beside an AMC called
// HDM_<actor>_..._120.amc, else the only .asf in the AMC's folder.
StatusOr<std::string> FindAsfForAmc(const std::string& amc_path);

// Reads both files and parses them. `asf_path` "" = FindAsfForAmc.
StatusOr<Motion> ReadAmcFile(const std::string& amc_path,
                             const std::string& asf_path = "",
                             const AmcOptions& options = {});

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_ASF_AMC_READER_H_
