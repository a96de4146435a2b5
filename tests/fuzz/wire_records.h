// tests/fuzz/wire_records.h: the input format of wire_session_fuzz, shared
// with the seed generator.
//
// An input is a sequence of records, each
//   u8  op       bits 0-1: the topic (kTopics), bits 2-7: how far the
//                service clock moves before this message, in 50 ms steps
//   u16 length   little-endian, payload bytes (cut at the input's end)
//   ...          the payload: what a client put in the message's 2nd part
// so one input is a whole conversation of up to four topics (three
// sessions, one foreign topic), over seconds of service time.
#ifndef KINEMATCH_TESTS_FUZZ_WIRE_RECORDS_H_
#define KINEMATCH_TESTS_FUZZ_WIRE_RECORDS_H_

#include <cstdint>
#include <string>
#include <string_view>

namespace kinematch::fuzz {

inline constexpr const char* kTopics[4] = {"frame.a", "frame.b", "frame.c",
                                           "match.a"};
inline constexpr int64_t kClockStepUs = 50000;

inline void AppendRecord(int topic, int clock_steps, std::string_view payload,
                         std::string* out) {
  out->push_back(static_cast<char>((topic & 3) | ((clock_steps & 63) << 2)));
  const uint16_t n = static_cast<uint16_t>(payload.size());
  out->push_back(static_cast<char>(n & 0xff));
  out->push_back(static_cast<char>(n >> 8));
  out->append(payload.substr(0, n));
}

}  // namespace kinematch::fuzz

#endif  // KINEMATCH_TESTS_FUZZ_WIRE_RECORDS_H_
