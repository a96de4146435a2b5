// tests/stream/bridge_test.cc: stream/bridge.h in one process: datagrams
// handed to a Bridge come out of its FramePublisher as the Frames `replay`
// would send (sessions per subject, seq, skeleton on the first frame, rate),
// bad input is counted by reason and forwarded where serve reports it, and
// 100 000 mutated datagrams per format (VMC, Rokoko, NatNet, MVN) leave a
// good stream's frames intact.
#include "stream/bridge.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "adapters/joint_map.h"
#include "adapters/vendor/mvn.h"
#include "adapters/vendor/natnet.h"
#include "adapters/vendor/rokoko.h"
#include "adapters/vendor/vendor.h"
#include "adapters/vendor/vmc.h"
#include "tests/stream/stream_test_util.h"

namespace kinematch {
namespace {

struct Got {
  std::string topic;
  std::string session;
  uint64_t seq = 0;
  float fps = 0;
  std::vector<std::string> skeleton;  // empty when none was sent
  std::vector<float> positions;
};

// A Bridge whose Frames a SUB socket in the test receives.
class Rig {
 public:
  explicit Rig(const std::string& scheme, const std::string& session = "",
               const std::string& subscribe = "frame.")
      : sub_(context_, zmq::socket_type::sub) {
    PublisherOptions p;
    p.endpoint = "tcp://127.0.0.1:*";
    p.sndhwm = 1 << 20;
    EXPECT_TRUE(pub_.Open(p).ok());
    sub_.set(zmq::sockopt::subscribe, subscribe);
    sub_.set(zmq::sockopt::rcvtimeo, 200);
    sub_.set(zmq::sockopt::rcvhwm, 1 << 20);
    sub_.connect(pub_.endpoint());
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    BridgeOptions o;
    o.from.scheme = scheme;
    o.from.host = "127.0.0.1";
    o.from.port = VendorDefaultPort(scheme);
    o.session = session;
    o.log = false;
    bridge_ = std::make_unique<Bridge>(
        o, std::move(MakeVendorDecoder(scheme).value()), &pub_);
  }
  Bridge& bridge() { return *bridge_; }
  int Send(const std::string& bytes, uint64_t now_us = 1000000) {
    return bridge_->HandleDatagram(
        reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), now_us);
  }
  int Send(const std::vector<uint8_t>& bytes, uint64_t now_us = 1000000) {
    return bridge_->HandleDatagram(bytes.data(), bytes.size(), now_us);
  }
  // Every Frame received until 200 ms pass without one.
  std::vector<Got> Receive() {
    std::vector<Got> out;
    for (;;) {
      zmq::message_t topic, payload;
      if (!sub_.recv(topic)) break;
      EXPECT_TRUE(sub_.get(zmq::sockopt::rcvmore));
      EXPECT_TRUE(sub_.recv(payload));
      FrameView v;
      Status st = DecodeFrame(payload.data(), payload.size(), &v);
      EXPECT_TRUE(st.ok()) << st.ToString();
      Got g;
      g.topic = topic.to_string();
      g.session = std::string(v.session);
      g.seq = v.seq;
      g.fps = v.fps;
      if (v.skeleton != nullptr && v.skeleton->joint_names() != nullptr) {
        for (const auto* n : *v.skeleton->joint_names())
          g.skeleton.push_back(n->str());
      }
      g.positions.assign(v.positions, v.positions + v.num_positions);
      out.push_back(std::move(g));
    }
    return out;
  }

 private:
  zmq::context_t context_{1};
  FramePublisher pub_;
  zmq::socket_t sub_;
  std::unique_ptr<Bridge> bridge_;
};

std::string RokokoPacket(double timestamp,
                         const std::vector<std::string>& actors,
                         double y = 1.0) {
  std::string a;
  for (const std::string& name : actors) {
    char bones[512];
    std::snprintf(bones, sizeof(bones),
                  "\"hip\": {\"position\": {\"x\": 0.5, \"y\": %g, \"z\": 0}, "
                  "\"rotation\": {\"x\": 0, \"y\": 0, \"z\": 0, \"w\": 1}}, "
                  "\"spine\": {\"position\": {\"x\": 0.5, \"y\": %g, \"z\": "
                  "0}, \"rotation\": {\"x\": 0, \"y\": 0, \"z\": 0, \"w\": 1}}",
                  y, y + 0.2);
    a += (a.empty() ? "" : ", ") + std::string("{\"name\": \"") + name +
         "\", \"body\": {" + bones + "}}";
  }
  char head[96];
  std::snprintf(
      head, sizeof(head),
      "{\"version\": 3, \"fps\": 60, \"scene\": {\"timestamp\": %.6f, ",
      timestamp);
  return std::string(head) + "\"actors\": [" + a + "]}}";
}

TEST(Bridge, TwoRokokoActorsBecomeTwoSessionsAsReplaySendsThem) {
  Rig rig("rokoko", "studio");
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(rig.Send(RokokoPacket(1 + i / 60.0, {"Anna", "Ben"})), 2);
  }
  const std::vector<Got> got = rig.Receive();
  ASSERT_EQ(got.size(), 6u);
  for (int i = 0; i < 6; ++i) {
    const Got& g = got[i];
    EXPECT_EQ(g.session, i % 2 == 0 ? "studio.Anna" : "studio.Ben");
    EXPECT_EQ(g.topic, "frame." + g.session);
    EXPECT_EQ(g.seq, static_cast<uint64_t>(i / 2 + 1));
    EXPECT_EQ(g.fps, 60);
    // The skeleton on each session's first frame only (and every second).
    const std::vector<std::string> want =
        i < 2 ? std::vector<std::string>{"hip", "spine"}
              : std::vector<std::string>{};
    EXPECT_EQ(g.skeleton, want);
    EXPECT_EQ(g.positions, (std::vector<float>{-0.5f, 1, 0, -0.5f, 1.2f, 0}));
  }
  EXPECT_EQ(rig.bridge().stats().subjects, 2u);
  EXPECT_EQ(rig.bridge().stats().dropped_total(), 0u);
}

TEST(Bridge, VmcPerformerIsOneSessionAtTheEstimatedRate) {
  Rig rig("vmc", "me");
  // A two-bone body at 120 Hz; the rate comes from /VMC/Ext/T, so the first
  // kFpsFrames + 1 frames wait and then go out together.
  Motion m;
  m.fps = 120;
  m.num_frames = 20;
  m.skeleton = testing::LoadDataMotion(
                   "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/"
                   "data/dataset-1_bow_normal_001.bvh")
                   .skeleton;
  const Motion file = testing::LoadDataMotion(
      "bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/"
      "dataset-1_bow_normal_001.bvh");
  m.positions.assign(file.positions.begin(),
                     file.positions.begin() + 20 * file.num_joints() * 3);
  StatusOr<std::vector<int>> map = MapToBody(m.skeleton);
  ASSERT_TRUE(map.ok());
  VmcEncoder enc(&m, *map);
  int sent = 0;
  for (int f = 0; f < m.num_frames; ++f) {
    std::vector<std::vector<uint8_t>> out;
    ASSERT_TRUE(enc.Encode(f, &out).ok());
    const int n = rig.Send(out[0]);
    EXPECT_EQ(n, f < Bridge::kFpsFrames    ? 0
                 : f == Bridge::kFpsFrames ? 9
                                           : 1)
        << f;
    sent += n;
  }
  EXPECT_EQ(sent, 20);
  const std::vector<Got> got = rig.Receive();
  ASSERT_EQ(got.size(), 20u);
  for (int f = 0; f < 20; ++f) {
    EXPECT_EQ(got[f].session, "me");
    EXPECT_EQ(got[f].seq, static_cast<uint64_t>(f + 1));
    EXPECT_EQ(got[f].fps, 120);
    EXPECT_EQ(got[f].skeleton.size(), f == 0 ? 19u : 0u);
    for (int b = 0; b < kBodyJointCount; ++b) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(got[f].positions[3 * b + k], m.frame(f)[3 * (*map)[b] + k],
                    1e-6);
      }
    }
  }
}

TEST(Bridge, DuplicatesReorderingAndRestartsAreCountedAndReportedBySeq) {
  Rig rig("rokoko");
  auto at = [](double t) { return RokokoPacket(t, {"A"}); };
  for (double t : {1.0, 2.0, 2.0, 1.5, 3.0}) rig.Send(at(t));
  std::vector<Got> got = rig.Receive();
  // The duplicate and the late frame go to serve with the last seq again
  // (serve drops them as seq_backwards and tells the client).
  std::vector<uint64_t> seqs;
  for (const Got& g : got) seqs.push_back(g.seq);
  EXPECT_EQ(seqs, (std::vector<uint64_t>{1, 2, 2, 2, 3}));
  BridgeStats s = rig.bridge().stats();
  EXPECT_EQ(s.drops["duplicate"], 1u);
  EXPECT_EQ(s.drops["reordered"], 1u);
  EXPECT_EQ(s.frames_sent, 3u);
  // A sender that restarted its clock: after kRebaseAfter increasing frames
  // below the last, its numbers are taken.
  for (double t : {0.1, 0.2, 0.3, 0.4}) rig.Send(at(t));
  got = rig.Receive();
  seqs.clear();
  for (const Got& g : got) seqs.push_back(g.seq);
  EXPECT_EQ(seqs, (std::vector<uint64_t>{3, 3, 4, 5}));
  EXPECT_EQ(rig.bridge().stats().drops["reordered"], 3u);
}

TEST(Bridge, BadDatagramsAndLostSubjectsAreCountedNeverFatal) {
  Rig rig("rokoko");
  EXPECT_EQ(rig.Send(std::string("{truncated")), 0);
  EXPECT_EQ(rig.Send(std::string("")), 0);
  rig.Send(RokokoPacket(1, {"A"}), 1000000);
  // A zero quaternion: counted, forwarded with NaN for serve to report.
  std::string bad = RokokoPacket(2, {"A"});
  bad.replace(bad.find("\"w\": 1"), 6, "\"w\": 0");
  EXPECT_EQ(rig.Send(bad, 1100000), 1);
  rig.bridge().ExpireSubjects(1100000 + 1000000);
  EXPECT_EQ(rig.bridge().stats().drops.count("subject_lost"), 0u);
  rig.bridge().ExpireSubjects(1100000 + 2500000);
  // It comes back: the skeleton again, the seq continuing.
  rig.Send(RokokoPacket(5, {"A"}), 5000000);
  const std::vector<Got> got = rig.Receive();
  ASSERT_EQ(got.size(), 3u);
  EXPECT_TRUE(std::isnan(got[1].positions[0]));
  EXPECT_EQ(got[2].seq, 3u);
  EXPECT_FALSE(got[2].skeleton.empty());
  BridgeStats s = rig.bridge().stats();
  EXPECT_EQ(s.drops["malformed"], 2u) << rig.bridge().StatsLine();
  EXPECT_EQ(s.drops["zero_quaternion"], 1u);
  EXPECT_EQ(s.drops["subject_lost"], 1u);
  EXPECT_EQ(s.datagrams, 5u);
}

// NatNet's decoder keeps the frame order (vendor::FrameOrder); the bridge
// adds no rule of its own: a restarted Motive and a corrupted frame number
// cost what the decoder's rule says, no more.
TEST(Bridge, NatNetRestartsAndCorruptedNumbersCostWhatTheDecoderSays) {
  const Motion file = testing::LoadDataMotion(
      "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc");
  StatusOr<std::vector<int>> map = MapToBody(file.skeleton);
  ASSERT_TRUE(map.ok());
  NatNetOptions n;
  n.skeleton_name = "good";
  auto enc = std::move(MakeNatNetEncoderOr(file, *map, n).value());
  std::vector<std::vector<uint8_t>> packets;  // the description, 40 frames
  for (int f = 0; f < 40; ++f) ASSERT_TRUE(enc->Encode(f, &packets).ok());
  ASSERT_EQ(packets.size(), 41u);
  // NAT_FRAMEOFDATA: uint16 id, uint16 size, then int32 frame number.
  auto numbered = [&](int f, uint32_t number) {
    std::vector<uint8_t> p = packets[1 + f];
    EXPECT_EQ(p[0], kNatFrameOfData);
    std::memcpy(p.data() + 4, &number, 4);  // little-endian hosts
    return p;
  };
  Rig rig("natnet", "", "frame.good");
  uint64_t now = 1000000;
  rig.Send(packets[0], now);
  std::vector<int> expect;  // frames of the file, as Frames should carry
  for (int f = 0; f < 20; ++f) {
    rig.Send(numbered(f, 1000 + f), now += 8333);
    expect.push_back(f);
  }
  // Motive restarts its count: 1, 2 are refused, 3 restarts.
  for (int f = 20; f < 25; ++f) {
    rig.Send(numbered(f, f - 19), now += 8333);
    if (f >= 22) expect.push_back(f);
  }
  // A corrupted number 30 ahead (frame 25's datagram): decoded, so it
  // costs one good frame (26), and 27 continues the count.
  rig.Send(numbered(25, 30 + 5), now += 8333);
  expect.push_back(25);
  rig.Send(numbered(26, 7), now += 8333);
  for (int f = 27; f < 32; ++f) {
    rig.Send(numbered(f, f - 19), now += 8333);
    expect.push_back(f);
  }
  // A wild number: dropped, and the next frame is not old.
  rig.Send(numbered(32, 0x7ffffff0), now += 8333);
  for (int f = 33; f < 40; ++f) {
    rig.Send(numbered(f, f - 19), now += 8333);
    expect.push_back(f);
  }
  const std::vector<Got> got = rig.Receive();
  ASSERT_EQ(got.size(), expect.size()) << rig.bridge().StatsLine();
  // The oracle: a clean run of the file's frames gives their positions.
  Rig clean_rig("natnet", "", "frame.good");
  for (const auto& p : packets) clean_rig.Send(p, now += 8333);
  const std::vector<Got> clean = clean_rig.Receive();
  ASSERT_EQ(clean.size(), 40u);
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].seq, i + 1);  // each one new to serve
    EXPECT_EQ(got[i].positions, clean[expect[i]].positions) << i;
  }
  BridgeStats s = rig.bridge().stats();
  EXPECT_EQ(s.drops["reordered"], 3u) << rig.bridge().StatsLine();
  EXPECT_EQ(s.drops["malformed"], 1u);  // the wild number
  EXPECT_EQ(s.drops["duplicate"], 0u);
  EXPECT_EQ(s.frames_sent, expect.size());
}

// Byte flips, cuts, wrong structure bytes, wrong message types and random
// bytes instead of real datagrams.
std::vector<uint8_t> Mutate(const std::vector<uint8_t>& in, std::mt19937* rng) {
  std::vector<uint8_t> b = in;
  switch ((*rng)() % 5) {
    case 0:  // flips
      for (int k = 0, n = 1 + (*rng)() % 8; k < n && !b.empty(); ++k) {
        b[(*rng)() % b.size()] ^= 1u << ((*rng)() % 8);
      }
      break;
    case 1:  // truncation
      b.resize((*rng)() % (b.size() + 1));
      break;
    case 2:  // a type or structure byte replaced: ',' 's' 'f' '{' '"' ...
      for (int k = 0; k < 4 && !b.empty(); ++k) {
        const char kinds[] = ",sfid{}[]\":0#";
        b[(*rng)() % b.size()] = kinds[(*rng)() % (sizeof(kinds) - 1)];
      }
      break;
    case 3:  // a wrong message type: one of the first 6 bytes (NatNet's
             // message id, MVN's "MXTP02" digits, OSC's address or "#bundle",
             // Rokoko's '{') replaced by a digit or a small number
      if (!b.empty()) {
        const uint8_t v = (*rng)() % 2 ? '0' + (*rng)() % 10 : (*rng)() % 13;
        b[(*rng)() % std::min<size_t>(6, b.size())] = v;
      }
      break;
    default:  // random bytes of random length
      b.resize((*rng)() % 2048);
      for (auto& c : b) c = static_cast<uint8_t>((*rng)());
  }
  return b;
}

void ExpectGoodStreamSurvivesNoise(const std::string& scheme) {
  const Motion file = testing::LoadDataMotion(
      "hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc");
  StatusOr<std::vector<int>> map = MapToBody(file.skeleton);
  ASSERT_TRUE(map.ok());
  VendorOptions vo;
  vo.subject = "good";
  auto good = std::move(MakeVendorEncoder(scheme, &file, *map, vo).value());
  vo.subject = "noise";
  auto noisy = std::move(MakeVendorEncoder(scheme, &file, *map, vo).value());
  // NatNet and MVN tell subjects apart by a number (skeleton id 1, MVN
  // character 0): the noise gets one that no flip of a few bits, and no
  // printable byte, turns into the good stream's.
  if (scheme == "natnet") {
    NatNetOptions n;
    n.skeleton_name = "noise";
    n.skeleton_id = 0x7ffe;
    noisy = std::move(MakeNatNetEncoderOr(file, *map, n).value());
  } else if (scheme == "mvn") {
    MvnOptions m;
    m.character_name = "noise";
    m.character_id = 0xff;
    noisy = std::move(MakeMvnEncoderOr(file, *map, m).value());
  }
  std::vector<std::vector<uint8_t>> good_packets, noise_packets;
  for (int f = 0; f < file.num_frames; ++f) {
    ASSERT_TRUE(good->Encode(f, &good_packets).ok());
    ASSERT_TRUE(noisy->Encode(f, &noise_packets).ok());
  }
  // VMC has one unnamed performer, so its noise cannot be told from the
  // good stream: the noise comes first, then the performer is lost and the
  // good stream follows. Rokoko's, NatNet's and MVN's noise (another actor,
  // skeleton or character) is interleaved. NatNet's and MVN's noise carries
  // frame numbers of the whole take, ahead of and behind the good
  // stream's, through the same decoder.
  const bool interleave = scheme != "vmc";
  const std::string topic = scheme == "vmc" ? "frame.vmc" : "frame.good";
  auto run = [&](int noise) {
    Rig rig(scheme, "", topic);
    std::mt19937 rng(1234);
    uint64_t now = 1000000;
    const int per_frame = (noise + static_cast<int>(good_packets.size()) - 1) /
                          static_cast<int>(good_packets.size());
    auto send_noise = [&](int n) {
      for (int i = 0; i < n; ++i) {
        rig.Send(Mutate(noise_packets[rng() % noise_packets.size()], &rng),
                 now);
      }
    };
    if (!interleave) {
      send_noise(noise);
      now += 10000000;
      rig.bridge().ExpireSubjects(now);
      rig.Receive();  // what the noise itself made of the performer
    }
    for (const auto& p : good_packets) {
      if (interleave) send_noise(per_frame);
      now += 8333;
      rig.Send(p, now);
    }
    const BridgeStats s = rig.bridge().stats();
    std::printf("[ measured ] %s, %d mutated datagrams: %s\n", scheme.c_str(),
                noise, rig.bridge().StatsLine().c_str());
    return std::make_pair(rig.Receive(), s);
  };
  const auto [clean, clean_stats] = run(0);
  const auto [noisy_run, noisy_stats] = run(100000);
  EXPECT_GE(noisy_stats.datagrams - clean_stats.datagrams, 100000u);
  ASSERT_EQ(clean.size(), static_cast<size_t>(file.num_frames));
  ASSERT_EQ(noisy_run.size(), clean.size());
  for (size_t i = 0; i < clean.size(); ++i) {
    // (VMC's seq continues after the noise's frames of the same session.)
    EXPECT_EQ(noisy_run[i].seq - noisy_run[0].seq, clean[i].seq - 1);
    EXPECT_EQ(noisy_run[i].fps, clean[i].fps);
    EXPECT_EQ(noisy_run[i].positions, clean[i].positions) << i;
  }
}

TEST(Bridge, GoodVmcStreamSurvivesOneHundredThousandMutatedDatagrams) {
  ExpectGoodStreamSurvivesNoise("vmc");
}

TEST(Bridge, GoodRokokoStreamSurvivesOneHundredThousandMutatedDatagrams) {
  ExpectGoodStreamSurvivesNoise("rokoko");
}

TEST(Bridge, GoodNatNetStreamSurvivesOneHundredThousandMutatedDatagrams) {
  ExpectGoodStreamSurvivesNoise("natnet");
}

TEST(Bridge, GoodMvnStreamSurvivesOneHundredThousandMutatedDatagrams) {
  ExpectGoodStreamSurvivesNoise("mvn");
}

TEST(BridgeUrl, ParsesSchemesHostsAndPorts) {
  StatusOr<BridgeUrl> u = ParseBridgeUrl("vmc://0.0.0.0");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->port, kVmcDefaultPort);
  u = ParseBridgeUrl("rokoko://127.0.0.1:15000");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->host, "127.0.0.1");
  EXPECT_EQ(u->port, 15000);
  EXPECT_NE(ParseBridgeUrl("foo://x:1").status().message().find("known: vmc"),
            std::string::npos);
  EXPECT_NE(ParseBridgeUrl("vmc://:1").status().message().find("no host"),
            std::string::npos);
  EXPECT_NE(ParseBridgeUrl("vmc://h:65536").status().message().find("1-65535"),
            std::string::npos);
  EXPECT_FALSE(ParseBridgeUrl("127.0.0.1:39539").ok());
}

}  // namespace
}  // namespace kinematch
