#include "adapters/bvh_reader.h"

#include <sys/stat.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "adapters/mapped_file.h"
#include "adapters/text_scanner.h"
#include "core/enum_names.h"
#include "core/escape.h"

namespace kinematch {
namespace {

constexpr int kMaxChannelsPerJoint = 6;
// Largest magnitude of an OFFSET or channel value (file units or degrees):
// far beyond any rig, and small enough that forward kinematics over
// kMaxSkeletonJoints joints stays a finite float.
constexpr double kMaxBvhValue = 1e9;
// Longest joint name (real rigs: under 40 bytes).
constexpr size_t kMaxJointNameBytes = 256;
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
// Frames a chunk of the parse and of forward kinematics holds
// (BvhOptions::share): 0.1-0.2 ms of work each on a 30-joint rig.
constexpr int kFramesPerChunk = 32;

bool IsPosition(BvhChannel c) { return c <= BvhChannel::kZposition; }

class HierarchyParser {
 public:
  HierarchyParser(TextScanner* scanner, const BvhOptions& options,
                  BvhDocument* document)
      : scanner_(*scanner), options_(options), document_(*document) {}

  // Parses from "ROOT" up to and including the root's closing brace.
  Status ParseRoot() {
    std::string_view keyword = scanner_.Next();
    if (keyword != "ROOT") {
      return scanner_.Error("expected 'ROOT' after HIERARCHY, found " +
                            QuoteToken(keyword));
    }
    return ParseJoint(/*parent=*/-1, /*depth=*/0);
  }

 private:
  static constexpr int kMaxDepth = 1000;

  Status ParseOffset(const std::string& owner, Eigen::Vector3d* offset) {
    std::string_view token = scanner_.Next();
    if (token != "OFFSET") {
      return scanner_.Error("expected 'OFFSET' for " + owner + ", found " +
                            QuoteToken(token));
    }
    Status s;
    for (int k = 0; k < 3; ++k) {
      s = scanner_.NextDouble("OFFSET of " + owner, &(*offset)[k]);
      if (!s.ok()) return s;
      if (!(std::abs((*offset)[k]) <= kMaxBvhValue)) {
        char buffer[64];
        std::snprintf(buffer, sizeof(buffer), "%g is beyond +-%g", (*offset)[k],
                      kMaxBvhValue);
        return scanner_.Error("OFFSET of " + owner + ": " + buffer);
      }
    }
    return Status::Ok();
  }

  // After "CHANNELS": the count, then that many distinct channel names.
  Status ParseChannels(const std::string& owner,
                       std::vector<BvhChannel>* channels) {
    const int channels_line = scanner_.line();
    int64_t count = 0;
    std::string_view token = scanner_.Next();
    std::string problem;
    if (!ParseStrictInt(token, 0, kMaxChannelsPerJoint, &count, &problem)) {
      return scanner_.Error("CHANNELS of " + owner + ": " + problem +
                            " (a joint has 0 to 6 channels)");
    }
    for (int64_t c = 0; c < count; ++c) {
      std::string_view channel_name = scanner_.Next();
      BvhChannel channel;
      if (!ParseEnum(channel_name, &channel)) {
        return scanner_.ErrorAtLine(
            channels_line, "CHANNELS of " + owner + " says " +
                               std::to_string(count) + " channels but lists " +
                               std::to_string(c) +
                               (channel_name.empty()
                                    ? std::string(" before the end of file")
                                    : " and then " + QuoteToken(channel_name) +
                                          ", which is not a channel name"));
      }
      if (std::find(channels->begin(), channels->end(), channel) !=
          channels->end()) {
        return scanner_.Error("CHANNELS of " + owner + " lists " +
                              std::string(channel_name) + " twice");
      }
      channels->push_back(channel);
    }
    return Status::Ok();
  }

  // After "ROOT" or "JOINT": name, '{', OFFSET, CHANNELS, children, '}'.
  Status ParseJoint(int parent, int depth) {
    if (depth > kMaxDepth) {
      return scanner_.Error("hierarchy nested deeper than " +
                            std::to_string(kMaxDepth) + " levels");
    }
    std::string_view name = scanner_.RestOfLine();
    if (!name.empty() && name.back() == '{') {
      return scanner_.Error("put '{' on its own line after joint " +
                            QuoteToken(name));
    }
    if (name.empty()) return scanner_.Error("joint without a name");
    if (name.size() > kMaxJointNameBytes) {
      return scanner_.Error("joint name " + QuoteToken(name) + " is " +
                            std::to_string(name.size()) +
                            " bytes, over the limit of " +
                            std::to_string(kMaxJointNameBytes));
    }
    if (static_cast<int>(document_.joints.size()) >= options_.max_joints) {
      return scanner_.Error("more than " + std::to_string(options_.max_joints) +
                            " joints");
    }
    const int index = static_cast<int>(document_.joints.size());
    document_.joints.emplace_back();
    {
      BvhJoint& joint = document_.joints.back();
      joint.name = std::string(name);
      joint.parent = parent;
    }
    const std::string owner = "joint " + EscapeText(name);
    Status s = scanner_.Expect("{");
    if (!s.ok()) return s;
    Eigen::Vector3d offset;
    s = ParseOffset(owner, &offset);
    if (!s.ok()) return s;
    document_.joints[index].offset = offset;

    if (scanner_.Peek() == "CHANNELS") {
      scanner_.Next();
      std::vector<BvhChannel> channels;
      s = ParseChannels(owner, &channels);
      if (!s.ok()) return s;
      BvhJoint& joint = document_.joints[index];
      joint.channels = std::move(channels);
      joint.first_value = document_.num_channels;
      document_.num_channels += static_cast<int>(joint.channels.size());
    } else {
      document_.joints[index].first_value = document_.num_channels;
    }

    for (;;) {
      std::string_view token = scanner_.Next();
      if (token == "}") return Status::Ok();
      if (token == "JOINT") {
        s = ParseJoint(index, depth + 1);
        if (!s.ok()) return s;
      } else if (token == "End") {
        s = scanner_.Expect("Site");
        if (!s.ok()) return s;
        s = scanner_.Expect("{");
        if (!s.ok()) return s;
        BvhEndSite site;
        site.parent = index;
        s = ParseOffset("the End Site of " + owner, &site.offset);
        if (!s.ok()) return s;
        s = scanner_.Expect("}");
        if (!s.ok()) return s;
        document_.end_sites.push_back(site);
      } else if (token.empty()) {
        return scanner_.Error("file ends inside " + owner + " (truncated?)");
      } else {
        return scanner_.Error("unexpected " + QuoteToken(token) + " in " +
                              owner + " (expected JOINT, End Site or '}')");
      }
    }
  }

  TextScanner& scanner_;
  const BvhOptions& options_;
  BvhDocument& document_;
};

// Names the joint whose channels hold value `index` of a frame.
std::string JointOfValue(const BvhDocument& document, int index) {
  for (const BvhJoint& joint : document.joints) {
    if (index >= joint.first_value &&
        index < joint.first_value + static_cast<int>(joint.channels.size())) {
      return joint.name;
    }
  }
  return "?";
}

// The value after `label` ("Frames:", "Time:"): the next token, or the rest
// of this one where a writer glued them ("Frames:12"). Anything else is an
// error naming what came instead of the label, which follows `after`.
Status LabelledValue(TextScanner& scanner, std::string_view label,
                     const char* after, std::string_view* value) {
  const std::string_view token = scanner.Next();
  if (token == label) {
    *value = scanner.Next();
  } else if (token.substr(0, label.size()) == label) {
    *value = token.substr(label.size());
  } else {
    return scanner.Error("expected '" + std::string(label) + "' after " +
                         after + ", found " + QuoteToken(token));
  }
  return Status::Ok();
}

// "MOTION", "Frames: N" and "Frame Time: T" (some writers glue the label
// and the value: "Frames:12"), with the rate in range and nothing after it.
Status ParseMotionHeader(TextScanner& scanner, const BvhOptions& options,
                         int64_t* frames, int* frames_line,
                         double* frame_time) {
  Status s = scanner.Expect("MOTION");
  if (!s.ok()) return s;
  std::string_view count_token;
  s = LabelledValue(scanner, "Frames:", "MOTION", &count_token);
  if (!s.ok()) return s;
  *frames_line = scanner.line();
  std::string problem;
  if (!ParseStrictInt(count_token, 0, options.max_frames, frames, &problem)) {
    return scanner.Error("Frames: " + problem);
  }
  s = scanner.Expect("Frame");
  if (!s.ok()) return s;
  std::string_view time_token;
  s = LabelledValue(scanner, "Time:", "'Frame'", &time_token);
  if (!s.ok()) return s;
  if (!ParseStrictDouble(time_token, frame_time, &problem)) {
    return scanner.Error("Frame Time: " + problem);
  }
  if (!(*frame_time > 0)) {
    return scanner.Error("Frame Time must be positive, got " +
                         QuoteToken(time_token));
  }
  // The rate sizes the resampled features (a rate of 1e-6 Hz would ask for
  // billions of feature frames per source frame): bounded, see core/motion.h.
  if (!SourceFpsInRange(1.0 / *frame_time)) {
    char buffer[160];
    std::snprintf(buffer, sizeof(buffer),
                  "Frame Time %g s is a frame rate of %g Hz, outside [%g, %g] "
                  "Hz (Frame Time %g to %g s)",
                  *frame_time, 1.0 / *frame_time, kMinSourceFps, kMaxSourceFps,
                  1.0 / kMaxSourceFps, 1.0 / kMinSourceFps);
    return scanner.Error(buffer);
  }
  if (!scanner.RestOfLine().empty()) {
    return scanner.Error("unexpected text after the Frame Time");
  }
  return Status::Ok();
}

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\v' || c == '\f'; }

// Frame f's line (0-based; line `line_number` of the file): exactly
// document.num_channels finite values within +-kMaxBvhValue, into out.
Status ParseFrameLine(const TextScanner& scanner, std::string_view line,
                      int line_number, int f, const BvhDocument& document,
                      double* out) {
  const int channels = document.num_channels;
  std::string problem;
  const char* p = line.data();
  const char* end = p + line.size();
  int n = 0;
  while (true) {
    while (p < end && IsBlank(*p)) ++p;
    if (p >= end) break;
    const char* start = p;
    double v = 0;
    // Fast path: a plain decimal, scanned and converted in one pass
    // (adapters/text_scanner.h); the strict parser does the rest and
    // explains.
    const char* number_end =
        n < channels ? ParsePlainDecimalPrefix(p, end, &v) : nullptr;
    if (number_end != nullptr && (number_end == end || IsBlank(*number_end)) &&
        std::abs(v) <= kMaxBvhValue) {
      p = number_end;
      out[n] = v;
      ++n;
      continue;
    }
    while (p < end && !IsBlank(*p)) ++p;
    if (n >= channels) {
      ++n;
      continue;  // counting the surplus for the message
    }
    std::string_view token_view(start, static_cast<size_t>(p - start));
    if (!ParseStrictDouble(token_view, &v, &problem)) {
      return scanner.ErrorAtLine(
          line_number, "frame " + std::to_string(f + 1) + ", value " +
                           std::to_string(n + 1) + " (joint " +
                           JointOfValue(document, n) + "): " + problem);
    }
    if (!(std::abs(v) <= kMaxBvhValue)) {
      char buffer[64];
      std::snprintf(buffer, sizeof(buffer), "%g is beyond +-%g", v,
                    kMaxBvhValue);
      return scanner.ErrorAtLine(
          line_number, "frame " + std::to_string(f + 1) + ", value " +
                           std::to_string(n + 1) + " (joint " +
                           JointOfValue(document, n) + "): " + buffer);
    }
    out[n] = v;
    ++n;
  }
  if (n != channels) {
    std::string message = "frame " + std::to_string(f + 1) + ": expected " +
                          std::to_string(channels) + " channel values, got " +
                          std::to_string(n);
    if (n < channels) {
      message += " (ran out in joint " + JointOfValue(document, n) + ")";
    }
    return scanner.ErrorAtLine(line_number, message);
  }
  return Status::Ok();
}

bool IsBlankLine(std::string_view line) {
  return line.find_first_not_of(" \t\v\f") == std::string_view::npos;
}

Status ParseMotion(TextScanner& scanner, const BvhOptions& options,
                   std::string_view text_size_hint, BvhDocument* document) {
  int64_t frames = 0;
  int frames_line = 0;
  double frame_time = 0;
  if (Status s = ParseMotionHeader(scanner, options, &frames, &frames_line,
                                   &frame_time);
      !s.ok()) {
    return s;
  }
  if (document->num_channels == 0 && frames > 0) {
    return Status::NotSupported(std::string(scanner.source_name()) +
                                ": no joint has channels");
  }
  // Every value takes at least two bytes (a digit and a separator), so the
  // frame count must fit in what is left of the file: checked before
  // allocating (a corrupt "Frames: 2000000000" must not allocate 2e9 rows).
  const int64_t values = frames * document->num_channels;
  if (values > static_cast<int64_t>(text_size_hint.size()) / 2 + 1) {
    return scanner.ErrorAtLine(frames_line,
                               "Frames: " + std::to_string(frames) + " x " +
                                   std::to_string(document->num_channels) +
                                   " channels cannot fit in a file of " +
                                   std::to_string(text_size_hint.size()) +
                                   " bytes (truncated file?)");
  }
  const int64_t declared = frames;
  if (options.read_frames > 0) frames = std::min(frames, options.read_frames);
  document->num_frames = static_cast<int>(frames);
  document->frame_time = frame_time;
  document->values.resize(static_cast<size_t>(frames * document->num_channels));

  // The frame lines, found one after another, then parsed in chunks of
  // frames (BvhOptions::share); the error is the first bad frame's, as
  // when parsed in order.
  struct FrameLine {
    std::string_view text;
    int line;
  };
  std::vector<FrameLine> lines;
  lines.reserve(static_cast<size_t>(frames));
  std::string_view line;
  while (static_cast<int64_t>(lines.size()) < frames &&
         scanner.NextLine(&line)) {
    if (!IsBlankLine(line)) lines.push_back({line, scanner.line()});
  }
  const int found = static_cast<int>(lines.size());
  const int chunks = (found + kFramesPerChunk - 1) / kFramesPerChunk;
  std::vector<Status> errors(static_cast<size_t>(chunks));
  ShareItems(options.share, chunks, [&](int c) {
    const int end = std::min(found, (c + 1) * kFramesPerChunk);
    for (int f = c * kFramesPerChunk; f < end; ++f) {
      Status s =
          ParseFrameLine(scanner, lines[f].text, lines[f].line, f, *document,
                         document->values.data() +
                             static_cast<size_t>(f) * document->num_channels);
      if (!s.ok()) {
        errors[c] = std::move(s);
        return;
      }
    }
  });
  for (Status& s : errors) {
    if (!s.ok()) return std::move(s);
  }
  if (found < frames) {
    return scanner.Error("file ends after " + std::to_string(found) + " of " +
                         std::to_string(frames) + " frames (truncated?)");
  }
  if (frames < declared) return Status::Ok();  // read_frames: stop here
  while (scanner.NextLine(&line)) {
    if (!IsBlankLine(line)) {
      return scanner.Error(
          "more frame lines than 'Frames: " + std::to_string(frames) + "'");
    }
  }
  return Status::Ok();
}

// m = m * (rotation about one axis, angle in degrees): only the two columns
// of the rotated plane change.
inline void RotateColumns(Eigen::Matrix3d* m, BvhChannel channel,
                          double degrees) {
  const double r = degrees * kDegToRad;
  const double c = std::cos(r);
  const double s = std::sin(r);
  int a, b;  // (M R)[:, a] = c M[:, a] + s M[:, b]; (M R)[:, b] = c M[:, b] - s
             // M[:, a]
  switch (channel) {
    case BvhChannel::kXrotation:
      a = 1, b = 2;
      break;
    case BvhChannel::kYrotation:
      a = 2, b = 0;
      break;
    default:  // kZrotation
      a = 0, b = 1;
      break;
  }
  const Eigen::Vector3d ca = m->col(a), cb = m->col(b);
  m->col(a) = c * ca + s * cb;
  m->col(b) = c * cb - s * ca;
}

// Per joint, decided once: which values feed its translation and rotation.
struct FkPlan {
  int position_value[3];  // value index per axis, -1 if none
  int rotation_begin;     // into the rotation steps
  int rotation_end;
};
struct FkRotationStep {
  BvhChannel axis;
  int value;
};

// Forward kinematics of frames [begin, end) into positions (num_frames x
// joints x 3): BvhToMotion's loop, for one chunk of frames.
void FramesToPositions(const BvhDocument& document, const FkPlan* plans,
                       const FkRotationStep* rotation_steps, double scale,
                       int begin, int end, float* positions) {
  const int n = static_cast<int>(document.joints.size());
  // The joints' global frames, on the stack for any usual rig: a chunk
  // allocates nothing, so it never waits on the heap's lock, which a
  // query's index loader takes thousands of times beside it (its motion
  // names).
  constexpr int kStackJoints = 256;
  Eigen::Matrix3d stack_rotation[kStackJoints];
  Eigen::Vector3d stack_position[kStackJoints];
  std::vector<Eigen::Matrix3d> heap_rotation;
  std::vector<Eigen::Vector3d> heap_position;
  Eigen::Matrix3d* rotation = stack_rotation;
  Eigen::Vector3d* position = stack_position;
  if (n > kStackJoints) {
    heap_rotation.resize(n);
    heap_position.resize(n);
    rotation = heap_rotation.data();
    position = heap_position.data();
  }
  for (int f = begin; f < end; ++f) {
    const double* values =
        document.values.data() + static_cast<size_t>(f) * document.num_channels;
    float* out = positions + static_cast<size_t>(f) * n * 3;
    for (int j = 0; j < n; ++j) {
      const BvhJoint& joint = document.joints[j];
      const FkPlan& plan = plans[j];
      Eigen::Vector3d t;
      for (int k = 0; k < 3; ++k) {
        const int v = plan.position_value[k];
        if (v < 0) {
          t[k] = joint.offset[k];
        } else if (joint.parent < 0) {
          t[k] = joint.offset[k] + values[v];
        } else {
          t[k] = values[v];
        }
      }
      t *= scale;
      // global = parent global * R_1 * R_2 * R_3, each axis rotation applied
      // in place (it changes two columns): a third of the multiplications of
      // composing 3x3 matrices (perf: FK was the largest cost of reading a
      // 100-joint CMU file).
      Eigen::Matrix3d& g = rotation[j];
      if (joint.parent < 0) {
        position[j] = t;
        g.setIdentity();
      } else {
        const int p = joint.parent;
        position[j] = position[p] + rotation[p] * t;
        g = rotation[p];
      }
      for (int r = plan.rotation_begin; r < plan.rotation_end; ++r) {
        RotateColumns(&g, rotation_steps[r].axis,
                      values[rotation_steps[r].value]);
      }
      out[3 * j + 0] = ClampToFloat(position[j].x());
      out[3 * j + 1] = ClampToFloat(position[j].y());
      out[3 * j + 2] = ClampToFloat(position[j].z());
    }
  }
}

}  // namespace

bool BvhOptions::IsValid(std::string* error) const {
  if (!(scale_to_metres >= 0) || !std::isfinite(scale_to_metres)) {
    *error = "scale_to_metres must be >= 0 (0 = detect)";
    return false;
  }
  if (max_joints < 1 || max_frames < 0 || read_frames < 0) {
    *error = "max_joints must be >= 1, max_frames and read_frames >= 0";
    return false;
  }
  return true;
}

int BvhDocument::FindJoint(std::string_view name) const {
  for (size_t j = 0; j < joints.size(); ++j) {
    if (joints[j].name == name) return static_cast<int>(j);
  }
  return -1;
}

StatusOr<BvhDocument> ParseBvhDocument(std::string_view text,
                                       std::string_view source_name,
                                       const BvhOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return Status::InvalidArgument(error);
  if (Status s = CheckNotUtf16(text, source_name); !s.ok()) return s;
  TextScanner scanner(text, source_name);
  BvhDocument document;
  if (scanner.AtEnd()) {
    return scanner.Error("empty file (expected HIERARCHY)");
  }
  std::string_view first = scanner.Next();
  // A UTF-8 byte order mark is allowed in front of HIERARCHY.
  if (first.substr(0, 3) == "\xEF\xBB\xBF") first.remove_prefix(3);
  if (first != "HIERARCHY") {
    return scanner.Error("not a BVH file: expected HIERARCHY, found " +
                         QuoteToken(first));
  }
  HierarchyParser hierarchy(&scanner, options, &document);
  Status s = hierarchy.ParseRoot();
  if (!s.ok()) return s;
  if (scanner.Peek() == "ROOT") {
    return Status::NotSupported(std::string(source_name) + ":" +
                                std::to_string(scanner.line()) +
                                ": more than one ROOT");
  }
  // The size of the text bounds the frame count (see ParseMotion).
  s = ParseMotion(scanner, options, text, &document);
  if (!s.ok()) return s;
  return document;
}

double DetectBvhScale(const BvhDocument& document) {
  // Longest path through the tree, edge length = |OFFSET| of the child
  // (the root's own OFFSET is a placement, not a bone).
  const int n = static_cast<int>(document.joints.size());
  if (n == 0) return 0.01;
  std::vector<double> down(n, 0.0);  // longest path from joint into subtree
  double diameter = 0;
  std::vector<double> best2(n, 0.0);  // second longest child branch
  auto add_branch = [&](int parent, double length) {
    if (length > down[parent]) {
      best2[parent] = down[parent];
      down[parent] = length;
    } else if (length > best2[parent]) {
      best2[parent] = length;
    }
  };
  for (const BvhEndSite& site : document.end_sites) {
    add_branch(site.parent, site.offset.norm());
  }
  for (int j = n - 1; j >= 0; --j) {
    diameter = std::max(diameter, down[j] + best2[j]);
    const int parent = document.joints[j].parent;
    if (parent >= 0) {
      add_branch(parent, down[j] + document.joints[j].offset.norm());
    }
  }
  if (diameter < 10) return 1.0;
  if (diameter >= 40 && diameter < 90) return 0.0254;
  return 0.01;
}

Motion BvhToMotion(const BvhDocument& document, double scale_to_metres,
                   const ShareFn& share) {
  const double scale =
      scale_to_metres > 0 ? scale_to_metres : DetectBvhScale(document);
  const int n = static_cast<int>(document.joints.size());
  Motion motion;
  motion.fps = 1.0 / document.frame_time;
  motion.num_frames = document.num_frames;
  motion.skeleton.names.reserve(n);
  motion.skeleton.parents.reserve(n);
  motion.skeleton.offsets.reserve(n);
  for (const BvhJoint& joint : document.joints) {
    motion.skeleton.names.push_back(joint.name);
    motion.skeleton.parents.push_back(joint.parent);
    const Eigen::Vector3d o = joint.offset * scale;
    motion.skeleton.offsets.emplace_back(
        ClampToFloat(o.x()), ClampToFloat(o.y()), ClampToFloat(o.z()));
  }

  std::vector<FkPlan> plans(n);
  std::vector<FkRotationStep> rotation_steps;
  for (int j = 0; j < n; ++j) {
    const BvhJoint& joint = document.joints[j];
    FkPlan& plan = plans[j];
    plan.position_value[0] = plan.position_value[1] = plan.position_value[2] =
        -1;
    plan.rotation_begin = static_cast<int>(rotation_steps.size());
    for (size_t c = 0; c < joint.channels.size(); ++c) {
      const int value = joint.first_value + static_cast<int>(c);
      if (IsPosition(joint.channels[c])) {
        plan.position_value[static_cast<int>(joint.channels[c])] = value;
      } else {
        rotation_steps.push_back({joint.channels[c], value});
      }
    }
    plan.rotation_end = static_cast<int>(rotation_steps.size());
  }

  motion.positions.resize(static_cast<size_t>(document.num_frames) * n * 3);
  const int chunks =
      (document.num_frames + kFramesPerChunk - 1) / kFramesPerChunk;
  ShareItems(share, chunks, [&](int c) {
    FramesToPositions(document, plans.data(), rotation_steps.data(), scale,
                      c * kFramesPerChunk,
                      std::min(document.num_frames, (c + 1) * kFramesPerChunk),
                      motion.positions.data());
  });
  return motion;
}

StatusOr<Motion> ParseBvh(std::string_view text, const std::string& source_name,
                          const BvhOptions& options) {
  StatusOr<BvhDocument> document = ParseBvhDocument(text, source_name, options);
  if (!document.ok()) return document.status();
  Motion motion =
      BvhToMotion(*document, options.scale_to_metres, options.share);
  if (Status s = CheckMotionPositions(motion); !s.ok()) {
    return s.WithPrefix(EscapeText(source_name, kMaxErrorBytes / 4));
  }
  return motion;
}

StatusOr<Motion> ReadBvhFile(const std::string& path,
                             const BvhOptions& options) {
  // A regular file is mapped, not copied: the parser reads the page cache in
  // place, and with read_frames only the pages up to the last frame read are
  // touched (a one-shot `query --range 0:800` of a 2.4 MB take faulted ~600
  // fresh pages for the copy). Anything else (a FIFO, a file over
  // ReadTextFile's limit, a failed map) goes through ReadTextFile, which
  // names the problem.
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0 &&
      st.st_size <= (int64_t{4} << 30)) {
    StatusOr<std::shared_ptr<MappedFile>> file =
        MappedFile::Open(path, MappedFile::Populate::kOnTouch);
    if (file.ok()) {
      return ParseBvh(std::string_view((*file)->data(), (*file)->size()), path,
                      options);
    }
  }
  std::string text;
  Status s = ReadTextFile(path, &text);
  if (!s.ok()) return s;
  return ParseBvh(text, path, options);
}

}  // namespace kinematch
