// adapters/bvh_reader.h: Biovision Hierarchy (BVH) files to a Motion.
//
// A BVH file is a HIERARCHY of joints (each with an OFFSET from its parent
// and up to six CHANNELS: X/Y/Z position and X/Y/Z rotation, in any order)
// followed by MOTION: "Frames: N", "Frame Time: t" and N lines of channel
// values, one line per frame. The points of a BVH rig are its joints; End
// Sites are left out of the output.
//
// Forward kinematics, per joint j with parent p:
//   translation t_j = OFFSET_j + position channels   (the root)
//   translation t_j = position channels              (any other joint; a
//                     missing component keeps its OFFSET component)
//   translation t_j = OFFSET_j                       (no position channels)
//   R_j = R_p * Rot(c1) * Rot(c2) * ...  in the joint's channel order
//   P_j = P_p + R_p * t_j
// The root rule is the BVH convention: the root OFFSET adds to its position
// channels, so the CMU/Reallusion files whose root is CC_Base_Hip with OFFSET
// (0, 105, 0) cm keep their feet on the floor (reading the channels alone
// puts them a metre below it). For other joints position channels replace
// the OFFSET: in the Bandai-Namco files every joint has six channels and its
// position channels repeat its OFFSET, so adding would double every bone.
//
// Units: positions come out in metres. BvhOptions::scale_to_metres gives
// metres per file unit; 0 picks it from the rest pose (DetectBvhScale):
// D = the longest path between two points of the rest skeleton along its
// bones (sum of OFFSET lengths, End Sites included; about body height or arm
// span). BVH is centimetres by convention, and a human rig in cm has D of
// 100 or more, so: D < 10 is metres (0.01 .. 10 m rigs), 40 <= D < 90 is
// inches (an adult of 1.0 .. 2.3 m), anything else centimetres.
//
// Bounds (core/motion.h): the frame rate 1 / Frame Time must lie in [1, 1000]
// Hz, at most 1000 joints, every OFFSET and channel value within 1e9 (file
// units or degrees), and every resulting position within 1e4 m; anything
// else is refused with a message naming the value and the bound. Text from
// the file is echoed escaped and cut (adapters/text_scanner.h); a UTF-16
// file is named as such.
//
// Thread safety: pure functions of their arguments.

#ifndef KINEMATCH_ADAPTERS_BVH_READER_H_
#define KINEMATCH_ADAPTERS_BVH_READER_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/enum_names.h"
#include "core/motion.h"
#include "core/share.h"
#include "core/status.h"

namespace kinematch {

struct BvhOptions {
  // Metres per file unit; 0 = detect from the rest pose (see above). Must be
  // >= 0.
  double scale_to_metres = 0;
  // Limits checked before allocating anything sized by the file.
  int max_joints = kMaxSkeletonJoints;
  int64_t max_frames = int64_t{50} * 1000 * 1000;
  // > 0: parse only the first read_frames frames and stop reading there
  // (a query of the first B frames need not parse the rest; anything after
  // them, damage included, is not looked at). 0 = every frame.
  int64_t read_frames = 0;
  // Threads for the frames (core/share.h): set, the frame lines are parsed
  // and forward kinematics runs in chunks of frames through it, with the
  // same result and the same first error as on one thread. Empty: one.
  ShareFn share;

  bool IsValid(std::string* error) const;
};

enum class BvhChannel : uint8_t {
  kXposition,
  kYposition,
  kZposition,
  kXrotation,
  kYrotation,
  kZrotation,
};
template <>
struct EnumNames<BvhChannel> : EnumNamesBase<BvhChannel> {
  static constexpr const char* kNames[] = {"Xposition", "Yposition",
                                           "Zposition", "Xrotation",
                                           "Yrotation", "Zrotation"};
  static constexpr BvhChannel kLast = BvhChannel::kZrotation;
};

struct BvhJoint {
  std::string name;
  int parent = -1;                                   // -1 for the root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // file units
  std::vector<BvhChannel> channels;                  // file order
  int first_value = 0;  // index of its first channel within a frame's values
};

struct BvhEndSite {
  int parent = -1;                                   // the joint it ends
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // file units
};

// A BVH file as written: hierarchy in file order, raw channel values.
struct BvhDocument {
  std::vector<BvhJoint> joints;  // file order; parents come first
  std::vector<BvhEndSite> end_sites;
  int num_channels = 0;  // values per frame
  int num_frames = 0;
  double frame_time = 0;  // seconds
  // num_frames x num_channels, row-major, file units and degrees.
  std::vector<double> values;

  double value(int frame, int joint, int channel) const {
    return values[static_cast<size_t>(frame) * num_channels +
                  joints[joint].first_value + channel];
  }
  // Index of the joint called `name`, or -1.
  int FindJoint(std::string_view name) const;
};

// Parses BVH text. Errors name `source_name`, the line and the problem.
StatusOr<BvhDocument> ParseBvhDocument(std::string_view text,
                                       std::string_view source_name,
                                       const BvhOptions& options = {});

// Metres per file unit by the rest-pose rule above (0.01, 0.0254 or 1).
double DetectBvhScale(const BvhDocument& document);

// Forward kinematics of every frame. `scale_to_metres` 0 = DetectBvhScale.
// With `share`, in chunks of frames through it (the same positions).
// REQUIRES: `document` came from ParseBvhDocument (or is as consistent).
Motion BvhToMotion(const BvhDocument& document, double scale_to_metres,
                   const ShareFn& share = {});

// ParseBvhDocument + BvhToMotion.
StatusOr<Motion> ParseBvh(std::string_view text, const std::string& source_name,
                          const BvhOptions& options = {});
// Reads `path` and parses it; errors name `path`.
StatusOr<Motion> ReadBvhFile(const std::string& path,
                             const BvhOptions& options = {});

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_BVH_READER_H_
