#include "adapters/joint_map.h"

#include <algorithm>

namespace kinematch {
namespace {

enum Side { kNone, kLeft, kRight };

struct Rule {
  int body;
  Side side;
  std::vector<std::string>
      candidates;  // normalised base names, preferred first
};

// Table 1: Acclaim ASF bone names, matched exactly (case-insensitively).
const std::vector<Rule>& AsfRules() {
  static const std::vector<Rule> rules = {
      {kPelvis, kNone, {"root"}},
      {kLowerBack, kNone, {"lowerback"}},
      {kChest, kNone, {"upperback", "thorax"}},
      {kNeck, kNone, {"lowerneck"}},
      {kHead, kNone, {"upperneck"}},
      {kLShoulder, kNone, {"lclavicle"}},
      {kLElbow, kNone, {"lhumerus"}},
      {kLWrist, kNone, {"lradius"}},
      {kRShoulder, kNone, {"rclavicle"}},
      {kRElbow, kNone, {"rhumerus"}},
      {kRWrist, kNone, {"rradius"}},
      {kLHip, kNone, {"lhipjoint"}},
      {kLKnee, kNone, {"lfemur"}},
      {kLAnkle, kNone, {"ltibia"}},
      {kLToe, kNone, {"lfoot"}},
      {kRHip, kNone, {"rhipjoint"}},
      {kRKnee, kNone, {"rfemur"}},
      {kRAnkle, kNone, {"rtibia"}},
      {kRToe, kNone, {"rfoot"}},
  };
  return rules;
}

// Table 2: BVH rigs by normalised name (see the header).
const std::vector<Rule>& NameRules() {
  static const std::vector<std::string> kShoulder = {"upperarm", "arm",
                                                     "shoulder"};
  static const std::vector<std::string> kElbow = {"forearm", "lowerarm",
                                                  "elbow"};
  static const std::vector<std::string> kWrist = {"hand", "wrist"};
  static const std::vector<std::string> kHip = {"upleg", "upperleg", "thigh",
                                                "hip"};
  static const std::vector<std::string> kKnee = {"leg", "lowerleg", "calf",
                                                 "knee", "shin"};
  static const std::vector<std::string> kAnkle = {"foot", "ankle"};
  static const std::vector<std::string> kToe = {"toebase", "toes", "toe",
                                                "ball"};
  static const std::vector<Rule> rules = {
      {kPelvis, kNone, {"hips", "hip", "pelvis"}},
      {kLowerBack,
       kNone,
       {"spine", "waist", "lowerback", "abdomen", "spine1", "spine01",
        "chest"}},
      {kChest,
       kNone,
       {"chest2", "spine2", "spine02", "upperchest", "chest", "spine1"}},
      {kNeck, kNone, {"neck", "necktwist01", "neck1", "lowerneck"}},
      {kHead, kNone, {"head"}},
      {kLShoulder, kLeft, kShoulder},
      {kLElbow, kLeft, kElbow},
      {kLWrist, kLeft, kWrist},
      {kRShoulder, kRight, kShoulder},
      {kRElbow, kRight, kElbow},
      {kRWrist, kRight, kWrist},
      {kLHip, kLeft, kHip},
      {kLKnee, kLeft, kKnee},
      {kLAnkle, kLeft, kAnkle},
      {kLToe, kLeft, kToe},
      {kRHip, kRight, kHip},
      {kRKnee, kRight, kKnee},
      {kRAnkle, kRight, kAnkle},
      {kRToe, kRight, kToe},
  };
  return rules;
}

// The normalised names a (side, base) candidate may appear as.
void SpellingsOf(Side side, const std::string& base,
                 std::vector<std::string>* out) {
  out->clear();
  if (side == kNone) {
    out->push_back(base);
    return;
  }
  const std::string word = side == kLeft ? "left" : "right";
  const std::string letter = side == kLeft ? "l" : "r";
  out->push_back(word + base);
  out->push_back(letter + base);
  out->push_back(base + word);
  out->push_back(base + letter);
}

// Applies `rules`; fills mapping (-1 where nothing matched) and returns the
// number of body joints found. A skeleton joint is used at most once.
int ApplyRules(const std::vector<Rule>& rules,
               const std::vector<std::string>& normalised,
               std::vector<int>* mapping) {
  mapping->assign(kBodyJointCount, -1);
  std::vector<char> used(normalised.size(), 0);
  std::vector<std::string> spellings;
  int found = 0;
  for (const Rule& rule : rules) {
    for (const std::string& base : rule.candidates) {
      SpellingsOf(rule.side, base, &spellings);
      int match = -1;
      for (const std::string& spelling : spellings) {
        for (size_t j = 0; j < normalised.size() && match < 0; ++j) {
          if (!used[j] && normalised[j] == spelling)
            match = static_cast<int>(j);
        }
        if (match >= 0) break;
      }
      if (match >= 0) {
        (*mapping)[rule.body] = match;
        used[match] = 1;
        ++found;
        break;
      }
    }
  }
  return found;
}

std::string MissingList(const std::vector<int>& mapping) {
  std::string out;
  for (int b = 0; b < kBodyJointCount; ++b) {
    if (mapping[b] >= 0) continue;
    if (!out.empty()) out += ", ";
    out += BodyJointName(b);
  }
  return out;
}

}  // namespace

std::string NormaliseJointName(const std::string& name) {
  std::string s = name;
  const size_t colon = s.rfind(':');
  if (colon != std::string::npos) s = s.substr(colon + 1);
  std::string lower;
  lower.reserve(s.size());
  for (char c : s) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    lower += c;
  }
  if (lower.rfind("cc_base_", 0) == 0) lower = lower.substr(8);
  std::string out;
  out.reserve(lower.size());
  for (char c : lower) {
    if (c == '_' || c == ' ' || c == '-' || c == '.') continue;
    out += c;
  }
  return out;
}

StatusOr<std::vector<int>> MapToBody(const Skeleton& skeleton) {
  std::vector<std::string> normalised;
  normalised.reserve(skeleton.names.size());
  for (const std::string& name : skeleton.names) {
    normalised.push_back(NormaliseJointName(name));
  }
  std::vector<int> mapping;
  if (ApplyRules(AsfRules(), normalised, &mapping) == kBodyJointCount) {
    return mapping;
  }
  // Asf-looking rigs report what the ASF table missed.
  const bool looks_asf = std::find(normalised.begin(), normalised.end(),
                                   "lfemur") != normalised.end();
  std::vector<int> asf_mapping = mapping;
  if (ApplyRules(NameRules(), normalised, &mapping) == kBodyJointCount) {
    return mapping;
  }
  // A rig without toes: the ankle stands in for the toe.
  const bool only_toes_missing = [&] {
    for (int b = 0; b < kBodyJointCount; ++b) {
      if (mapping[b] < 0 && b != kLToe && b != kRToe) return false;
    }
    return true;
  }();
  if (only_toes_missing) {
    if (mapping[kLToe] < 0) mapping[kLToe] = mapping[kLAnkle];
    if (mapping[kRToe] < 0) mapping[kRToe] = mapping[kRAnkle];
    return mapping;
  }
  const std::vector<int>& report = looks_asf ? asf_mapping : mapping;
  return Status::NotFound(
      "unknown rig (" + std::to_string(skeleton.num_joints()) +
      " joints): no joint found for body joints " + MissingList(report) +
      " (known rigs: ASF/AMC, Bandai-Namco, CMU Reallusion CC_Base, Mixamo, "
      "mocapbank; other rigs match by names such as Hips, Spine, Chest, Neck, "
      "Head, LeftArm, LeftForeArm, LeftHand, LeftUpLeg, LeftLeg, LeftFoot, "
      "LeftToeBase)");
}

}  // namespace kinematch
