// core/features.h: normalised per-frame features of a body motion.
//
// Retrieval compares motions performed anywhere in the room, facing any way,
// by actors of any size. Each frame of a BodyMotion becomes:
//   - pose: the feature-set joints relative to the pelvis, rotated about the
//     vertical axis so the body faces +Z (heading from the hip and shoulder
//     lines), divided by the body size (leg + spine bone path, measured on
//     the first frame: bone lengths are constant);
//   - root: pelvis height above the lower ankle, forward and lateral pelvis
//     speed in the heading frame, and the yaw rate, each scaled to a quarter
//     second so their magnitudes are comparable with the pose's. The yaw rate
//     is what tells walk-turn-left from walk-turn-right once the heading is
//     normalised away: it is the heading change of the pelvis (hip line)
//     over the last turn_seconds per quarter second (the gait's own sway
//     averages out; a causal window, so live and batch agree), each frame's
//     change capped at turn_rate_cap / fps (a heading that snaps between
//     two frames is not a turn a body makes), signed (left
//     positive, so a mirror flips it), times turn_weight, and scaled down
//     when the pelvis travels slower than half a body size per second over
//     that window (turning on the spot in a throw or a twist is not a turn
//     of the path).
//   - tracks: each feature-set joint minus its canonical parent, in the same
//     heading-aligned, size-normalised frame: the points that kinetic
//     intervals fit (they lie on a sphere of radius bone length / body size).
// Frames are resampled to a common rate first (lengths in frames mean
// different things at 30 and 120 Hz; docs/design.md, "Motion model").
//
// Data layout: features are frames x dims, row-major; dims = 3 * joints + 4
// (the four root channels last); tracks are frames x joints x 3.
//
// FrameNormalizer is the incremental form (one source frame in, zero or more
// resampled feature frames out); NormalizeMotion runs it over a whole motion,
// so batch and live agree bit for bit.
//
// Thread safety: FrameNormalizer is not thread-safe (one per stream); the
// free functions are pure.

#ifndef KINEMATCH_CORE_FEATURES_H_
#define KINEMATCH_CORE_FEATURES_H_

#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/motion.h"

namespace kinematch {

// Feature sets of Krüger et al. (paper §7.3), on the canonical body.
enum class FeatureSet {
  kF15,  // wrists, ankles, head
  kF30,  // + elbows, knees, chest
  kF39,  // + shoulders, lower back
  kAll,  // every canonical body joint except the pelvis (the origin)
};

// "F15", "F30", "F39", "all"; parsed ignoring case.
template <>
struct EnumNames<FeatureSet> : EnumNamesBase<FeatureSet> {
  static constexpr const char* kNames[] = {"F15", "F30", "F39", "all"};
  static constexpr FeatureSet kLast = FeatureSet::kAll;
  static constexpr NameCase kCase = NameCase::kIgnore;
};
// The name's old function, for python/kinematch_module.cc; other code calls
// EnumName (core/enum_names.h).
inline const char* FeatureSetName(FeatureSet set) { return EnumName(set); }
// The Body joints of a set, in a fixed order.
const std::vector<int>& FeatureJoints(FeatureSet set);

constexpr int kRootChannels = 4;  // height, forward, lateral, yaw rate

struct NormalizeOptions {
  FeatureSet feature_set = FeatureSet::kF15;
  // Common frame rate of the features, Hz.
  double fps = 30;
  // Weight of the four root channels relative to the pose channels.
  float root_weight = 1.0f;
  // The yaw-rate channel: the pelvis heading change over the last
  // turn_seconds (fewer at a motion's start) per quarter second, times
  // turn_weight (on top of root_weight), gated by travel speed (see above).
  // turn_seconds = 0 (under one feature frame) is the old channel: the
  // per-frame rate of the hip + shoulder heading, ungated, which index
  // files written before these fields had (index_file.cc reads 0 and 1 for
  // them).
  double turn_seconds = 1.0;
  float turn_weight = 2.0f;
  // Cap on the heading rate that enters the yaw-rate channel, rad/s: each
  // feature frame's heading change counts at most turn_rate_cap / fps, so
  // a heading that snaps (two poses facing apart joined by a short blend)
  // adds at most turn_rate_cap x the snap's duration. 8 lies above every
  // frame of HDM05 (max 4.1) and Bandai-2 (max 6.5, a walk turn); see
  // docs/design.md "A heading snap at a join". 0 = no cap, which index
  // files written before this field had (index_file.cc reads 0).
  double turn_rate_cap = 8.0;

  bool IsValid(std::string* error) const;
  int num_joints() const {
    return static_cast<int>(FeatureJoints(feature_set).size());
  }
  int dims() const { return 3 * num_joints() + kRootChannels; }
};

// Normalised features of a whole motion.
struct FeatureSequence {
  double fps = 0;
  int num_frames = 0;
  int dims = 0;
  int num_tracks = 0;
  float body_size = 0;          // metres (leg + spine path)
  std::vector<float> features;  // num_frames x dims
  std::vector<float> tracks;    // num_frames x num_tracks x 3
  // Source frame (fractional) of each feature frame: feature frame i is at
  // time i / fps, that is source frame i * source_fps / fps.
  double source_fps = 0;

  const float* feature(int f) const {
    return features.data() + static_cast<size_t>(f) * dims;
  }
  const float* track(int f) const {
    return tracks.data() + static_cast<size_t>(f) * num_tracks * 3;
  }
};

// Incremental normaliser: Push() one body frame (kBodyJointCount x 3 floats,
// global metres, Y up) at source_fps; the resampled frames it completes are
// appended to the output vectors. One Push() appends at most
// ceil(fps / kMinSourceFps) + 2 frames (1002 at the 1000 Hz maximum): with
// source_fps in [kMinSourceFps, kMaxSourceFps] (core/motion.h), which every
// reader and the session manager enforce, that is every frame due; below it
// the rest follows on later pushes, so a hostile rate costs bounded work.
class FrameNormalizer {
 public:
  FrameNormalizer(const NormalizeOptions& options, double source_fps);
  FrameNormalizer(const FrameNormalizer&) = delete;
  FrameNormalizer& operator=(const FrameNormalizer&) = delete;

  // Appends zero or more frames to *features (dims each) and *tracks
  // (num_tracks * 3 each). Returns the number of frames appended.
  // REQUIRES: body has kBodyJointCount * 3 finite floats.
  int Push(const float* body, std::vector<float>* features,
           std::vector<float>* tracks);

  float body_size() const { return body_size_; }
  int frames_in() const { return frames_in_; }
  int frames_out() const { return frames_out_; }
  const NormalizeOptions& options() const { return options_; }

 private:
  void Emit(const float* body, std::vector<float>* features,
            std::vector<float>* tracks);
  // One frame's heading change, clamped to +-turn_step_cap_ (0: as is).
  float CapTurn(float delta) const;

  const NormalizeOptions options_;
  const double source_fps_;
  int frames_in_ = 0;
  int frames_out_ = 0;
  float body_size_ = 0;
  std::vector<float> prev_in_;    // last source frame
  std::vector<float> interp_;     // scratch: interpolated body frame
  std::vector<float> prev_body_;  // last emitted body frame (for velocity)
  float prev_yaw_ = 0;
  // Unwrapped heading of the last turn_frames_ + 1 emitted frames (a ring
  // indexed by frames_out_), for the windowed yaw rate.
  int turn_frames_ = 1;
  float turn_step_cap_ = 0;  // turn_rate_cap / fps, rad per feature frame
  float prev_pelvis_yaw_ = 0;
  double unwrapped_yaw_ = 0;
  std::vector<double> yaw_ring_;
  std::vector<float> pelvis_ring_;  // pelvis x, z of the same frames
};

// The whole motion through a FrameNormalizer.
FeatureSequence NormalizeMotion(const BodyMotion& motion,
                                const NormalizeOptions& options);

// Body size in metres from one body frame: mean leg (hip-knee-ankle) plus
// the pelvis-to-head spine path.
float BodySize(const float* body);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_FEATURES_H_
