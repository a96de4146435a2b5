// tests/adapters/wire/wire_codec_test.cc: round trips and damaged buffers.
#include "adapters/wire/wire_codec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace kinematch {
namespace {

Skeleton ThreeJoints() {
  Skeleton s;
  s.names = {"Hips", "Spine", "Head"};
  s.parents = {-1, 0, 1};
  s.offsets.assign(3, Eigen::Vector3f::Zero());
  return s;
}

TEST(WireCodec, FrameRoundTripsWithSkeleton) {
  const Skeleton skel = ThreeJoints();
  const float pos[9] = {0, 1, 0, 0, 1.2f, 0, 0, 1.6f, 0.1f};
  FrameData in;
  in.session = "actor-1";
  in.seq = 42;
  in.capture_time_us = 123456789;
  in.fps = 120;
  in.skeleton = &skel;
  in.positions = pos;
  in.num_positions = 9;
  WireEncoder enc;
  const std::string bytes(enc.EncodeFrame(in));
  FrameView out;
  ASSERT_TRUE(DecodeFrame(bytes.data(), bytes.size(), &out).ok());
  EXPECT_EQ(out.session, "actor-1");
  EXPECT_EQ(out.seq, 42u);
  EXPECT_EQ(out.capture_time_us, 123456789u);
  EXPECT_EQ(out.fps, 120.0f);
  ASSERT_EQ(out.num_positions, 9u);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(out.positions[i], pos[i]);
  ASSERT_NE(out.skeleton, nullptr);
  Skeleton back;
  ASSERT_TRUE(SkeletonFromWire(*out.skeleton, &back).ok());
  EXPECT_EQ(back.names, skel.names);
  EXPECT_EQ(back.parents, skel.parents);
  EXPECT_TRUE(SameSkeleton(*out.skeleton, skel));
  back.names[2] = "Neck";
  EXPECT_FALSE(SameSkeleton(*out.skeleton, back));
}

TEST(WireCodec, MisalignedBuffersDecodeTheSame) {
  // ZeroMQ's zero-copy receive gives message data at any address: every
  // offset 0-7 into a buffer must decode to the same values.
  const float pos[6] = {0.5f, 1, -2, 3.25f, 4, 5};
  FrameData in;
  in.session = "misaligned";
  in.seq = 7;
  in.fps = 60;
  in.positions = pos;
  in.num_positions = 6;
  WireEncoder enc;
  const std::string bytes(enc.EncodeFrame(in));
  std::vector<uint64_t> storage(bytes.size() / 8 + 2);
  for (size_t offset = 0; offset < 8; ++offset) {
    SCOPED_TRACE(offset);
    char* at = reinterpret_cast<char*>(storage.data()) + offset;
    std::memcpy(at, bytes.data(), bytes.size());
    FrameView out;
    ASSERT_TRUE(DecodeFrame(at, bytes.size(), &out).ok());
    EXPECT_EQ(out.session, "misaligned");
    EXPECT_EQ(out.seq, 7u);
    ASSERT_EQ(out.num_positions, 6u);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(out.positions[i], pos[i]);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(out.positions) % alignof(float), 0u);
  }
}

TEST(WireCodec, FrameWithoutSkeletonHasNone) {
  const float pos[3] = {1, 2, 3};
  FrameData in;
  in.session = "s";
  in.positions = pos;
  in.num_positions = 3;
  WireEncoder enc;
  std::string_view bytes = enc.EncodeFrame(in);
  FrameView out;
  ASSERT_TRUE(DecodeFrame(bytes.data(), bytes.size(), &out).ok());
  EXPECT_EQ(out.skeleton, nullptr);
}

TEST(WireCodec, MatchSetRoundTrips) {
  MatchSetData in;
  in.session = "vr";
  in.seq = 7;
  in.capture_time_us = 99;
  in.window_first_seq = 3;
  in.reason = wire::MatchReason::IntervalClosed;
  in.window_frames = 480;
  in.matches = {{"walk.bvh", 10, 130, 0.5f}, {"run.bvh", 0, 90, 0.75f}};
  WireEncoder enc;
  const std::string bytes(enc.EncodeMatchSet(in));
  MatchSetData out;
  ASSERT_TRUE(DecodeMatchSet(bytes.data(), bytes.size(), &out).ok());
  EXPECT_EQ(out.session, "vr");
  EXPECT_EQ(out.seq, 7u);
  EXPECT_EQ(out.capture_time_us, 99u);
  EXPECT_EQ(out.window_first_seq, 3u);
  EXPECT_EQ(out.reason, wire::MatchReason::IntervalClosed);
  EXPECT_EQ(out.window_frames, 480u);
  ASSERT_EQ(out.matches.size(), 2u);
  EXPECT_EQ(out.matches[0].motion, "walk.bvh");
  EXPECT_EQ(out.matches[0].start_frame, 10u);
  EXPECT_EQ(out.matches[0].end_frame, 130u);
  EXPECT_EQ(out.matches[1].distance, 0.75f);
  // A MatchSet is not a Frame.
  FrameView f;
  EXPECT_EQ(DecodeFrame(bytes.data(), bytes.size(), &f).code(),
            Status::Code::kCorruption);
}

// Each decoder takes its own payload only, and says which one it wanted.
TEST(WireCodec, EachDecoderRefusesTheOtherPayloadsNamingItsOwn) {
  WireEncoder enc;
  SessionStatusData status;
  status.session = "s";
  const std::string status_bytes(enc.EncodeSessionStatus(status));
  RecognitionData event;
  event.session = "s";
  const std::string event_bytes(enc.EncodeRecognition(event));
  FrameView frame;
  MatchSetData set;
  SessionStatusData status_out;
  RecognitionData event_out;
  const Status as_frame =
      DecodeFrame(status_bytes.data(), status_bytes.size(), &frame);
  const Status as_set =
      DecodeMatchSet(event_bytes.data(), event_bytes.size(), &set);
  const Status as_status =
      DecodeSessionStatus(event_bytes.data(), event_bytes.size(), &status_out);
  const Status as_event =
      DecodeRecognition(status_bytes.data(), status_bytes.size(), &event_out);
  const std::string n = std::to_string(status_bytes.size());
  const std::string e = std::to_string(event_bytes.size());
  EXPECT_EQ(as_frame.message(),
            "wire message (" + n + " bytes): payload is not a Frame");
  EXPECT_EQ(as_set.message(),
            "wire message (" + e + " bytes): payload is not a MatchSet");
  EXPECT_EQ(as_status.message(),
            "wire message (" + e + " bytes): payload is not a SessionStatus");
  EXPECT_EQ(as_event.message(),
            "wire message (" + n + " bytes): payload is not a Recognition");
  for (const Status& st : {as_frame, as_set, as_status, as_event}) {
    EXPECT_EQ(st.code(), Status::Code::kCorruption);
  }
  // Their own payloads decode.
  EXPECT_TRUE(
      DecodeSessionStatus(status_bytes.data(), status_bytes.size(), &status_out)
          .ok());
  EXPECT_TRUE(
      DecodeRecognition(event_bytes.data(), event_bytes.size(), &event_out)
          .ok());
}

TEST(WireCodec, EncoderIsReusable) {
  WireEncoder enc;
  const float pos[3] = {1, 2, 3};
  FrameData in;
  in.positions = pos;
  in.num_positions = 3;
  for (uint64_t i = 1; i < 100; ++i) {
    in.seq = i;
    std::string_view b = enc.EncodeFrame(in);
    FrameView out;
    ASSERT_TRUE(DecodeFrame(b.data(), b.size(), &out).ok());
    EXPECT_EQ(out.seq, i);
  }
}

TEST(WireCodec, TopicsNameTheSession) {
  EXPECT_EQ(FrameTopic("a"), "frame.a");
  EXPECT_EQ(MatchTopic("a"), "match.a");
  std::string_view s;
  EXPECT_TRUE(ParseFrameTopic("frame.actor", &s));
  EXPECT_EQ(s, "actor");
  EXPECT_FALSE(ParseFrameTopic("frame.", &s));
  EXPECT_FALSE(ParseFrameTopic("match.actor", &s));
  EXPECT_FALSE(ParseFrameTopic("frames", &s));
  EXPECT_FALSE(ParseFrameTopic("frame." + std::string(200, 'x'), &s));
}

TEST(WireCodec, EmptyAndShortBuffersAreCorruption) {
  FrameView f;
  EXPECT_EQ(DecodeFrame(nullptr, 0, &f).code(), Status::Code::kCorruption);
  const char junk[4] = {1, 2, 3, 4};
  EXPECT_EQ(DecodeFrame(junk, sizeof(junk), &f).code(),
            Status::Code::kCorruption);
}

TEST(WireCodec, WrongIdentifierIsCorruption) {
  const float pos[3] = {1, 2, 3};
  FrameData in;
  in.positions = pos;
  in.num_positions = 3;
  WireEncoder enc;
  std::string bytes(enc.EncodeFrame(in));
  bytes[4] = 'X';  // identifier lives at bytes 4..7
  FrameView f;
  Status st = DecodeFrame(bytes.data(), bytes.size(), &f);
  EXPECT_EQ(st.code(), Status::Code::kCorruption);
  EXPECT_NE(st.message().find("KMW1"), std::string::npos);
}

// Every truncation (but of trailing padding) is reported; a single-byte flip
// either decodes (a flip in a value) or is reported; none crashes or reads out
// of bounds.
TEST(WireCodec, TruncatedAndFlippedBuffersNeverCrash) {
  const Skeleton skel = ThreeJoints();
  const float pos[9] = {0, 1, 0, 0, 1.2f, 0, 0, 1.6f, 0.1f};
  FrameData in;
  in.session = "actor";
  in.seq = 1;
  in.fps = 30;
  in.skeleton = &skel;
  in.positions = pos;
  in.num_positions = 9;
  WireEncoder enc;
  const std::string good(enc.EncodeFrame(in));
  int rejected = 0;
  for (size_t n = 0; n < good.size(); ++n) {
    std::string cut = good.substr(0, n);
    FrameView f;
    if (!DecodeFrame(cut.data(), cut.size(), &f).ok()) {
      ++rejected;
    } else {
      // Only trailing alignment padding may go missing unnoticed.
      EXPECT_GE(n + 8, good.size());
      EXPECT_LE(reinterpret_cast<const char*>(f.positions + f.num_positions),
                cut.data() + cut.size());
    }
  }
  EXPECT_GE(rejected, static_cast<int>(good.size()) - 8);
  for (size_t i = 0; i < good.size(); ++i) {
    for (int bit : {0x01, 0x80, 0xff}) {
      std::string bad = good;
      bad[i] = static_cast<char>(bad[i] ^ bit);
      FrameView f;
      if (DecodeFrame(bad.data(), bad.size(), &f).ok()) {
        // Whatever decoded stays inside the buffer.
        const char* lo = bad.data();
        const char* hi = bad.data() + bad.size();
        const char* p = reinterpret_cast<const char*>(f.positions);
        EXPECT_TRUE(p >= lo && p + f.num_positions * 4 <= hi);
        if (f.skeleton) {
          Skeleton s;
          (void)SkeletonFromWire(*f.skeleton, &s);
        }
      }
    }
  }
}

TEST(WireCodec, SkeletonWithBadParentsIsCorruption) {
  Skeleton skel = ThreeJoints();
  skel.parents = {-1, 2, 1};  // parent after child
  const float pos[9] = {};
  FrameData in;
  in.skeleton = &skel;
  in.positions = pos;
  in.num_positions = 9;
  WireEncoder enc;
  std::string_view b = enc.EncodeFrame(in);
  FrameView f;
  ASSERT_TRUE(DecodeFrame(b.data(), b.size(), &f).ok());
  Skeleton out;
  EXPECT_EQ(SkeletonFromWire(*f.skeleton, &out).code(),
            Status::Code::kCorruption);
}

}  // namespace
}  // namespace kinematch
