#include "adapters/asf_amc_reader.h"

#include <Eigen/Core>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "adapters/text_scanner.h"
#include "core/escape.h"

namespace kinematch {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMetresPerInch = 0.0254;

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return out;
}

// Rotation by `radians` about axis 0 (x), 1 (y) or 2 (z).
Eigen::Matrix3d AxisRotation(int axis, double radians) {
  const double c = std::cos(radians);
  const double s = std::sin(radians);
  Eigen::Matrix3d m;
  switch (axis) {
    case 0:
      m << 1, 0, 0, 0, c, -s, 0, s, c;
      break;
    case 1:
      m << c, 0, s, 0, 1, 0, -s, 0, c;
      break;
    default:
      m << c, -s, 0, s, c, 0, 0, 0, 1;
      break;
  }
  return m;
}

// Parses "XYZ"-style axis orders (any permutation, any case).
bool ParseAxisOrder(std::string_view token, int order[3]) {
  if (token.size() != 3) return false;
  bool used[3] = {false, false, false};
  for (int i = 0; i < 3; ++i) {
    const char c = static_cast<char>(token[i] | 0x20);  // lower case
    if (c < 'x' || c > 'z' || used[c - 'x']) return false;
    used[c - 'x'] = true;
    order[i] = c - 'x';
  }
  return true;
}

// Rotations applied in `order` (the first listed first): R_3 * R_2 * R_1.
Eigen::Matrix3d ComposeApplied(const int order[3], const double radians[3]) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  for (int i = 0; i < 3; ++i) m = AxisRotation(order[i], radians[order[i]]) * m;
  return m;
}

struct AsfBone {
  std::string name;
  int line = 0;  // of its "begin"
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  double length = -1;
  double axis_angles[3] = {0, 0, 0};  // file angle units, x y z
  int axis_order[3] = {0, 1, 2};
  std::vector<int> dofs;  // 0 = rx, 1 = ry, 2 = rz, in AMC value order
  bool has_direction = false;
  int parent = -2;  // -2 = not yet in :hierarchy, -1 = the root
};

struct AsfSkeleton {
  double length_unit = 1.0;  // file units per inch
  bool radians = false;
  // Root AMC values: channel c is 0..2 = TX TY TZ, 3..5 = RX RY RZ.
  int root_order[6] = {0, 1, 2, 3, 4, 5};
  int root_axis[3] = {0, 1, 2};
  double root_position[3] = {0, 0, 0};
  double root_orientation[3] = {0, 0, 0};
  std::vector<AsfBone> bones;
  std::vector<std::vector<int>> children;  // index bones.size() = root

  int FindBone(std::string_view name) const {
    for (size_t b = 0; b < bones.size(); ++b) {
      if (bones[b].name == name) return static_cast<int>(b);
    }
    return -1;
  }
};

// Splits a line into at most `max` tokens; returns how many.
int Tokenize(std::string_view line, std::string_view* tokens, int max) {
  int n = 0;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i >= line.size()) break;
    const size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (n < max) tokens[n] = line.substr(start, i - start);
    ++n;
  }
  return n;
}

class AsfParser {
 public:
  AsfParser(std::string_view text, const std::string& name,
            const AmcOptions& options)
      : scanner_(text, name), options_(options) {}

  Status Parse(AsfSkeleton* skeleton) {
    skeleton_ = skeleton;
    std::string_view line;
    std::string section;
    bool saw_root = false, saw_bonedata = false, saw_hierarchy = false;
    AsfBone* bone = nullptr;
    bool in_hierarchy_block = false;
    while (scanner_.NextLine(&line)) {
      constexpr int kMaxTokens = 64;
      std::string_view tokens[kMaxTokens];
      const int n = Tokenize(line, tokens, kMaxTokens);
      if (n == 0 || tokens[0][0] == '#') continue;
      if (n > kMaxTokens) {
        return Error("line has more than " + std::to_string(kMaxTokens) +
                     " words");
      }
      const int count = n;
      if (tokens[0][0] == ':') {
        if (bone != nullptr)
          return Error("bone " + bone->name + " has no 'end'");
        section = Lower(tokens[0]);
        if (section == ":root") saw_root = true;
        if (section == ":bonedata") saw_bonedata = true;
        if (section == ":hierarchy") saw_hierarchy = true;
        if (section == ":units" && count > 1) {
          // Tolerate ":units length 0.45" on one line.
          Status s = ParseUnits(tokens + 1, count - 1);
          if (!s.ok()) return s;
        }
        continue;
      }
      Status s;
      if (section == ":units") {
        s = ParseUnits(tokens, count);
      } else if (section == ":root") {
        s = ParseRoot(tokens, count);
      } else if (section == ":bonedata") {
        s = ParseBoneLine(tokens, count, &bone);
      } else if (section == ":hierarchy") {
        s = ParseHierarchyLine(tokens, count, &in_hierarchy_block);
      } else if (section.empty()) {
        return Error("expected a ':keyword' section, found " +
                     QuoteToken(tokens[0]) + " (not an ASF file?)");
      }
      // Other sections (:version, :name, :documentation, :skin) are skipped.
      if (!s.ok()) return s;
    }
    if (bone != nullptr) {
      return Error("file ends inside bone " + bone->name + " (truncated?)");
    }
    if (!saw_root || !saw_bonedata || !saw_hierarchy) {
      return Error(std::string("missing section ") +
                   (!saw_root       ? ":root"
                    : !saw_bonedata ? ":bonedata"
                                    : ":hierarchy") +
                   " (truncated or not an ASF file?)");
    }
    if (in_hierarchy_block) {
      return Error(":hierarchy has no 'end' (truncated?)");
    }
    for (const AsfBone& b : skeleton_->bones) {
      if (b.parent == -2) {
        return scanner_.ErrorAtLine(b.line,
                                    "bone " + b.name + " is not in :hierarchy");
      }
    }
    return Status::Ok();
  }

 private:
  Status Error(const std::string& message) const {
    return scanner_.Error(message);
  }

  Status Number(std::string_view token, const std::string& what,
                double* value) const {
    std::string problem;
    if (!ParseStrictDouble(token, value, &problem)) {
      return Error(what + ": " + problem);
    }
    return Status::Ok();
  }

  // The three numbers t[0], t[1], t[2] into out[0..2]; an error names `what`.
  Status Number3(const std::string_view* t, const std::string& what,
                 double* out) const {
    for (int k = 0; k < 3; ++k) {
      if (Status s = Number(t[k], what, &out[k]); !s.ok()) return s;
    }
    return Status::Ok();
  }

  Status ParseUnits(const std::string_view* t, int n) {
    const std::string key = Lower(t[0]);
    if (key == "length") {
      double v = 0;
      if (n != 2 || !ParseStrictDouble(t[1], &v, &problem_) || !(v > 0)) {
        return Error("bad units: 'length' needs one positive number, got '" +
                     std::string(n > 1 ? t[1] : "") + "'");
      }
      skeleton_->length_unit = v;
    } else if (key == "angle") {
      const std::string unit = n == 2 ? Lower(t[1]) : "";
      if (unit == "deg" || unit == "degree" || unit == "degrees") {
        skeleton_->radians = false;
      } else if (unit == "rad" || unit == "radian" || unit == "radians") {
        skeleton_->radians = true;
      } else {
        return Error("bad units: 'angle' must be deg or rad, got '" +
                     std::string(n > 1 ? t[1] : "") + "'");
      }
    } else if (key == "mass") {
      double v = 0;
      if (n != 2 || !ParseStrictDouble(t[1], &v, &problem_)) {
        return Error("bad units: 'mass' needs one number");
      }
    } else {
      return Error("bad units: unknown unit '" + std::string(t[0]) +
                   "' (expected mass, length or angle)");
    }
    return Status::Ok();
  }

  Status ParseRoot(const std::string_view* t, int n) {
    const std::string key = Lower(t[0]);
    if (key == "order") {
      if (n != 7)
        return Error("root order needs 6 channels, got " +
                     std::to_string(n - 1));
      bool used[6] = {false, false, false, false, false, false};
      for (int i = 0; i < 6; ++i) {
        const std::string c = Lower(t[i + 1]);
        int code = -1;
        if (c.size() == 2 && (c[0] == 't' || c[0] == 'r') && c[1] >= 'x' &&
            c[1] <= 'z') {
          code = (c[0] == 't' ? 0 : 3) + (c[1] - 'x');
        }
        if (code < 0 || used[code]) {
          return Error("root order: bad or repeated channel '" +
                       std::string(t[i + 1]) + "'");
        }
        used[code] = true;
        skeleton_->root_order[i] = code;
      }
    } else if (key == "axis") {
      if (n != 2 || !ParseAxisOrder(t[1], skeleton_->root_axis)) {
        return Error("root axis must be an order such as XYZ");
      }
    } else if (key == "position" || key == "orientation") {
      if (n != 4) return Error("root " + key + " needs 3 numbers");
      double* out = key == "position" ? skeleton_->root_position
                                      : skeleton_->root_orientation;
      Status s = Number3(t + 1, "root " + key, out);
      if (!s.ok()) return s;
    }
    return Status::Ok();
  }

  Status ParseBoneLine(const std::string_view* t, int n, AsfBone** bone) {
    const std::string key = Lower(t[0]);
    if (*bone == nullptr) {
      if (key != "begin") {
        return Error("expected 'begin' in :bonedata, found '" +
                     std::string(t[0]) + "'");
      }
      if (static_cast<int>(skeleton_->bones.size()) >= options_.max_bones) {
        return Error("more than " + std::to_string(options_.max_bones) +
                     " bones");
      }
      skeleton_->bones.emplace_back();
      *bone = &skeleton_->bones.back();
      (*bone)->line = scanner_.line();
      return Status::Ok();
    }
    AsfBone& b = **bone;
    if (key == "end") {
      if (b.name.empty()) return Error("bone without a name");
      if (!b.has_direction || b.length < 0) {
        return Error("bone " + b.name + " lacks direction or length");
      }
      for (size_t i = 0; i + 1 < skeleton_->bones.size(); ++i) {
        if (skeleton_->bones[i].name == b.name) {
          return Error("bone " + b.name + " defined twice");
        }
      }
      *bone = nullptr;
      return Status::Ok();
    }
    if (key == "name") {
      if (n != 2) return Error("bone name must be one word");
      if (Lower(t[1]) == "root") return Error("a bone may not be called root");
      b.name = std::string(t[1]);
    } else if (key == "direction") {
      if (n != 4) return Error("direction needs 3 numbers");
      Status s =
          Number3(t + 1, "direction of bone " + b.name, b.direction.data());
      if (!s.ok()) return s;
      const double norm = b.direction.norm();
      if (norm > 0) b.direction /= norm;
      b.has_direction = true;
    } else if (key == "length") {
      if (n != 2) return Error("length needs 1 number");
      Status s = Number(t[1], "length of bone " + b.name, &b.length);
      if (!s.ok()) return s;
      if (b.length < 0) return Error("negative length of bone " + b.name);
    } else if (key == "axis") {
      if (n != 5) return Error("axis needs 3 angles and an order such as XYZ");
      Status s = Number3(t + 1, "axis of bone " + b.name, b.axis_angles);
      if (!s.ok()) return s;
      if (!ParseAxisOrder(t[4], b.axis_order)) {
        return Error("axis order of bone " + b.name +
                     " must be like XYZ, got '" + std::string(t[4]) + "'");
      }
    } else if (key == "dof") {
      b.dofs.clear();
      for (int i = 1; i < n; ++i) {
        const std::string d = Lower(t[i]);
        if (d == "rx" || d == "ry" || d == "rz") {
          const int axis = d[1] - 'x';
          if (std::find(b.dofs.begin(), b.dofs.end(), axis) != b.dofs.end()) {
            return Error("dof " + d + " repeated in bone " + b.name);
          }
          b.dofs.push_back(axis);
        } else if (d == "tx" || d == "ty" || d == "tz" || d == "l") {
          return Status::NotSupported(
              EscapeText(scanner_.source_name(), kMaxErrorBytes / 4) + ":" +
              std::to_string(scanner_.line()) + ": bone " + EscapeText(b.name) +
              ": translation/length dof '" + d + "' is not supported");
        } else {
          return Error("unknown dof " + QuoteToken(t[i]) + " in bone " +
                       b.name);
        }
      }
    }
    // id, limits (and their continuation lines), bodymass, cofmass: ignored.
    return Status::Ok();
  }

  Status ParseHierarchyLine(const std::string_view* t, int n, bool* in_block) {
    const std::string key = Lower(t[0]);
    if (key == "begin") {
      *in_block = true;
      return Status::Ok();
    }
    if (key == "end") {
      *in_block = false;
      return Status::Ok();
    }
    if (!*in_block) return Error("hierarchy line outside begin/end");
    AsfSkeleton& sk = *skeleton_;
    if (sk.children.empty()) sk.children.resize(sk.bones.size() + 1);
    const int root_slot = static_cast<int>(sk.bones.size());
    int parent = -1;
    if (Lower(t[0]) != "root") {
      parent = sk.FindBone(t[0]);
      if (parent < 0) {
        return Error("hierarchy names unknown bone '" + std::string(t[0]) +
                     "'");
      }
    }
    for (int i = 1; i < n; ++i) {
      const int child = sk.FindBone(t[i]);
      if (child < 0) {
        return Error("hierarchy names unknown bone '" + std::string(t[i]) +
                     "'");
      }
      if (sk.bones[child].parent != -2) {
        return Error("bone " + sk.bones[child].name + " has two parents");
      }
      sk.bones[child].parent = parent;
      sk.children[parent < 0 ? root_slot : parent].push_back(child);
    }
    return Status::Ok();
  }

  TextScanner scanner_;
  const AmcOptions& options_;
  AsfSkeleton* skeleton_ = nullptr;
  std::string problem_;
};

// Output order: depth first from the root through :hierarchy. Returns the
// bones in that order; an unreachable bone (a cycle) is an error.
Status OrderBones(const AsfSkeleton& sk, const std::string& asf_name,
                  std::vector<int>* order) {
  order->clear();
  if (sk.bones.empty()) return Status::Ok();
  const int root_slot = static_cast<int>(sk.bones.size());
  std::vector<int> stack;
  const auto& roots = sk.children[root_slot];
  for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.push_back(*it);
  while (!stack.empty()) {
    const int b = stack.back();
    stack.pop_back();
    order->push_back(b);
    const auto& kids = sk.children[b];
    for (auto it = kids.rbegin(); it != kids.rend(); ++it) stack.push_back(*it);
  }
  if (order->size() != sk.bones.size()) {
    return Status::Corruption(asf_name +
                              ": :hierarchy has a cycle (some bones cannot be "
                              "reached from the root)");
  }
  return Status::Ok();
}

// Where a parsed skeleton's data go: the output joints (root, then the
// bones in `order`) and the value slots of an AMC frame (the root's 6, then
// each bone's dofs).
struct AmcLayout {
  std::vector<int> order;         // bones, depth first (OrderBones)
  std::vector<int> output_index;  // bone -> output joint
  std::vector<int> slot;          // bone -> its first value in a frame
  int num_values = 6;             // values per frame
  double scale = 1;               // metres per ASF length unit
  double asf_angle = 1;           // radians per ASF angle unit
};

AmcLayout LayOutBones(const AsfSkeleton& sk, std::vector<int> order) {
  const int num_bones = static_cast<int>(sk.bones.size());
  AmcLayout l;
  l.order = std::move(order);
  l.scale = kMetresPerInch / sk.length_unit;
  l.asf_angle = sk.radians ? 1.0 : kPi / 180.0;
  l.output_index.resize(num_bones);
  l.slot.resize(num_bones);
  for (int b = 0; b < num_bones; ++b) {
    l.slot[b] = l.num_values;
    l.num_values += static_cast<int>(sk.bones[b].dofs.size());
  }
  for (size_t i = 0; i < l.order.size(); ++i) {
    l.output_index[l.order[i]] = static_cast<int>(i) + 1;
  }
  return l;
}

// The output skeleton: the root at its ASF position, each bone offset by
// its direction times its length.
void BuildSkeleton(const AsfSkeleton& sk, const AmcLayout& l, Skeleton* out) {
  out->names.push_back("root");
  out->parents.push_back(-1);
  out->offsets.push_back(
      ClampToFloat(Eigen::Vector3d(sk.root_position[0], sk.root_position[1],
                                   sk.root_position[2]) *
                   l.scale));
  for (int b : l.order) {
    const AsfBone& bone = sk.bones[b];
    out->names.push_back(bone.name);
    out->parents.push_back(bone.parent < 0 ? 0 : l.output_index[bone.parent]);
    out->offsets.push_back(
        ClampToFloat(Eigen::Vector3d(bone.direction * bone.length * l.scale)));
  }
}

// Reads the AMC frames into values() (frames x num_values, in the layout's
// slots): keywords before the first frame, then a frame number line
// followed by one line per bone with dofs, in any order, each exactly once.
class AmcFrameReader {
 public:
  AmcFrameReader(std::string_view amc, const std::string& amc_name,
                 const std::string& asf_name, const AsfSkeleton& sk,
                 const AmcLayout& layout, const AmcOptions& options)
      : scanner_(amc, amc_name),
        asf_name_(asf_name),
        sk_(sk),
        layout_(layout),
        options_(options),
        num_bones_(static_cast<int>(sk.bones.size())),
        angle_(layout.asf_angle),
        seen_(num_bones_ + 1) {}

  Status Read() {
    std::string_view line;
    while (scanner_.NextLine(&line)) {
      constexpr int kMaxTokens = 8;
      std::string_view tokens[kMaxTokens];
      const int n = Tokenize(line, tokens, kMaxTokens);
      if (n == 0 || tokens[0][0] == '#') continue;
      if (tokens[0][0] == ':') {
        if (Status s = Keyword(tokens[0]); !s.ok()) return s;
        continue;
      }
      const char first = tokens[0][0];
      if (n == 1 && first >= '0' && first <= '9') {
        bool stop = false;
        if (Status s = FrameNumber(tokens[0], &stop); !s.ok()) return s;
        if (stop) break;
        continue;
      }
      if (num_frames_ == 0) {
        return scanner_.Error("expected a frame number, found " +
                              QuoteToken(tokens[0]) + " (not an AMC file?)");
      }
      if (Status s = BoneLine(tokens, n); !s.ok()) return s;
    }
    if (Status s = FinishFrame(); !s.ok()) return s;
    if (num_frames_ == 0) {
      return scanner_.Error("no frames (empty or truncated AMC)");
    }
    return Status::Ok();
  }

  const std::vector<double>& values() const { return values_; }
  int num_frames() const { return num_frames_; }
  double angle() const { return angle_; }  // radians per AMC angle unit

 private:
  Status Keyword(std::string_view token) {
    if (num_frames_ > 0) {
      return scanner_.Error("keyword " + QuoteToken(token) +
                            " after the first frame");
    }
    const std::string key = Lower(token);
    if (key == ":radians") angle_ = 1.0;
    if (key == ":degrees") angle_ = kPi / 180.0;
    return Status::Ok();
  }

  // Closes the previous frame and opens the next; *stop once read_frames
  // frames are read.
  Status FrameNumber(std::string_view token, bool* stop) {
    int64_t number = 0;
    if (!ParseStrictInt(token, 0, int64_t{1} << 40, &number, &problem_)) {
      return scanner_.Error("frame number: " + problem_);
    }
    if (Status s = FinishFrame(); !s.ok()) return s;
    if (options_.read_frames > 0 && num_frames_ >= options_.read_frames) {
      *stop = true;
      return Status::Ok();
    }
    if (num_frames_ > 0 && number != last_frame_number_ + 1) {
      return scanner_.Error("frame " + std::to_string(number) +
                            " follows frame " +
                            std::to_string(last_frame_number_));
    }
    if (num_frames_ >= options_.max_frames) {
      return scanner_.Error("more than " + std::to_string(options_.max_frames) +
                            " frames");
    }
    last_frame_number_ = number;
    frame_line_ = scanner_.line();
    ++num_frames_;
    values_.resize(values_.size() + layout_.num_values, 0.0);
    std::fill(seen_.begin(), seen_.end(), 0);
    predicted_ = 0;
    return Status::Ok();
  }

  // One bone's values into the current frame.
  Status BoneLine(const std::string_view* tokens, int n) {
    int bone = -1;  // num_bones_ = root
    int count = 6;
    int first_slot = 0;
    if (tokens[0] == "root") {
      bone = num_bones_;
    } else {
      // Bones usually come in the same order every frame.
      if (predicted_ < num_bones_ && sk_.bones[predicted_].name == tokens[0]) {
        bone = predicted_;
      } else {
        bone = sk_.FindBone(tokens[0]);
      }
      if (bone < 0) {
        return scanner_.Error("unknown bone " + QuoteToken(tokens[0]) +
                              " (not in " + asf_name_ + ")");
      }
      predicted_ = bone + 1;
      count = static_cast<int>(sk_.bones[bone].dofs.size());
      first_slot = layout_.slot[bone];
    }
    const std::string_view bone_name = tokens[0];
    if (seen_[bone]) {
      return scanner_.Error("bone " + EscapeText(bone_name) +
                            " appears twice in frame " +
                            std::to_string(last_frame_number_));
    }
    seen_[bone] = 1;
    if (n - 1 != count) {
      return scanner_.Error("expected " + std::to_string(count) +
                            " values for bone " + EscapeText(bone_name) +
                            ", got " + std::to_string(n - 1));
    }
    double* out = values_.data() +
                  static_cast<size_t>(num_frames_ - 1) * layout_.num_values +
                  first_slot;
    for (int i = 0; i < count; ++i) {
      if (!ParseStrictDouble(tokens[i + 1], &out[i], &problem_)) {
        return scanner_.Error("bone " + EscapeText(bone_name) + ", value " +
                              std::to_string(i + 1) + ": " + problem_);
      }
    }
    return Status::Ok();
  }

  // The current frame has its root and every bone with dofs.
  Status FinishFrame() const {
    if (num_frames_ == 0) return Status::Ok();
    if (!seen_[num_bones_]) {
      return scanner_.ErrorAtLine(
          frame_line_,
          "frame " + std::to_string(last_frame_number_) + " has no root line");
    }
    for (int b = 0; b < num_bones_; ++b) {
      if (!seen_[b] && !sk_.bones[b].dofs.empty()) {
        return scanner_.ErrorAtLine(
            frame_line_, "frame " + std::to_string(last_frame_number_) +
                             " is missing bone " + sk_.bones[b].name);
      }
    }
    return Status::Ok();
  }

  TextScanner scanner_;
  const std::string& asf_name_;
  const AsfSkeleton& sk_;
  const AmcLayout& layout_;
  const AmcOptions& options_;
  const int num_bones_;
  double angle_;
  std::vector<double> values_;
  std::vector<char> seen_;
  int num_frames_ = 0;
  int64_t last_frame_number_ = 0;
  int frame_line_ = 0;
  int predicted_ = 0;
  std::string problem_;
};

// A bone's rest frame: C (its ASF axis), C^-1 and its offset in metres.
struct BoneRest {
  Eigen::Matrix3d c;
  Eigen::Matrix3d c_inv;
  Eigen::Vector3d offset;
};

std::vector<BoneRest> RestFrames(const AsfSkeleton& sk, const AmcLayout& l) {
  std::vector<BoneRest> rest(sk.bones.size());
  for (size_t b = 0; b < sk.bones.size(); ++b) {
    const AsfBone& bone = sk.bones[b];
    double radians[3];
    for (int k = 0; k < 3; ++k) radians[k] = bone.axis_angles[k] * l.asf_angle;
    rest[b].c = ComposeApplied(bone.axis_order, radians);
    rest[b].c_inv = rest[b].c.transpose();
    rest[b].offset = bone.direction * bone.length * l.scale;
  }
  return rest;
}

// Forward kinematics of every frame's values into motion->positions (joint
// order of BuildSkeleton): L = C M C^-1 per bone, M the product of its dof
// rotations in file order.
void AmcForwardKinematics(const AsfSkeleton& sk, const AmcLayout& l,
                          const std::vector<double>& values, int num_frames,
                          double amc_angle, Motion* motion) {
  const int num_bones = static_cast<int>(sk.bones.size());
  const std::vector<BoneRest> fk = RestFrames(sk, l);
  Eigen::Matrix3d root_c;
  {
    double radians[3];
    for (int k = 0; k < 3; ++k) {
      radians[k] = sk.root_orientation[k] * l.asf_angle;
    }
    root_c = ComposeApplied(sk.root_axis, radians);
  }
  const Eigen::Matrix3d root_c_inv = root_c.transpose();
  const Eigen::Vector3d root_rest(sk.root_position[0], sk.root_position[1],
                                  sk.root_position[2]);

  const int num_joints = num_bones + 1;
  motion->num_frames = num_frames;
  motion->positions.resize(static_cast<size_t>(num_frames) * num_joints * 3);
  std::vector<Eigen::Matrix3d> global(num_bones);
  std::vector<Eigen::Vector3d> end(num_bones);
  for (int f = 0; f < num_frames; ++f) {
    const double* v = values.data() + static_cast<size_t>(f) * l.num_values;
    Eigen::Vector3d translation = root_rest;
    double root_radians[3] = {0, 0, 0};
    int rotation_order[3];
    int r = 0;
    for (int i = 0; i < 6; ++i) {
      const int code = sk.root_order[i];
      if (code < 3) {
        translation[code] += v[i];
      } else {
        root_radians[code - 3] = v[i] * amc_angle;
        rotation_order[r++] = code - 3;
      }
    }
    const Eigen::Matrix3d root_global =
        root_c * ComposeApplied(rotation_order, root_radians) * root_c_inv;
    const Eigen::Vector3d root_position = translation * l.scale;
    float* out =
        motion->positions.data() + static_cast<size_t>(f) * num_joints * 3;
    out[0] = ClampToFloat(root_position.x());
    out[1] = ClampToFloat(root_position.y());
    out[2] = ClampToFloat(root_position.z());
    for (int b : l.order) {
      const AsfBone& bone = sk.bones[b];
      Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
      const double* dof_values = v + l.slot[b];
      for (size_t d = 0; d < bone.dofs.size(); ++d) {
        m = AxisRotation(bone.dofs[d], dof_values[d] * amc_angle) * m;
      }
      const Eigen::Matrix3d& parent_global =
          bone.parent < 0 ? root_global : global[bone.parent];
      const Eigen::Vector3d& start =
          bone.parent < 0 ? root_position : end[bone.parent];
      global[b] = parent_global * fk[b].c * m * fk[b].c_inv;
      end[b] = start + global[b] * fk[b].offset;
      float* p = out + 3 * l.output_index[b];
      p[0] = ClampToFloat(end[b].x());
      p[1] = ClampToFloat(end[b].y());
      p[2] = ClampToFloat(end[b].z());
    }
  }
}

}  // namespace

bool AmcOptions::IsValid(std::string* error) const {
  if (!SourceFpsInRange(fps)) {
    char buffer[128];
    std::snprintf(buffer, sizeof(buffer),
                  "AMC frame rate %g Hz is outside [%g, %g] Hz", fps,
                  kMinSourceFps, kMaxSourceFps);
    *error = buffer;
    return false;
  }
  if (max_bones < 1 || max_frames < 0 || read_frames < 0) {
    *error =
        "AmcOptions: max_bones must be >= 1, max_frames and read_frames >= 0";
    return false;
  }
  return true;
}

StatusOr<Motion> ParseAsfAmc(std::string_view asf, std::string_view amc,
                             const std::string& asf_name,
                             const std::string& amc_name,
                             const AmcOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) return Status::InvalidArgument(error);
  if (Status s = CheckNotUtf16(asf, asf_name); !s.ok()) return s;
  if (Status s = CheckNotUtf16(amc, amc_name); !s.ok()) return s;
  AsfSkeleton sk;
  {
    AsfParser parser(asf, asf_name, options);
    Status s = parser.Parse(&sk);
    if (!s.ok()) return s;
  }
  if (sk.children.empty()) sk.children.resize(sk.bones.size() + 1);
  std::vector<int> order;
  if (Status s = OrderBones(sk, asf_name, &order); !s.ok()) return s;
  const AmcLayout layout = LayOutBones(sk, std::move(order));

  Motion motion;
  motion.fps = options.fps;
  BuildSkeleton(sk, layout, &motion.skeleton);
  AmcFrameReader frames(amc, amc_name, asf_name, sk, layout, options);
  if (Status s = frames.Read(); !s.ok()) return s;
  AmcForwardKinematics(sk, layout, frames.values(), frames.num_frames(),
                       frames.angle(), &motion);
  if (Status s = CheckMotionPositions(motion); !s.ok()) {
    return s.WithPrefix(EscapeText(amc_name, kMaxErrorBytes / 4));
  }
  return motion;
}

StatusOr<std::string> FindAsfForAmc(const std::string& amc_path) {
  namespace fs = std::filesystem;
  const fs::path amc(amc_path);
  const fs::path dir =
      amc.has_parent_path() ? amc.parent_path() : fs::path(".");
  const std::string stem = amc.filename().string();
  std::string tried;
  // HDM_<actor>_<class>_<take>_120.amc -> HDM_<actor>.asf
  if (stem.rfind("HDM_", 0) == 0) {
    const size_t underscore = stem.find('_', 4);
    if (underscore != std::string::npos) {
      const fs::path candidate = dir / (stem.substr(0, underscore) + ".asf");
      std::error_code ec;
      if (fs::is_regular_file(candidate, ec)) return candidate.string();
      tried = candidate.filename().string() + " (absent), ";
    }
  }
  std::vector<std::string> found;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end;
       it.increment(ec)) {
    if (Lower(it->path().extension().string()) == ".asf") {
      found.push_back(it->path().string());
    }
  }
  if (found.size() == 1) return found[0];
  return Status::NotFound(amc_path + ": no ASF skeleton found: tried " + tried +
                          "then the only .asf in " + dir.string() + " (found " +
                          std::to_string(found.size()) +
                          "); pass the ASF path explicitly");
}

StatusOr<Motion> ReadAmcFile(const std::string& amc_path,
                             const std::string& asf_path,
                             const AmcOptions& options) {
  std::string asf_file = asf_path;
  if (asf_file.empty()) {
    StatusOr<std::string> found = FindAsfForAmc(amc_path);
    if (!found.ok()) return found.status();
    asf_file = *found;
  }
  std::string asf_text;
  Status s = ReadTextFile(asf_file, &asf_text);
  if (!s.ok()) return s;
  std::string amc_text;
  s = ReadTextFile(amc_path, &amc_text);
  if (!s.ok()) return s;
  return ParseAsfAmc(asf_text, amc_text, asf_file, amc_path, options);
}

}  // namespace kinematch
