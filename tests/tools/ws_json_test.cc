// tests/tools/ws_json_test.cc: the WebSocket's JSON without a document.
//
// The oracle of each fast path is the general one it replaces, kept as the
// reference: ParseWsRequest (one SAX pass for plain frames) must give what
// ParseWsRequestReference (an nlohmann document) gives, the same reason or
// the same request, on hand-made messages and on 20 000 random mutations of
// real-sized frames; AppendMatchSetJson must write exactly
// JsonDump(MatchSetJson(set)), strings that need escaping and numbers that
// are not finite included.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "tools/cli/json.h"
#include "tools/cli/wire_json.h"
#include "tools/cli/ws_request.h"

namespace kinematch::tools {
namespace {

bool SameFloat(float a, float b) {
  return std::memcmp(&a, &b, sizeof(float)) == 0;
}

// Both parsers on `text`, each with its own reused request (as the gateway
// reuses one), must agree.
class Agree {
 public:
  void Check(const std::string& text) {
    SCOPED_TRACE(text.substr(0, 300));
    const std::string why = ParseWsRequest(text, &fast_);
    const std::string ref_why = ParseWsRequestReference(text, &ref_);
    ASSERT_EQ(why, ref_why);
    if (!why.empty()) {
      ++refused_;
      return;
    }
    ++accepted_;
    ASSERT_EQ(fast_.kind, ref_.kind);
    EXPECT_EQ(fast_.session, ref_.session);
    if (ref_.kind != WsRequest::Kind::kFrame) return;
    EXPECT_EQ(fast_.seq, ref_.seq);
    EXPECT_EQ(fast_.capture_time_us, ref_.capture_time_us);
    EXPECT_TRUE(SameFloat(fast_.fps, ref_.fps)) << fast_.fps << " " << ref_.fps;
    ASSERT_EQ(fast_.positions.size(), ref_.positions.size());
    for (size_t i = 0; i < ref_.positions.size(); ++i) {
      ASSERT_TRUE(SameFloat(fast_.positions[i], ref_.positions[i])) << i;
    }
    ASSERT_EQ(fast_.has_skeleton, ref_.has_skeleton);
    if (ref_.has_skeleton) {
      EXPECT_EQ(fast_.skeleton.names, ref_.skeleton.names);
      EXPECT_EQ(fast_.skeleton.parents, ref_.skeleton.parents);
    }
  }
  int accepted() const { return accepted_; }
  int refused() const { return refused_; }

 private:
  WsRequest fast_, ref_;
  int accepted_ = 0, refused_ = 0;
};

// A 31-joint frame as clients send it (JSON.stringify / json.dumps).
std::string Frame(uint64_t seq, bool skeleton, bool time) {
  std::string s =
      "{\"type\":\"frame\",\"session\":\"ws3\",\"seq\":" + std::to_string(seq) +
      ",\"fps\":120.0,\"positions\":[";
  for (int i = 0; i < 93; ++i) {
    char b[40];
    std::snprintf(b, sizeof(b), "%s%.17g", i ? "," : "",
                  0.0123456789 * (i * 37 % 91) - 0.4);
    s += b;
  }
  s += "]";
  if (time) s += ",\"capture_time_us\":1700000000123456";
  if (skeleton) {
    s += ",\"skeleton\":{\"joints\":[";
    for (int i = 0; i < 31; ++i) {
      s += (i ? ",\"j" : "\"j") + std::to_string(i) + "\"";
    }
    s += "],\"parents\":[-1";
    for (int i = 1; i < 31; ++i) s += "," + std::to_string((i - 1) / 2);
    s += "]}";
  }
  return s + "}";
}

TEST(WsRequestFast, AgreesWithTheReferenceOnHandMadeMessages) {
  Agree a;
  const std::vector<std::string> messages = {
      Frame(1, true, false),
      Frame(2, false, false),
      Frame(3, false, true),
      Frame(4, true, true),
      // Other orders, spacing, numbers in every JSON form.
      R"({"positions":[1,-2,3e2,-4.5E-3,0,-0.0],"fps":60,"seq":7,)"
      R"("session":"a","type":"frame"})",
      R"( { "type" : "frame" , "session" : "a" , "seq" : 0 , "fps" : -30 ,)"
      R"( "positions" : [ ] } )",
      R"({"type":"frame","session":"a","seq":1,"fps":1e39,"positions":[1e39,-1e39,1e-50]})",
      R"({"type":"frame","session":"\u00e9\n\"x\"","seq":18446744073709551615,)"
      R"("fps":120,"positions":[1,2,3]})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1,2,3],)"
      R"("skeleton":{"parents":[-1],"joints":["root"]}})",
      // What the fast path leaves to the general one.
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1,2,3],"x":[{"y":1}]})",
      R"({"type":"frame","session":"a","session":"b","seq":1,"fps":120,"positions":[1]})",
      R"({"type":"frame","session":"a","seq":1,"seq":2,"fps":120,"positions":[1]})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],"skeleton":null})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],)"
      R"("skeleton":{"joints":["r"],"parents":[-1],"extra":1}})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],)"
      R"("skeleton":{"joints":["r"]}})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],)"
      R"("skeleton":{"joints":["r"],"parents":[-2]}})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],)"
      R"("skeleton":{"joints":["r"],"parents":[40000]}})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],)"
      R"("skeleton":{"joints":["r"],"parents":[1.0]}})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],)"
      R"("skeleton":{"joints":[1],"parents":[-1]}})",
      R"({"type":"frame","session":"a","seq":-1,"fps":120,"positions":[1]})",
      R"({"type":"frame","session":"a","seq":1.5,"fps":120,"positions":[1]})",
      R"({"type":"frame","session":"a","seq":1,"fps":"120","positions":[1]})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1,"2"]})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[[1]]})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":{}})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1],)"
      R"("capture_time_us":-5})",
      R"({"type":"frame","session":1,"seq":1,"fps":120,"positions":[1]})",
      R"({"type":"frame","seq":1,"fps":120,"positions":[1]})",
      R"({"type":"frame","session":"a","fps":120,"positions":[1]})",
      R"({"type":"frame","session":"a","seq":1,"positions":[1]})",
      R"({"type":"frame","session":"a","seq":1,"fps":120})",
      R"({"type":"Frame","session":"a","seq":1,"fps":120,"positions":[1]})",
      R"({"type":"subscribe","session":"actor"})",
      R"({"session":"","type":"unsubscribe"})",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1]} x)",
      R"({"type":"frame","session":"a","seq":1,"fps":120,"positions":[1])",
      R"([{"type":"frame"}])",
      R"("frame")",
      R"({"type":"frame","session":"a","seq":1,"fps":1e400,"positions":[1]})",
      "{\"type\":\"frame\",\"session\":\"\xff\",\"seq\":1,\"fps\":1,"
      "\"positions\":[1]}",
      "",
      "[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]",
  };
  for (const std::string& m : messages) a.Check(m);
  EXPECT_GE(a.accepted(), 12);
  EXPECT_GE(a.refused(), 20);
}

TEST(WsRequestFast, AgreesWithTheReferenceOnRandomMutations) {
  std::mt19937 rng(23);
  const std::string bases[] = {Frame(9, true, true), Frame(10, false, false)};
  const char kBytes[] = "{}[],:\"\\-+.eE0123456789 tfnul";
  Agree a;
  for (int iter = 0; iter < 20000; ++iter) {
    std::string s = bases[iter % 2];
    const int edits = 1 + static_cast<int>(rng() % 3);
    for (int e = 0; e < edits && !s.empty(); ++e) {
      const size_t at = rng() % s.size();
      switch (rng() % 3) {
        case 0:
          s[at] = kBytes[rng() % (sizeof(kBytes) - 1)];
          break;
        case 1:
          s.erase(at, 1 + rng() % 8);
          break;
        default:
          s.insert(at, 1, kBytes[rng() % (sizeof(kBytes) - 1)]);
      }
    }
    a.Check(s);
    if (HasFatalFailure()) return;
  }
  // Both kinds of answer were exercised.
  EXPECT_GT(a.accepted(), 1000);
  EXPECT_GT(a.refused(), 1000);
}

MatchSetData Set(int matches) {
  MatchSetData set;
  set.session = "actor \"1\"\\\n";
  set.seq = std::numeric_limits<uint64_t>::max();
  set.capture_time_us = 1700000000123456;
  set.window_first_seq = 12;
  set.window_frames = 345;
  set.reason = wire::MatchReason::IntervalClosed;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.f, 50.f);
  for (int k = 0; k < matches; ++k) {
    MatchData m;
    m.motion = "HDM_dg_kickLFront1Reps_013_120 \x01";
    m.label = k % 2 ? "kick\xff\xfe" : "caf\xc3\xa9";
    m.start_frame = 100 + k;
    m.end_frame = 4000000000u;
    m.distance = u(rng);
    m.confidence = k % 3 == 0 ? -1.f : u(rng) / 50.f;
    m.fps = k % 4 == 0 ? 0.f : 120.f;
    set.matches.push_back(m);
  }
  return set;
}

TEST(MatchSetJsonFast, WritesWhatTheDocumentDumps) {
  for (int n : {0, 1, 10, 33}) {
    MatchSetData set = Set(n);
    std::string out;
    AppendMatchSetJson(set, &out);
    EXPECT_EQ(out, JsonDump(MatchSetJson(set))) << n;
  }
  MatchSetData odd = Set(4);
  odd.matches[0].distance = std::numeric_limits<float>::quiet_NaN();
  odd.matches[1].distance = std::numeric_limits<float>::infinity();
  odd.matches[2].confidence = 1.f;
  odd.matches[3].distance = 3.f;
  odd.session.clear();
  std::string out = "prefix";  // appends
  AppendMatchSetJson(odd, &out);
  EXPECT_EQ(out, "prefix" + JsonDump(MatchSetJson(odd)));
  // And it is JSON that reads back (bytes that are not UTF-8 as U+FFFD).
  const Json back = Json::parse(out.substr(6), nullptr, false);
  ASSERT_FALSE(back.is_discarded());
  EXPECT_EQ(back["matches"].size(), 4u);
  EXPECT_EQ(back["matches"][1]["label"], "kick\ufffd\ufffd");
  EXPECT_TRUE(back["matches"][0]["distance"].is_null());
}

TEST(MatchSetJsonFast, WireMessageJsonUsesIt) {
  const MatchSetData set = Set(10);
  WireEncoder encoder;
  const std::string_view payload = encoder.EncodeMatchSet(set);
  std::string json, session;
  ASSERT_TRUE(WireMessageJson(payload, &json, &session));
  MatchSetData decoded;
  ASSERT_TRUE(DecodeMatchSet(payload.data(), payload.size(), &decoded).ok());
  EXPECT_EQ(json, JsonDump(MatchSetJson(decoded)));
  EXPECT_EQ(session, set.session);
}

}  // namespace
}  // namespace kinematch::tools
