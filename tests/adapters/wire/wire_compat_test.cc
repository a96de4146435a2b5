// tests/adapters/wire/wire_compat_test.cc: SessionStatus was appended to union
// Payload, and confidence, label and fps to Match (v1.3), without breaking
// clients built from the v1.1 schema (its generated code,
// tests/adapters/wire/wire_v1_1.fbs, namespace kinematch::wire_v1_1): they
// still verify and decode MatchSets (and a new client decodes an old
// service's), they skip a SessionStatus and a Recognition (v1.4; an unknown
// union member verifies and reads as no MatchSet), also in a stream that mixes
// them with MatchSets, and the service still decodes their Frames.
#include <flatbuffers/flatbuffers.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "tests/adapters/wire/wire_v1_1_generated.h"

namespace kinematch {
namespace {

bool OldVerifies(std::string_view bytes) {
  flatbuffers::Verifier v(reinterpret_cast<const uint8_t*>(bytes.data()),
                          bytes.size());
  return wire_v1_1::VerifyEnvelopeBuffer(v);
}

TEST(WireCompatTest, OldClientDecodesNewMatchSets) {
  MatchSetData set;
  set.session = "take-7";
  set.seq = 1234;
  set.capture_time_us = 99;
  set.window_first_seq = 1000;
  set.window_frames = 235;
  set.reason = wire::MatchReason::IntervalClosed;
  set.matches = {{"walk_001.bvh", 10, 80, 0.25f, 0.875f, "walk", 120.0f},
                 {"run_002.bvh", 3, 40, 1.5f, 0.0625f, "run", 30.0f}};
  WireEncoder enc;
  const std::string bytes(enc.EncodeMatchSet(set));
  ASSERT_TRUE(OldVerifies(bytes));
  const auto* env = wire_v1_1::GetEnvelope(bytes.data());
  ASSERT_EQ(env->payload_type(), wire_v1_1::Payload::MatchSet);
  const wire_v1_1::MatchSet* m = env->payload_as_MatchSet();
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->session()->str(), "take-7");
  EXPECT_EQ(m->seq(), 1234u);
  EXPECT_EQ(m->window_first_seq(), 1000u);
  EXPECT_EQ(m->window_frames(), 235u);
  EXPECT_EQ(m->reason(), wire_v1_1::MatchReason::IntervalClosed);
  ASSERT_EQ(m->matches()->size(), 2u);
  EXPECT_EQ(m->matches()->Get(1)->motion()->str(), "run_002.bvh");
  EXPECT_EQ(m->matches()->Get(1)->end_frame(), 40u);
  EXPECT_FLOAT_EQ(m->matches()->Get(0)->distance(), 0.25f);
  // The v1.3 fields appended to Match are there for new clients.
  MatchSetData back;
  ASSERT_TRUE(DecodeMatchSet(bytes.data(), bytes.size(), &back).ok());
  ASSERT_EQ(back.matches.size(), 2u);
  EXPECT_EQ(back.matches[0].confidence, 0.875f);
  EXPECT_EQ(back.matches[0].label, "walk");
  EXPECT_EQ(back.matches[0].fps, 120.0f);
  EXPECT_EQ(back.matches[1].confidence, 0.0625f);
  EXPECT_EQ(back.matches[1].label, "run");
  EXPECT_EQ(back.matches[1].fps, 30.0f);
  EXPECT_EQ(back.matches[1].motion, "run_002.bvh");
  EXPECT_EQ(back.matches[1].distance, 1.5f);
}

// A MatchSet from a service built before v1.3 (the old schema's builder):
// the new decoder reads its matches with confidence unknown (-1), no label
// and no rate.
TEST(WireCompatTest, NewClientDecodesAnOldServicesMatchSet) {
  flatbuffers::FlatBufferBuilder fbb;
  std::vector<flatbuffers::Offset<wire_v1_1::Match>> matches = {
      wire_v1_1::CreateMatch(fbb, fbb.CreateString("kick.bvh"), 5, 50, 0.5f)};
  auto ms = wire_v1_1::CreateMatchSet(fbb, fbb.CreateString("old"), 9, 8, 1,
                                      fbb.CreateVector(matches));
  wire_v1_1::FinishEnvelopeBuffer(
      fbb,
      wire_v1_1::CreateEnvelope(fbb, wire_v1_1::Payload::MatchSet, ms.Union()));
  MatchSetData back;
  ASSERT_TRUE(
      DecodeMatchSet(fbb.GetBufferPointer(), fbb.GetSize(), &back).ok());
  ASSERT_EQ(back.matches.size(), 1u);
  EXPECT_EQ(back.matches[0].motion, "kick.bvh");
  EXPECT_EQ(back.matches[0].end_frame, 50u);
  EXPECT_EQ(back.matches[0].confidence, -1.0f);
  EXPECT_EQ(back.matches[0].label, "");
  EXPECT_EQ(back.matches[0].fps, 0.0f);
}

TEST(WireCompatTest, OldClientSkipsASessionStatus) {
  SessionStatusData st;
  st.session = "take-7";
  st.state = wire::SessionState::Dropped;
  st.reason = "unmappable_skeleton";
  st.detail = "no joint found for body joints l_wrist";
  WireEncoder enc;
  const std::string bytes(enc.EncodeSessionStatus(st));
  // The old verifier accepts an unknown union member; the old accessors see
  // neither a Frame nor a MatchSet, so an old client skips the message.
  ASSERT_TRUE(OldVerifies(bytes));
  const auto* env = wire_v1_1::GetEnvelope(bytes.data());
  EXPECT_EQ(env->payload_as_MatchSet(), nullptr);
  EXPECT_EQ(env->payload_as_Frame(), nullptr);
  EXPECT_EQ(static_cast<int>(env->payload_type()), 3);
  // The new decoder reads it back whole, and refuses it as a MatchSet.
  SessionStatusData back;
  ASSERT_TRUE(DecodeSessionStatus(bytes.data(), bytes.size(), &back).ok());
  EXPECT_EQ(back.session, "take-7");
  EXPECT_EQ(back.state, wire::SessionState::Dropped);
  EXPECT_EQ(back.reason, "unmappable_skeleton");
  EXPECT_EQ(back.detail, st.detail);
  MatchSetData ms;
  Status s = DecodeMatchSet(bytes.data(), bytes.size(), &ms);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.ToString().find("not a MatchSet"), std::string::npos);
}

// What a service publishes in a row: MatchSets with status and recognition
// events between them. The old client verifies every message, reads each
// MatchSet whole and sees no MatchSet (nor Frame) in the others; the new
// decoders read every one back.
TEST(WireCompatTest, OldClientDecodesAStreamWithRecognitions) {
  WireEncoder enc;
  std::vector<std::string> stream;
  MatchSetData set;
  set.session = "s";
  set.window_first_seq = 100;
  set.window_frames = 60;
  set.matches = {{"squat_1.amc", 0, 90, 0.5f, 0.9f, "squat", 120.0f}};
  SessionStatusData st;
  st.session = "s";
  RecognitionData started;
  started.session = "s";
  started.label = "squat";
  started.motion = "squat_1.amc";
  started.confidence = 0.9f;
  started.first_seq = 100;
  started.last_seq = 160;
  RecognitionData ended = started;
  ended.state = wire::RecognitionState::Ended;
  ended.last_seq = 400;
  set.seq = 130;
  stream.emplace_back(enc.EncodeMatchSet(set));
  stream.emplace_back(enc.EncodeSessionStatus(st));
  set.seq = 160;
  stream.emplace_back(enc.EncodeMatchSet(set));
  stream.emplace_back(enc.EncodeRecognition(started));
  set.seq = 430;
  set.matches.clear();  // "nothing close"
  stream.emplace_back(enc.EncodeMatchSet(set));
  stream.emplace_back(enc.EncodeRecognition(ended));
  const std::vector<int> kind = {1, 2, 1, 3, 1, 3};  // MatchSet, status, event
  std::vector<uint64_t> old_seqs;
  for (size_t i = 0; i < stream.size(); ++i) {
    const std::string& bytes = stream[i];
    ASSERT_TRUE(OldVerifies(bytes)) << i;
    const auto* env = wire_v1_1::GetEnvelope(bytes.data());
    EXPECT_EQ(env->payload_as_Frame(), nullptr) << i;
    const wire_v1_1::MatchSet* m = env->payload_as_MatchSet();
    EXPECT_EQ(m != nullptr, kind[i] == 1) << i;
    if (m != nullptr) {
      old_seqs.push_back(m->seq());
      EXPECT_EQ(m->window_first_seq(), 100u);
      EXPECT_EQ(m->window_frames(), 60u);
    } else {
      // SessionStatus is member 3, Recognition member 4 of the new union.
      EXPECT_EQ(static_cast<int>(env->payload_type()), kind[i] == 2 ? 3 : 4);
    }
  }
  EXPECT_EQ(old_seqs, (std::vector<uint64_t>{130, 160, 430}));
  RecognitionData back;
  ASSERT_TRUE(
      DecodeRecognition(stream[3].data(), stream[3].size(), &back).ok());
  EXPECT_EQ(back.session, "s");
  EXPECT_EQ(back.label, "squat");
  EXPECT_EQ(back.motion, "squat_1.amc");
  EXPECT_EQ(back.confidence, 0.9f);
  EXPECT_EQ(back.first_seq, 100u);
  EXPECT_EQ(back.last_seq, 160u);
  EXPECT_EQ(back.state, wire::RecognitionState::Started);
  ASSERT_TRUE(
      DecodeRecognition(stream[5].data(), stream[5].size(), &back).ok());
  EXPECT_EQ(back.state, wire::RecognitionState::Ended);
  EXPECT_EQ(back.last_seq, 400u);
  MatchSetData ms;
  EXPECT_FALSE(DecodeMatchSet(stream[3].data(), stream[3].size(), &ms).ok());
  EXPECT_FALSE(
      DecodeRecognition(stream[0].data(), stream[0].size(), &back).ok());
  ASSERT_TRUE(DecodeMatchSet(stream[4].data(), stream[4].size(), &ms).ok());
  EXPECT_TRUE(ms.matches.empty());
}

TEST(WireCompatTest, NewServiceDecodesOldClientsFrames) {
  flatbuffers::FlatBufferBuilder fbb;
  std::vector<flatbuffers::Offset<flatbuffers::String>> names = {
      fbb.CreateString("Hips"), fbb.CreateString("Spine")};
  std::vector<int16_t> parents = {-1, 0};
  auto skel = wire_v1_1::CreateSkeleton(fbb, fbb.CreateVector(names),
                                        fbb.CreateVector(parents));
  const std::vector<float> pos = {0, 1, 0, 0, 1.2f, 0};
  auto f = wire_v1_1::CreateFrame(fbb, fbb.CreateString("old"), 5, 6, 30.0f,
                                  skel, fbb.CreateVector(pos));
  wire_v1_1::FinishEnvelopeBuffer(
      fbb,
      wire_v1_1::CreateEnvelope(fbb, wire_v1_1::Payload::Frame, f.Union()));
  FrameView v;
  ASSERT_TRUE(DecodeFrame(fbb.GetBufferPointer(), fbb.GetSize(), &v).ok());
  EXPECT_EQ(v.session, "old");
  EXPECT_EQ(v.seq, 5u);
  EXPECT_EQ(v.num_positions, 6u);
  ASSERT_NE(v.skeleton, nullptr);
  EXPECT_EQ(v.skeleton->joint_names()->size(), 2u);
}

}  // namespace
}  // namespace kinematch
