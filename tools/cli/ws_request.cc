// tools/cli/ws_request.cc
#include "tools/cli/ws_request.h"

#include <algorithm>
#include <limits>

#include "tools/cli/json.h"

namespace kinematch::tools {

namespace {

std::string Cut(std::string_view s, size_t n) {
  return std::string(s.substr(0, n)) + (s.size() > n ? "..." : "");
}

// Arrays and objects nested deeper than kMaxWsJsonDepth, found before
// parsing (a deep document would cost the parser a stack frame per level).
bool TooDeep(std::string_view text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxWsJsonDepth) return true;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return false;
}

// A JSON number as a float; beyond float's range +-infinity (a plain cast
// would be undefined there), which the service drops as non-finite.
float ToFloat(const Json& v) {
  const double d = v.get<double>();
  if (d > std::numeric_limits<float>::max()) {
    return std::numeric_limits<float>::infinity();
  }
  if (d < -std::numeric_limits<float>::max()) {
    return -std::numeric_limits<float>::infinity();
  }
  return static_cast<float>(d);
}

// The fast path for the message a client sends 120 times a second: a frame
// whose fields are all known, each once, of the expected types. Read in one
// pass (nlohmann's SAX parser: no document is built), straight into the
// request. Anything else (another type, an unknown or repeated field, a
// value the checks below would refuse, JSON that does not parse) stops it,
// and ParseWsRequest takes the general path, which gives the answer and the
// reason; so on what it accepts it agrees with ParseWsRequestReference.
class FastFrame {
 public:
  using string_t = Json::string_t;
  using binary_t = Json::binary_t;
  explicit FastFrame(WsRequest* out) : out_(out) {}

  // Whether the whole message was a frame, now in *out.
  bool Done() const {
    return fields_ == (kType | kSession | kSeq | kFps | kPositions) ||
           fields_ == (kType | kSession | kSeq | kFps | kPositions | kTime) ||
           fields_ ==
               (kType | kSession | kSeq | kFps | kPositions | kSkeleton) ||
           fields_ == (kType | kSession | kSeq | kFps | kPositions | kTime |
                       kSkeleton);
  }

  bool null() { return false; }
  bool boolean(bool) { return false; }
  bool number_integer(int64_t v) {  // negative (else number_unsigned)
    if (where_ == kInPositions) {
      out_->positions.push_back(ToFloat(static_cast<double>(v)));
      return true;
    }
    if (where_ == kInParents) return Parent(v);
    return false;  // a negative fps is the general path's to convert
  }
  bool number_unsigned(uint64_t v) {
    switch (where_) {
      case kAtSeq:
        out_->seq = v;
        return Value(kSeq);
      case kAtTime:
        out_->capture_time_us = v;
        return Value(kTime);
      case kAtFps:
        out_->fps = ToFloat(static_cast<double>(v));
        return Value(kFps);
      case kInPositions:
        out_->positions.push_back(ToFloat(static_cast<double>(v)));
        return true;
      case kInParents:
        return Parent(static_cast<int64_t>(std::min<uint64_t>(v, 1 << 20)));
      default:
        return false;
    }
  }
  bool number_float(double v, const string_t&) {
    if (where_ == kInPositions) {
      out_->positions.push_back(ToFloat(v));
      return true;
    }
    if (where_ == kAtFps) {
      out_->fps = ToFloat(v);
      return Value(kFps);
    }
    return false;
  }
  bool string(string_t& v) {
    if (where_ == kAtType) {
      if (v != "frame") return false;
      return Value(kType);
    }
    if (where_ == kAtSession) {
      out_->session = std::move(v);
      return Value(kSession);
    }
    if (where_ == kInJoints) {
      out_->skeleton.names.push_back(std::move(v));
      return true;
    }
    return false;
  }
  bool binary(binary_t&) { return false; }
  bool start_object(size_t) {
    if (where_ == kStart) {
      where_ = kInFrame;
      return true;
    }
    if (where_ == kAtSkeleton) {
      where_ = kInSkeleton;
      return true;
    }
    return false;
  }
  bool end_object() {
    if (where_ == kInSkeleton) {
      if (skeleton_fields_ != (kJoints | kParents)) return false;
      out_->has_skeleton = true;
      return Value(kSkeleton);
    }
    if (where_ == kInFrame) {
      where_ = kEnd;
      return true;
    }
    return false;
  }
  bool start_array(size_t) {
    switch (where_) {
      case kAtPositions:
        where_ = kInPositions;
        return true;
      case kAtJoints:
        where_ = kInJoints;
        return true;
      case kAtParents:
        where_ = kInParents;
        return true;
      default:
        return false;
    }
  }
  bool end_array() {
    switch (where_) {
      case kInPositions:
        return Value(kPositions);
      case kInJoints:
        return SkeletonValue(kJoints);
      case kInParents:
        return SkeletonValue(kParents);
      default:
        return false;
    }
  }
  bool key(string_t& k) {
    if (where_ == kInSkeleton) {
      if (k == "joints" && !(skeleton_fields_ & kJoints)) {
        where_ = kAtJoints;
        return true;
      }
      if (k == "parents" && !(skeleton_fields_ & kParents)) {
        where_ = kAtParents;
        return true;
      }
      return false;
    }
    if (where_ != kInFrame) return false;
    struct Known {
      const char* name;
      int field;
      Where at;
    };
    static constexpr Known kKnown[] = {{"type", kType, kAtType},
                                       {"session", kSession, kAtSession},
                                       {"seq", kSeq, kAtSeq},
                                       {"fps", kFps, kAtFps},
                                       {"positions", kPositions, kAtPositions},
                                       {"skeleton", kSkeleton, kAtSkeleton},
                                       {"capture_time_us", kTime, kAtTime}};
    for (const Known& f : kKnown) {
      if (k == f.name) {
        if (fields_ & f.field) return false;  // repeated: the general path
        where_ = f.at;
        return true;
      }
    }
    return false;
  }
  bool parse_error(size_t, const std::string&, const std::exception&) {
    return false;
  }

 private:
  enum Field {
    kType = 1,
    kSession = 2,
    kSeq = 4,
    kFps = 8,
    kPositions = 16,
    kSkeleton = 32,
    kTime = 64,
    kJoints = 1,  // skeleton_fields_
    kParents = 2,
  };
  enum Where {
    kStart,
    kInFrame,
    kAtType,
    kAtSession,
    kAtSeq,
    kAtFps,
    kAtTime,
    kAtPositions,
    kInPositions,
    kAtSkeleton,
    kInSkeleton,
    kAtJoints,
    kInJoints,
    kAtParents,
    kInParents,
    kEnd
  };
  // A top-level field's value ended.
  bool Value(int field) {
    fields_ |= field;
    where_ = kInFrame;
    return true;
  }
  bool SkeletonValue(int field) {
    skeleton_fields_ |= field;
    where_ = kInSkeleton;
    return true;
  }
  bool Parent(int64_t v) {
    if (v < -1 || v > 32767) return false;
    out_->skeleton.parents.push_back(static_cast<int>(v));
    return true;
  }

  WsRequest* out_;
  Where where_ = kStart;
  int fields_ = 0;
  int skeleton_fields_ = 0;
};

}  // namespace

FrameData WsRequest::frame() const {
  FrameData f;
  f.session = session;
  f.seq = seq;
  f.capture_time_us = capture_time_us;
  f.fps = fps;
  f.positions = positions.data();
  f.num_positions = positions.size();
  f.skeleton = has_skeleton ? &skeleton : nullptr;
  return f;
}

std::string ParseWsRequest(std::string_view text, WsRequest* out) {
  out->kind = WsRequest::Kind::kFrame;
  out->has_skeleton = false;
  out->positions.clear();
  out->capture_time_us = 0;
  out->skeleton.names.clear();
  out->skeleton.parents.clear();
  FastFrame fast(out);
  if (Json::sax_parse(text.begin(), text.end(), &fast,
                      nlohmann::detail::input_format_t::json,
                      /*strict=*/true) &&
      fast.Done()) {
    return "";
  }
  return ParseWsRequestReference(text, out);
}

std::string ParseWsRequestReference(std::string_view text, WsRequest* out) {
  if (TooDeep(text)) {
    return "JSON nested deeper than " + std::to_string(kMaxWsJsonDepth);
  }
  const Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return "malformed JSON";
  if (!j.is_object()) return "a message must be a JSON object";
  auto field = j.find("type");
  if (field == j.end() || !field->is_string()) {
    return "\"type\" must be \"frame\", \"subscribe\" or \"unsubscribe\"";
  }
  const std::string& type = field->get_ref<const std::string&>();
  auto session = j.find("session");
  if (session == j.end() || !session->is_string()) {
    return "\"session\" must be a string";
  }
  out->session = session->get<std::string>();
  out->has_skeleton = false;
  out->positions.clear();
  if (type == "subscribe" || type == "unsubscribe") {
    if (out->session.size() > kMaxSessionName) {
      return "\"session\" is over " + std::to_string(kMaxSessionName) +
             " bytes";
    }
    out->kind = type == "subscribe" ? WsRequest::Kind::kSubscribe
                                    : WsRequest::Kind::kUnsubscribe;
    return "";
  }
  if (type != "frame") {
    return "unknown \"type\" '" + Cut(type, 32) +
           "' (frame, subscribe, unsubscribe)";
  }
  out->kind = WsRequest::Kind::kFrame;
  auto seq = j.find("seq");
  if (seq == j.end() || !seq->is_number_unsigned()) {
    return "\"seq\" must be an unsigned integer";
  }
  out->seq = seq->get<uint64_t>();
  auto fps = j.find("fps");
  if (fps == j.end() || !fps->is_number()) return "\"fps\" must be a number";
  out->fps = ToFloat(*fps);
  out->capture_time_us = 0;
  if (auto t = j.find("capture_time_us"); t != j.end()) {
    if (!t->is_number_unsigned()) {
      return "\"capture_time_us\" must be an unsigned integer";
    }
    out->capture_time_us = t->get<uint64_t>();
  }
  auto pos = j.find("positions");
  if (pos == j.end() || !pos->is_array()) {
    return "\"positions\" must be an array of numbers (x, y, z per joint)";
  }
  out->positions.reserve(pos->size());
  for (const Json& v : *pos) {
    if (!v.is_number()) return "\"positions\" must hold numbers only";
    out->positions.push_back(ToFloat(v));
  }
  if (auto sk = j.find("skeleton"); sk != j.end() && !sk->is_null()) {
    if (!sk->is_object()) return "\"skeleton\" must be an object";
    auto joints = sk->find("joints");
    auto parents = sk->find("parents");
    if (joints == sk->end() || !joints->is_array() || parents == sk->end() ||
        !parents->is_array()) {
      return "\"skeleton\" needs \"joints\" (names) and \"parents\" "
             "(integers) arrays";
    }
    Skeleton& s = out->skeleton;
    s.names.clear();
    s.parents.clear();
    for (const Json& n : *joints) {
      if (!n.is_string()) return "\"skeleton.joints\" must be strings";
      s.names.push_back(n.get<std::string>());
    }
    for (const Json& p : *parents) {
      if (!p.is_number_integer()) {
        return "\"skeleton.parents\" must be integers";
      }
      const int64_t v = p.get<int64_t>();
      if (v < -1 || v > 32767) return "\"skeleton.parents\" out of range";
      s.parents.push_back(static_cast<int>(v));
    }
    out->has_skeleton = true;
  }
  return "";
}

}  // namespace kinematch::tools
