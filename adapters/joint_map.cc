#include "adapters/joint_map.h"

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "adapters/mapped_file.h"
#include "core/escape.h"

namespace kinematch {
namespace {

enum Side { kNone, kLeft, kRight };

struct Rule {
  int body;
  Side side;
  std::vector<std::string>
      candidates;  // normalised base names, preferred first
};

// One rig's table (see the header for the sources of the names).
struct Rig {
  std::string name;
  // A normalised joint name the skeleton must have for this table to apply
  // ("" = none): tells rigs with the same names apart.
  std::string signature;
  std::vector<Rule> rules;
  bool exact = false;  // ASF: no side spellings
};

// The twelve limb rules from per-rig base names.
struct LimbNames {
  std::vector<std::string> shoulder, elbow, wrist, hip, knee, ankle, toe;
};
std::vector<Rule> RigRules(std::vector<std::string> pelvis,
                           std::vector<std::string> lower_back,
                           std::vector<std::string> chest,
                           std::vector<std::string> neck,
                           std::vector<std::string> head, const LimbNames& l) {
  return {
      {kPelvis, kNone, std::move(pelvis)},
      {kLowerBack, kNone, std::move(lower_back)},
      {kChest, kNone, std::move(chest)},
      {kNeck, kNone, std::move(neck)},
      {kHead, kNone, std::move(head)},
      {kLShoulder, kLeft, l.shoulder},
      {kLElbow, kLeft, l.elbow},
      {kLWrist, kLeft, l.wrist},
      {kRShoulder, kRight, l.shoulder},
      {kRElbow, kRight, l.elbow},
      {kRWrist, kRight, l.wrist},
      {kLHip, kLeft, l.hip},
      {kLKnee, kLeft, l.knee},
      {kLAnkle, kLeft, l.ankle},
      {kLToe, kLeft, l.toe},
      {kRHip, kRight, l.hip},
      {kRKnee, kRight, l.knee},
      {kRAnkle, kRight, l.ankle},
      {kRToe, kRight, l.toe},
  };
}

// The known rigs, in the order they are tried.
// A data table (long_functions.py).
const std::vector<Rig>& Rigs() {
  static const std::vector<Rig> rigs = [] {
    std::vector<Rig> r;
    // 1. Acclaim ASF bone names, matched exactly (case-insensitively).
    r.push_back({"Acclaim ASF/AMC",
                 "",
                 {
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
                 },
                 true});
    const LimbNames unreal = {{"upperarm"}, {"lowerarm"}, {"hand"}, {"thigh"},
                              {"calf"},     {"foot"},     {"ball"}};
    r.push_back({"Unreal Mannequin (UE5)", "spine05",
                 RigRules({"pelvis"}, {"spine01"}, {"spine05"}, {"neck01"},
                          {"head"}, unreal)});
    r.push_back({"Unreal Mannequin (UE4)", "",
                 RigRules({"pelvis"}, {"spine01"}, {"spine03"}, {"neck01"},
                          {"head"}, unreal)});
    const LimbNames optitrack = {{"uarm"}, {"farm"}, {"hand"}, {"thigh"},
                                 {"shin"}, {"foot"}, {"toe"}};
    r.push_back(
        {"OptiTrack Motive", "",
         RigRules({"hip"}, {"ab"}, {"chest"}, {"neck"}, {"head"}, optitrack)});
    const LimbNames xsens = {{"upperarm"}, {"forearm"}, {"hand"}, {"upperleg"},
                             {"lowerleg"}, {"foot"},    {"toe"}};
    r.push_back(
        {"Xsens MVN", "",
         RigRules({"pelvis"}, {"l5"}, {"t8"}, {"neck"}, {"head"}, xsens)});
    const LimbNames rokoko = {{"arm"},           {"forearm"}, {"hand"},
                              {"thigh"},         {"shin"},    {"foot"},
                              {"toe", "toebase"}};
    r.push_back({"Rokoko", "",
                 RigRules({"hips"}, {"spine1"}, {"spine4", "spine3", "spine2"},
                          {"neck"}, {"head"}, rokoko)});
    const LimbNames mixamo = {{"arm"},           {"forearm"}, {"hand"},
                              {"upleg"},         {"leg"},     {"foot"},
                              {"toebase", "toe"}};
    r.push_back({"Mixamo / HumanIK / Vicon", "",
                 RigRules({"hips"}, {"spine"},
                          {"spine9", "spine8", "spine7", "spine6", "spine5",
                           "spine4", "spine3", "spine2", "spine1"},
                          {"neck"}, {"head"}, mixamo)});
    const LimbNames unity = {{"upperarm"}, {"lowerarm"}, {"hand"}, {"upperleg"},
                             {"lowerleg"}, {"foot"},     {"toes"}};
    r.push_back({"Bandai-Namco", "jointroot",
                 RigRules({"hips"}, {"spine"}, {"upperchest", "chest"},
                          {"neck"}, {"head"}, unity)});
    r.push_back({"Unity Humanoid", "",
                 RigRules({"hips"}, {"spine"}, {"upperchest", "chest"},
                          {"neck"}, {"head"}, unity)});
    // 10. Generic names.
    r.push_back(
        {"generic BVH names", "",
         RigRules(
             {"hips", "hip", "pelvis"},
             {"spine", "waist", "lowerback", "abdomen", "spine1", "spine01",
              "chest"},
             {"chest2", "spine2", "spine02", "upperchest", "chest", "spine1"},
             {"neck", "necktwist01", "neck1", "lowerneck", "neck01"}, {"head"},
             {{"upperarm", "arm", "shoulder"},
              {"forearm", "lowerarm", "elbow"},
              {"hand", "wrist"},
              {"upleg", "upperleg", "thigh", "hip"},
              {"leg", "lowerleg", "calf", "knee", "shin"},
              {"foot", "ankle"},
              {"toebase", "toes", "toe", "ball"}})});
    return r;
  }();
  return rigs;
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

// Applies `rules` to the body joints `mapping` still lacks (-1), using each
// skeleton joint at most once (`used` marks those taken). Returns the number
// of body joints mapped afterwards.
int ApplyRules(const std::vector<Rule>& rules,
               const std::vector<std::string>& normalised,
               std::vector<int>* mapping, std::vector<char>* used) {
  std::vector<std::string> spellings;
  for (const Rule& rule : rules) {
    if ((*mapping)[rule.body] >= 0) continue;
    for (const std::string& base : rule.candidates) {
      SpellingsOf(rule.side, base, &spellings);
      int match = -1;
      for (const std::string& spelling : spellings) {
        for (size_t j = 0; j < normalised.size() && match < 0; ++j) {
          if (!(*used)[j] && normalised[j] == spelling)
            match = static_cast<int>(j);
        }
        if (match >= 0) break;
      }
      if (match >= 0) {
        (*mapping)[rule.body] = match;
        (*used)[match] = 1;
        break;
      }
    }
  }
  return static_cast<int>(std::count_if(mapping->begin(), mapping->end(),
                                        [](int m) { return m >= 0; }));
}

std::string Lower(std::string s) {
  for (char& c : s) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return s;
}

// The skeleton's names, normalised, after dropping a prefix all share.
std::vector<std::string> NormalisedNames(const Skeleton& skeleton) {
  const std::vector<std::string>& names = skeleton.names;
  size_t strip = 0;
  if (names.size() >= 3) {
    size_t common = names[0].size();
    for (const std::string& n : names) {
      size_t k = 0;
      while (k < common && k < n.size() && n[k] == names[0][k]) ++k;
      common = k;
    }
    const size_t cut = common == 0 ? std::string::npos
                                   : names[0].find_last_of("_: ", common - 1);
    if (cut != std::string::npos) {
      strip = cut + 1;
      for (const std::string& n : names) {
        if (n.size() <= strip) strip = 0;
      }
    }
  }
  std::vector<std::string> out;
  out.reserve(names.size());
  for (const std::string& n : names) {
    out.push_back(NormaliseJointName(n.substr(strip)));
  }
  return out;
}

// Seeds mapping/used from a user's map.
void ApplyUserMap(const JointMap& user, const Skeleton& skeleton,
                  const std::vector<std::string>& normalised,
                  std::vector<int>* mapping, std::vector<char>* used) {
  for (const auto& [rig_name, body] : user.entries) {
    if ((*mapping)[body] >= 0) continue;
    const std::string want = NormaliseJointName(rig_name);
    int match = -1;
    for (size_t j = 0; j < skeleton.names.size() && match < 0; ++j) {
      if (!(*used)[j] && skeleton.names[j] == rig_name) match = j;
    }
    for (size_t j = 0; j < normalised.size() && match < 0; ++j) {
      if (!(*used)[j] && (normalised[j] == want ||
                          NormaliseJointName(skeleton.names[j]) == want)) {
        match = j;
      }
    }
    if (match >= 0) {
      (*mapping)[body] = match;
      (*used)[match] = 1;
    }
  }
}

bool HasName(const std::vector<std::string>& normalised,
             const std::string& name) {
  return std::find(normalised.begin(), normalised.end(), name) !=
         normalised.end();
}

// Tries every table; on success fills *out. Otherwise *best is the partial
// mapping to report.
bool TryTables(const Skeleton& skeleton, const JointMap* user, BodyMap* out,
               std::vector<int>* best) {
  const std::vector<std::string> normalised = NormalisedNames(skeleton);
  std::vector<int> seed(kBodyJointCount, -1);
  std::vector<char> seed_used(normalised.size(), 0);
  if (user != nullptr) {
    ApplyUserMap(*user, skeleton, normalised, &seed, &seed_used);
  }
  const int seeded = static_cast<int>(
      std::count_if(seed.begin(), seed.end(), [](int m) { return m >= 0; }));
  const std::string user_rig =
      user != nullptr ? "joint map " + user->name : std::string();
  if (seeded == kBodyJointCount) {
    out->joints = seed;
    out->rig = user_rig;
    return true;
  }
  const bool looks_asf = HasName(normalised, "lfemur");
  int best_found = -1;
  for (const Rig& rig : Rigs()) {
    if (!rig.signature.empty() && !HasName(normalised, rig.signature)) {
      continue;
    }
    std::vector<int> mapping = seed;
    std::vector<char> used = seed_used;
    const int found = ApplyRules(rig.rules, normalised, &mapping, &used);
    const std::string name =
        user_rig.empty() ? rig.name : user_rig + " + " + rig.name;
    if (found == kBodyJointCount) {
      out->joints = mapping;
      out->rig = name;
      return true;
    }
    // A rig without toes: the ankle stands in for the toe (generic names).
    if (&rig == &Rigs().back()) {
      bool only_toes = true;
      for (int b = 0; b < kBodyJointCount; ++b) {
        if (mapping[b] < 0 && b != kLToe && b != kRToe) only_toes = false;
      }
      if (only_toes) {
        if (mapping[kLToe] < 0) mapping[kLToe] = mapping[kLAnkle];
        if (mapping[kRToe] < 0) mapping[kRToe] = mapping[kRAnkle];
        out->joints = mapping;
        out->rig = name;
        out->toes_from_ankles = true;
        return true;
      }
    }
    // Asf-looking rigs report what the ASF table missed, others what the
    // table that came closest missed (the generic one on ties).
    if (looks_asf ? rig.exact : found >= best_found) {
      best_found = found;
      *best = mapping;
    }
  }
  return false;
}

size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min(
          {row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string JoinNames(const std::vector<std::string>& v) {
  std::string out;
  for (const std::string& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// The second field of a CSV header line ("rig_joint,body_joint").
bool IsHeaderWord(const std::string& field) {
  const std::string f = Lower(field);
  return f == "body_joint" || f == "body" || f == "canonical" ||
         f == "canonical_joint" || f == "joint";
}

}  // namespace

std::string NormaliseJointName(const std::string& name) {
  std::string s = name;
  const size_t colon = s.rfind(':');
  if (colon != std::string::npos) s = s.substr(colon + 1);
  std::string lower = Lower(s);
  if (lower.rfind("cc_base_", 0) == 0) lower = lower.substr(8);
  std::string out;
  out.reserve(lower.size());
  for (char c : lower) {
    if (c == '_' || c == ' ' || c == '-' || c == '.') continue;
    out += c;
  }
  return out;
}

int BodyJointByName(const std::string& name) {
  const std::string lower = Lower(name);
  for (int b = 0; b < kBodyJointCount; ++b) {
    if (lower == BodyJointName(b)) return b;
  }
  return -1;
}

namespace {

// Adds a joint map's entries one by one, refusing an empty rig joint, a
// name that is no body joint, and a rig or body joint given twice; errors
// name the map and where in it (`where`: a line number, or " \"key\"").
class JointMapBuilder {
 public:
  JointMapBuilder(JointMap* map, const std::string& name)
      : map_(map), name_(name), body_seen_(kBodyJointCount, 0) {
    for (int b = 0; b < kBodyJointCount; ++b) {
      valid_ += std::string(b ? ", " : "") + BodyJointName(b);
    }
  }

  Status Add(const std::string& rig, const std::string& body,
             const std::string& where) {
    if (rig.empty()) {
      return Status::Corruption(name_ + ":" + where + ": empty rig joint name");
    }
    const int b = BodyJointByName(body);
    if (b < 0) {
      return Status::Corruption(name_ + ":" + where + ": " + QuoteText(body) +
                                " is not a body joint (one of " + valid_ + ")");
    }
    if (body_seen_[b]) {
      return Status::Corruption(name_ + ":" + where + ": body joint " +
                                BodyJointName(b) + " is given twice");
    }
    for (const auto& e : map_->entries) {
      if (e.first == rig) {
        return Status::Corruption(name_ + ":" + where + ": rig joint " +
                                  QuoteText(rig) + " is given twice");
      }
    }
    body_seen_[b] = 1;
    map_->entries.emplace_back(rig, b);
    return Status::Ok();
  }

 private:
  JointMap* map_;
  std::string name_;
  std::string valid_;  // the body joint names, for the error
  std::vector<char> body_seen_;
};

// The JSON form: one object of "rig joint": "body joint" pairs.
Status ParseJsonJointMap(const std::string& text, const std::string& name,
                         JointMapBuilder* add) {
  // nlohmann's object keeps the last of duplicate keys: the parser
  // callback sees every key of the top-level object, so a rig joint given
  // twice is refused as in CSV.
  std::set<std::string> keys;
  std::string duplicate;
  const nlohmann::json::parser_callback_t on_key =
      [&](int depth, nlohmann::json::parse_event_t event,
          nlohmann::json& parsed) {
        if (event == nlohmann::json::parse_event_t::key && depth == 1 &&
            duplicate.empty() &&
            !keys.insert(parsed.get<std::string>()).second) {
          duplicate = parsed.get<std::string>();
        }
        return true;
      };
  nlohmann::json j = nlohmann::json::parse(text, on_key, false);
  if (j.is_discarded() || !j.is_object()) {
    return Status::Corruption(name +
                              ": not a JSON object of "
                              "\"rig joint\": \"body joint\" pairs");
  }
  if (!duplicate.empty()) {
    return Status::Corruption(name + ": rig joint " + QuoteText(duplicate) +
                              " is given twice");
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!it.value().is_string()) {
      return Status::Corruption(name + ": " + QuoteText(it.key()) +
                                ": the value must be a body joint name");
    }
    Status s = add->Add(it.key(), it.value().get<std::string>(),
                        " " + QuoteText(it.key()));
    if (!s.ok()) return s;
  }
  return Status::Ok();
}

// The CSV form: `rig_joint,body_joint` lines, '#' comments and blank lines
// skipped, an optional header line.
Status ParseCsvJointMap(const std::string& text, const std::string& name,
                        JointMapBuilder* add) {
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  bool seen_line = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos || line[start] == '#') continue;
    std::vector<std::string> fields;
    std::stringstream ss(line);
    for (std::string f; std::getline(ss, f, ',');) {
      const size_t a = f.find_first_not_of(" \t\"");
      const size_t z = f.find_last_not_of(" \t\"");
      fields.push_back(a == std::string::npos ? "" : f.substr(a, z - a + 1));
    }
    if (!line.empty() && line.back() == ',') fields.push_back("");
    const std::string where = std::to_string(lineno);
    if (fields.size() != 2) {
      return Status::Corruption(name + ":" + where +
                                ": expected `rig_joint,body_joint`, got " +
                                std::to_string(fields.size()) + " fields");
    }
    const bool first_line = !seen_line;
    seen_line = true;
    if (first_line && IsHeaderWord(fields[1])) continue;  // a header
    Status s = add->Add(fields[0], fields[1], where);
    if (!s.ok()) return s;
  }
  return Status::Ok();
}

}  // namespace

StatusOr<JointMap> ParseJointMap(const std::string& text,
                                 const std::string& name) {
  JointMap map;
  map.name = name;
  JointMapBuilder add(&map, name);
  const size_t first = text.find_first_not_of(" \t\r\n");
  const bool json = first != std::string::npos && text[first] == '{';
  if (Status s = json ? ParseJsonJointMap(text, name, &add)
                      : ParseCsvJointMap(text, name, &add);
      !s.ok()) {
    return s;
  }
  if (map.entries.empty()) {
    return Status::Corruption(name + ": the joint map has no entries");
  }
  return map;
}

StatusOr<JointMap> ReadJointMapFile(const std::string& path) {
  // Opened non-blocking and type-checked (a FIFO would block, /dev/zero
  // never end), its size checked before a byte is read.
  std::string text;
  if (Status st = ReadRegularFile(path, kMaxJointMapBytes, &text); !st.ok()) {
    if (st.code() == Status::Code::kNotFound) {
      return Status::NotFound(path + ": cannot open the joint map");
    }
    return st;
  }
  return ParseJointMap(text, path);
}

StatusOr<BodyMap> FindBodyMap(const Skeleton& skeleton, const JointMap* user) {
  BodyMap out;
  std::vector<int> best(kBodyJointCount, -1);
  if (TryTables(skeleton, user, &out, &best)) return out;
  std::string missing;
  const std::vector<UnmappedJoint> unmapped = ClosestJointNames(skeleton, user);
  for (const UnmappedJoint& u : unmapped) {
    missing += std::string(missing.empty() ? "" : "; ") +
               BodyJointName(u.body) + " (closest: " + JoinNames(u.closest) +
               ")";
  }
  std::string known;
  for (const Rig& rig : Rigs()) known += (known.empty() ? "" : ", ") + rig.name;
  return Status::NotFound(
      "unknown rig (" + std::to_string(skeleton.num_joints()) +
      " joints): no joint found for body joints " + missing +
      (user != nullptr ? " after the joint map " + user->name : "") +
      ". Known rigs: " + known +
      "; give a --joint-map FILE (lines `rig_joint,body_joint`) for others");
}

StatusOr<std::vector<int>> MapToBody(const Skeleton& skeleton,
                                     const JointMap* user) {
  StatusOr<BodyMap> map = FindBodyMap(skeleton, user);
  if (!map.ok()) return map.status();
  return std::move(map->joints);
}

std::vector<UnmappedJoint> ClosestJointNames(const Skeleton& skeleton,
                                             const JointMap* user, int count) {
  BodyMap found;
  std::vector<int> best(kBodyJointCount, -1);
  if (TryTables(skeleton, user, &found, &best)) return {};
  const std::vector<std::string> normalised = NormalisedNames(skeleton);
  std::vector<char> used(normalised.size(), 0);
  for (int m : best) {
    if (m >= 0) used[m] = 1;
  }
  std::vector<UnmappedJoint> out;
  std::vector<std::string> spellings;
  for (int b = 0; b < kBodyJointCount; ++b) {
    if (best[b] >= 0) continue;
    // Every known spelling of body joint b, from every table.
    std::vector<std::string> known;
    for (const Rig& rig : Rigs()) {
      for (const Rule& rule : rig.rules) {
        if (rule.body != b) continue;
        for (const std::string& base : rule.candidates) {
          SpellingsOf(rule.side, base, &spellings);
          known.insert(known.end(), spellings.begin(), spellings.end());
        }
      }
    }
    std::vector<std::pair<double, int>> scored;
    for (size_t j = 0; j < normalised.size(); ++j) {
      if (used[j]) continue;
      double d = 1e9;
      for (const std::string& k : known) {
        const double len = std::max(k.size(), normalised[j].size());
        d = std::min(d, EditDistance(normalised[j], k) / std::max(1.0, len));
      }
      scored.emplace_back(d, static_cast<int>(j));
    }
    std::stable_sort(
        scored.begin(), scored.end(),
        [](const auto& x, const auto& y) { return x.first < y.first; });
    UnmappedJoint u{b, {}};
    for (int k = 0; k < count && k < static_cast<int>(scored.size()); ++k) {
      u.closest.push_back(skeleton.names[scored[k].second]);
    }
    out.push_back(std::move(u));
  }
  return out;
}

}  // namespace kinematch
