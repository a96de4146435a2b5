// tests/stream/osc_out_test.cc: OSC out's encoding (stream/osc_out.h). Wire
// messages encoded with adapters/wire/wire_codec.h go through OscSender to a
// UDP socket on 127.0.0.1 that the test reads raw, and the bytes are decoded
// with tests/osc_spec_decoder.h, written from the OSC 1.0 specification (not
// liblo, which sends them). Every argument is checked against the message
// it came from.
#include "stream/osc_out.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "tests/osc_spec_decoder.h"
#include "tests/test_data.h"

namespace kinematch::wire {
struct Recognition;  // wire v1.4; defined by the generated header once there
}  // namespace kinematch::wire

namespace kinematch {
namespace {

using ::kinematch::testing::DecodeOscPacket;
using ::kinematch::testing::OscMessage;
using ::kinematch::testing::OscPacket;
using ::kinematch::testing::UdpReceiver;

std::string Target(const UdpReceiver& rx) {
  return "udp://127.0.0.1:" + std::to_string(rx.port());
}

// The next datagram, decoded (fails the test when none comes within 5 s).
OscPacket Next(UdpReceiver* rx, std::string* raw = nullptr) {
  std::string datagram;
  OscPacket p;
  if (!rx->Receive(&datagram, 5000)) {
    ADD_FAILURE() << "no OSC packet arrived";
    return p;
  }
  std::string error;
  EXPECT_TRUE(DecodeOscPacket(datagram, &p, &error)) << error;
  if (raw != nullptr) *raw = datagram;
  return p;
}

uint32_t Bits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return b;
}

// Each argument of `m` against the expected tags and values, in order.
void ExpectMatch(const OscMessage& m, const std::string& session, int rank,
                 const MatchData& want, uint64_t seq) {
  ASSERT_EQ(m.address, "/kinematch/match");
  ASSERT_EQ(m.tags, "sisfsiifi");
  EXPECT_EQ(m.args[0].s, session);
  EXPECT_EQ(m.args[1].i, rank);
  EXPECT_EQ(m.args[2].s, want.label);
  EXPECT_EQ(Bits(m.args[3].f), Bits(want.confidence));  // float32 as sent
  EXPECT_EQ(m.args[4].s, want.motion);
  EXPECT_EQ(m.args[5].i, static_cast<int32_t>(want.start_frame));
  EXPECT_EQ(m.args[6].i, static_cast<int32_t>(want.end_frame));
  EXPECT_EQ(Bits(m.args[7].f), Bits(want.distance));
  EXPECT_EQ(m.args[8].i, static_cast<int32_t>(seq & 0x7fffffff));
}

TEST(OscOut, AMatchSetIsOneBundleCarryingEveryArgument) {
  UdpReceiver rx;
  ASSERT_GT(rx.port(), 0);
  OscSender sender;
  ASSERT_TRUE(sender.Open({Target(rx)}).ok());
  MatchSetData set;
  set.session = "actor-1";
  set.seq = (uint64_t{1} << 33) + 1234;  // past int32: its low 31 bits go
  set.capture_time_us = 1798038659106952;
  set.window_first_seq = (uint64_t{1} << 33) + 1000;
  set.window_frames = 235;
  set.reason = wire::MatchReason::IntervalClosed;
  set.matches = {
      {"hdm05/train/7/HDM_bd_lieDownFloor_001_120.amc", 236, 676, 0.184f, 0.52f,
       "lieDownFloor", 120},
      {"bandai/dataset-1_walk_normal_001.bvh", 3, 90, 0.25f, -1.0f, "", 30},
      {"c.bvh", 0, 4000000000u, 1.5e-7f, 0.0f, "zero", 0}};
  WireEncoder enc;
  const std::string payload(enc.EncodeMatchSet(set));
  sender.Send("match.actor-1", payload);

  std::string raw;
  const OscPacket p = Next(&rx, &raw);
  EXPECT_TRUE(p.bundle);
  EXPECT_EQ(p.timetag, 1u);  // "immediately"
  EXPECT_LE(raw.size(), kOscMaxPacketBytes);
  ASSERT_EQ(p.messages.size(), 4u);
  const OscMessage& h = p.messages[0];
  EXPECT_EQ(h.address, "/kinematch/matchset");
  ASSERT_EQ(h.tags, "siiisi");
  EXPECT_EQ(h.args[0].s, "actor-1");
  EXPECT_EQ(h.args[1].i, 1234);
  EXPECT_EQ(h.args[2].i, 1000);
  EXPECT_EQ(h.args[3].i, 235);
  EXPECT_EQ(h.args[4].s, "IntervalClosed");
  EXPECT_EQ(h.args[5].i, 3);
  ExpectMatch(p.messages[1], "actor-1", 1, set.matches[0], set.seq);
  ExpectMatch(p.messages[2], "actor-1", 2, set.matches[1], set.seq);
  // end_frame 4e9 does not fit an int32: it saturates.
  MatchData third = set.matches[2];
  third.end_frame = std::numeric_limits<int32_t>::max();
  ExpectMatch(p.messages[3], "actor-1", 3, third, set.seq);
  EXPECT_EQ(sender.stats().match_sets, 1u);
  EXPECT_EQ(sender.stats().packets_sent, 1u);
  EXPECT_EQ(sender.stats().send_failures, 0u);
}

TEST(OscOut, AnEmptyMatchSetIsAHeaderWithCountZero) {
  UdpReceiver rx;
  OscSender sender;
  ASSERT_TRUE(sender.Open({Target(rx)}).ok());
  MatchSetData set;
  set.session = "s";
  set.seq = 7;
  set.window_first_seq = 1;
  set.window_frames = 7;
  WireEncoder enc;
  sender.Send("match.s", enc.EncodeMatchSet(set));
  const OscPacket p = Next(&rx);
  EXPECT_TRUE(p.bundle);
  ASSERT_EQ(p.messages.size(), 1u);
  ASSERT_EQ(p.messages[0].tags, "siiisi");
  EXPECT_EQ(p.messages[0].args[1].i, 7);
  EXPECT_EQ(p.messages[0].args[4].s, "Periodic");
  EXPECT_EQ(p.messages[0].args[5].i, 0);
}

TEST(OscOut, ASessionStatusIsOneMessage) {
  UdpReceiver rx;
  OscSender sender;
  ASSERT_TRUE(sender.Open({Target(rx)}).ok());
  SessionStatusData st;
  st.session = "rig";
  st.state = wire::SessionState::Dropped;
  st.reason = "unmappable_skeleton";
  st.detail = "unknown rig (22 joints): no joint found for l_wrist";
  st.seq = 42;
  st.frames_accepted = uint64_t{5} << 31;  // saturates
  st.frames_dropped = 17;
  st.suppressed = 3;
  WireEncoder enc;
  sender.Send("status.rig", enc.EncodeSessionStatus(st));
  const OscPacket p = Next(&rx);
  EXPECT_FALSE(p.bundle);
  ASSERT_EQ(p.messages.size(), 1u);
  const OscMessage& m = p.messages[0];
  EXPECT_EQ(m.address, "/kinematch/status");
  ASSERT_EQ(m.tags, "ssssiiii");
  EXPECT_EQ(m.args[0].s, "rig");
  EXPECT_EQ(m.args[1].s, "dropped");
  EXPECT_EQ(m.args[2].s, "unmappable_skeleton");
  EXPECT_EQ(m.args[3].s, st.detail);
  EXPECT_EQ(m.args[4].i, 42);
  EXPECT_EQ(m.args[5].i, std::numeric_limits<int32_t>::max());
  EXPECT_EQ(m.args[6].i, 17);
  EXPECT_EQ(m.args[7].i, 3);
  EXPECT_EQ(sender.stats().statuses, 1u);
}

// True when `s` is well-formed UTF-8 (no sequence cut in two).
bool ValidUtf8(const std::string& s) {
  for (size_t i = 0; i < s.size();) {
    const unsigned char c = s[i];
    const size_t n = c < 0x80         ? 1
                     : (c >> 5) == 6  ? 2
                     : (c >> 4) == 14 ? 3
                     : (c >> 3) == 30 ? 4
                                      : 0;
    if (n == 0 || i + n > s.size()) return false;
    for (size_t k = 1; k < n; ++k) {
      if ((static_cast<unsigned char>(s[i + k]) & 0xC0) != 0x80) return false;
    }
    i += n;
  }
  return true;
}

TEST(OscOut, LongNamesAreCutAtUtf8BoundariesAndABundleStaysUnderTheBound) {
  UdpReceiver rx;
  OscSender sender;
  ASSERT_TRUE(sender.Open({Target(rx)}).ok());
  // "é" is two bytes: 150 of them put a cut inside a character.
  std::string long_motion = "x";
  for (int i = 0; i < 150; ++i) long_motion += "\xC3\xA9";
  long_motion += "/the_file_name.bvh";
  std::string long_label(10, 'L');
  for (int i = 0; i < 40; ++i) long_label += "\xE2\x82\xAC";  // "€", 3 bytes
  MatchSetData set;
  set.session = std::string(128, 's');
  set.seq = 99;
  for (int i = 0; i < 40; ++i) {
    set.matches.push_back({long_motion, 1, 2, 0.5f, 0.5f, long_label, 120});
  }
  set.matches[0].label = std::string("nul\0byte", 8);
  WireEncoder enc;
  sender.Send("match.s", enc.EncodeMatchSet(set));
  std::string raw;
  const OscPacket p = Next(&rx, &raw);
  EXPECT_LE(raw.size(), kOscMaxPacketBytes);
  ASSERT_GE(p.messages.size(), 2u);
  const int carried = p.messages[0].args[5].i;
  EXPECT_EQ(static_cast<size_t>(carried) + 1, p.messages.size());
  EXPECT_LT(carried, 40);
  // Filling: one more match would not have fitted.
  EXPECT_GT(raw.size() + 4 + (raw.size() - 16) / p.messages.size(),
            kOscMaxPacketBytes);
  EXPECT_EQ(sender.stats().matches_cut, 40u - carried);
  for (int k = 1; k <= carried; ++k) {
    const OscMessage& m = p.messages[k];
    EXPECT_EQ(m.args[0].s, set.session);  // 128 bytes: the wire's bound
    EXPECT_EQ(m.args[1].i, k);
    const std::string& motion = m.args[4].s;
    EXPECT_LE(motion.size(), 128u);
    EXPECT_EQ(motion.rfind("...", 0), 0u) << motion;
    EXPECT_TRUE(ValidUtf8(motion)) << motion;
    EXPECT_EQ(long_motion.substr(long_motion.size() - (motion.size() - 3)),
              motion.substr(3));
    const std::string& label = m.args[2].s;
    if (k == 1) {
      EXPECT_EQ(label, "nul?byte");
    } else {
      EXPECT_LE(label.size(), 64u);
      EXPECT_TRUE(ValidUtf8(label)) << label;
      EXPECT_EQ(long_label.substr(0, label.size()), label);
      EXPECT_GT(label.size(), 60u);  // cut at a boundary, not far before
    }
  }
}

TEST(OscOut, UndecodableAndUnrelayedPayloadsAreCountedAndSkipped) {
  UdpReceiver rx;
  OscSender sender;
  ASSERT_TRUE(sender.Open({Target(rx)}).ok());
  sender.Send("match.x", "not a flatbuffer at all");
  WireEncoder enc;
  const float pos[3] = {0, 1, 0};
  FrameData frame;
  frame.session = "x";
  frame.seq = 1;
  frame.fps = 30;
  frame.positions = pos;
  frame.num_positions = 3;
  sender.Send("frame.x", enc.EncodeFrame(frame));
  SessionStatusData st;
  st.session = "after";
  sender.Send("status.after", enc.EncodeSessionStatus(st));
  // The first datagram to arrive is the status: the two before sent none.
  const OscPacket p = Next(&rx);
  ASSERT_EQ(p.messages.size(), 1u);
  EXPECT_EQ(p.messages[0].address, "/kinematch/status");
  EXPECT_EQ(p.messages[0].args[0].s, "after");
  EXPECT_EQ(sender.stats().messages, 3u);
  EXPECT_EQ(sender.stats().undecodable, 1u);
  EXPECT_EQ(sender.stats().skipped, 1u);
  EXPECT_EQ(sender.stats().packets_sent, 1u);
}

TEST(OscOut, EveryTargetGetsEveryPacket) {
  UdpReceiver a, b;
  OscSender sender;
  ASSERT_TRUE(sender.Open(SplitOscUrls({Target(a) + "," + Target(b)})).ok());
  ASSERT_EQ(sender.targets().size(), 2u);
  SessionStatusData st;
  st.session = "both";
  WireEncoder enc;
  sender.Send("status.both", enc.EncodeSessionStatus(st));
  EXPECT_EQ(Next(&a).messages.at(0).args.at(0).s, "both");
  EXPECT_EQ(Next(&b).messages.at(0).args.at(0).s, "both");
  EXPECT_EQ(sender.stats().packets_sent, 2u);
}

TEST(OscOut, ASendThatFailsIsCountedAndTheNextOneStillGoes) {
  // A bound past what UDP carries lets a 300-match set through the size
  // check; liblo refuses to send it ("in excess of maximum message size").
  UdpReceiver rx;
  OscSender sender;
  ASSERT_TRUE(sender.Open({Target(rx)}, size_t{1} << 20).ok());
  MatchSetData set;
  set.session = "big";
  for (int i = 0; i < 300; ++i) {
    set.matches.push_back(
        {std::string(120, 'm'), 1, 2, 0.5f, 0.5f, std::string(60, 'l'), 30});
  }
  WireEncoder enc;
  sender.Send("match.big", enc.EncodeMatchSet(set));
  EXPECT_EQ(sender.stats().send_failures, 1u);
  EXPECT_EQ(sender.stats().packets_sent, 0u);
  SessionStatusData st;
  st.session = "after";
  sender.Send("status.after", enc.EncodeSessionStatus(st));
  EXPECT_EQ(Next(&rx).messages.at(0).args.at(0).s, "after");
  EXPECT_EQ(sender.stats().packets_sent, 1u);
  EXPECT_EQ(sender.stats().send_failures, 1u);
}

TEST(OscOut, UrlsParseOrSayWhatIsWrong) {
  OscTarget t;
  std::string e;
  ASSERT_TRUE(ParseOscUrl("udp://127.0.0.1:9000", &t, &e)) << e;
  EXPECT_EQ(t.host, "127.0.0.1");
  EXPECT_EQ(t.port, 9000);
  ASSERT_TRUE(ParseOscUrl("udp://[::1]:65535", &t, &e)) << e;
  EXPECT_EQ(t.host, "::1");
  EXPECT_EQ(t.port, 65535);
  ASSERT_TRUE(ParseOscUrl("udp://touch-pc.local:7000", &t, &e)) << e;
  EXPECT_EQ(t.host, "touch-pc.local");
  const std::pair<const char*, const char*> bad[] = {
      {"tcp://127.0.0.1:9000", "over udp:// only, not tcp://"},
      {"osc.udp://h:1", "over udp:// only"},
      {"127.0.0.1:9000", "did you mean udp://127.0.0.1:9000?"},
      {"udp://", "no host"},
      {"udp://:9000", "no host"},
      {"udp://host", "no port"},
      {"udp://host:", "no port"},
      {"udp://host:0", "1-65535, not 0"},
      {"udp://host:65536", "1-65535, not 65536"},
      {"udp://host:123456789012", "1-65535"},
      {"udp://host:-1", "1-65535, not -1"},
      {"udp://host:9000/x", "nothing may follow the port"},
      {"udp://::1:9000", "in brackets"},
      {"udp://[::1:9000", "closing ']'"},
      {"udp://[::1]", "no port"},
      {"udp://a b:9", "not a host name"},
  };
  for (const auto& [url, why] : bad) {
    e.clear();
    EXPECT_FALSE(ParseOscUrl(url, &t, &e)) << url;
    EXPECT_EQ(e.rfind(std::string(url) + ": ", 0), 0u) << e;
    EXPECT_NE(e.find(why), std::string::npos) << url << " -> " << e;
  }
}

TEST(OscOut, FlagValuesSplitAndCheck) {
  EXPECT_EQ(SplitOscUrls({"udp://a:1,udp://b:2", "", "udp://c:3,"}),
            (std::vector<std::string>{"udp://a:1", "udp://b:2", "udp://c:3"}));
  EXPECT_EQ(OscOutFlagError({}, true), "");
  EXPECT_EQ(OscOutFlagError({"udp://a:1"}, false), "");
  EXPECT_NE(OscOutFlagError({"udp://a:1,udp://a"}, false).find("no port"),
            std::string::npos);
  EXPECT_NE(OscOutFlagError({","}, false).find("no URL"), std::string::npos);
  EXPECT_NE(OscOutFlagError({"udp://a:1"}, true).find("--matches-connect"),
            std::string::npos);
  std::vector<std::string> many(17, "udp://a:1");
  EXPECT_NE(OscOutFlagError(many, false).find("at most 16"), std::string::npos);
  OscSender sender;
  Status st = sender.Open({"udp://[::1]:9000"});
  EXPECT_NE(st.message().find("IPv6 targets are not supported"),
            std::string::npos)
      << st.ToString();
  EXPECT_TRUE(sender.Open({"udp://localhost:9000"}).ok());
  st = sender.Open({"udp://no-such-host.invalid:9000"});
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("cannot resolve host no-such-host.invalid"),
            std::string::npos)
      << st.ToString();
}

TEST(OscOut, TheRelayConnectsToWhereTheServiceBound) {
  EXPECT_EQ(*ConnectableEndpoint("tcp://0.0.0.0:5556"), "tcp://127.0.0.1:5556");
  EXPECT_EQ(*ConnectableEndpoint("tcp://[::]:5556"), "tcp://127.0.0.1:5556");
  EXPECT_EQ(*ConnectableEndpoint("tcp://10.1.2.3:5556"), "tcp://10.1.2.3:5556");
  EXPECT_EQ(*ConnectableEndpoint("ipc:///tmp/km.sock"), "ipc:///tmp/km.sock");
  const StatusOr<std::string> in = ConnectableEndpoint("inproc://matches");
  ASSERT_FALSE(in.ok());
  EXPECT_NE(in.status().message().find("inproc://"), std::string::npos);
}

// Wire v1.4's Recognition, built with its generated builder: compiled only
// when the schema defines it (until then the test is skipped, saying so).
template <typename R>
std::string RecognitionEnvelope(flatbuffers::FlatBufferBuilder* fbb) {
  auto session = fbb->CreateString("dancer");
  auto label = fbb->CreateString("cartwheel");
  auto motion = fbb->CreateString(
      "hdm05/train/2/HDM_bd_cartwheelLHandStart1Reps_001_120.amc");
  typename R::Builder b(*fbb);
  b.add_session(session);
  b.add_label(label);
  b.add_motion(motion);
  b.add_confidence(0.875f);
  b.add_first_seq((uint64_t{1} << 32) + 10);
  b.add_last_seq(250);
  b.add_state(static_cast<decltype(std::declval<const R&>().state())>(1));
  const auto rec = b.Finish();
  const auto env = wire::CreateEnvelope(
      *fbb, wire::PayloadTraits<R>::enum_value, rec.Union());
  wire::FinishEnvelopeBuffer(*fbb, env);
  return std::string(reinterpret_cast<const char*>(fbb->GetBufferPointer()),
                     fbb->GetSize());
}

template <typename R, typename = void>
struct IsDefined : std::false_type {};
template <typename R>
struct IsDefined<R, std::void_t<decltype(sizeof(R))>> : std::true_type {};

// Sends a Recognition and checks the event; false when the schema lacks it.
template <typename R>
bool CheckRecognition() {
  if constexpr (IsDefined<R>::value) {
    UdpReceiver rx;
    OscSender sender;
    EXPECT_TRUE(sender.Open({Target(rx)}).ok());
    flatbuffers::FlatBufferBuilder fbb;
    sender.Send("event.dancer", RecognitionEnvelope<R>(&fbb));
    const OscPacket p = Next(&rx);
    EXPECT_FALSE(p.bundle);
    EXPECT_EQ(p.messages.size(), 1u);
    if (p.messages.size() != 1) return true;
    const OscMessage& m = p.messages[0];
    EXPECT_EQ(m.address, "/kinematch/event");
    EXPECT_EQ(m.tags, "sssfiis");
    if (m.tags != "sssfiis") return true;
    EXPECT_EQ(m.args[0].s, "dancer");
    EXPECT_EQ(m.args[1].s, "cartwheel");
    EXPECT_EQ(m.args[2].s,
              "hdm05/train/2/HDM_bd_cartwheelLHandStart1Reps_001_120.amc");
    EXPECT_EQ(m.args[3].f, 0.875f);
    EXPECT_EQ(m.args[4].i, 10);  // low 31 bits of 2^32 + 10
    EXPECT_EQ(m.args[5].i, 250);
    EXPECT_EQ(m.args[6].s, "ended");
    EXPECT_EQ(sender.stats().events, 1u);
    return true;
  } else {
    return false;
  }
}

TEST(OscOut, ARecognitionIsOneEventMessage) {
  if (!CheckRecognition<wire::Recognition>()) {
    GTEST_SKIP() << "this build's wire schema has no Recognition (v1.4) yet";
  }
}

}  // namespace
}  // namespace kinematch
