// tests/fuzz/wire_session_fuzz.cc: libFuzzer harness for the wire decoder
// and the session manager.
//
// Input: records of wire_records.h, each one received [topic][payload]
// message. Every payload goes through DecodeFrame and DecodeMatchSet (which
// must verify it or say why), then into a SessionManager with a small
// options set (1 s window, 1 s idle timeout, two sessions at most, logging
// on into a logger without sinks so the messages are still formatted), as
// the service's ingest thread does, with DropIdle after each message. The
// manager must count every message exactly once (accepted or one drop
// reason) and never hold more sessions than allowed.
#include <spdlog/spdlog.h>

#include <cstddef>
#include <cstdint>
#include <memory>

#include "adapters/wire/wire_codec.h"
#include "stream/session_manager.h"
#include "tests/fuzz/fuzz_check.h"
#include "tests/fuzz/wire_records.h"

namespace {

kinematch::SessionManagerOptions Options() {
  kinematch::SessionManagerOptions o;
  o.analyzer.window_seconds = 1.0;
  o.idle_timeout_seconds = 1.0;
  o.max_sessions = 2;
  o.log = true;
  return o;
}

void CheckFrame(const kinematch::FrameView& f) {
  KINEMATCH_FUZZ_CHECK(f.num_positions == 0 || f.positions != nullptr);
  KINEMATCH_FUZZ_CHECK(f.session.size() < (1u << 20));
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // Formatting still runs (the level passes), the output goes nowhere.
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("fuzz"));
  spdlog::set_level(spdlog::level::info);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace kinematch;
  SessionManager manager(Options());
  int64_t now_us = 0;
  uint64_t messages = 0;
  size_t at = 0;
  while (at + 3 <= size) {
    const uint8_t op = data[at];
    const size_t n =
        std::min<size_t>(data[at + 1] | (data[at + 2] << 8), size - at - 3);
    const uint8_t* payload = data + at + 3;
    at += 3 + n;
    now_us += (op >> 2) * fuzz::kClockStepUs;

    FrameView frame;
    Status st = DecodeFrame(payload, n, &frame);
    if (st.ok()) {
      CheckFrame(frame);
    } else {
      fuzz::CheckError(st);
    }
    MatchSetData set;
    st = DecodeMatchSet(payload, n, &set);
    if (!st.ok()) fuzz::CheckError(st);

    IngestResult r =
        manager.OnMessage(fuzz::kTopics[op & 3], payload, n, now_us);
    ++messages;
    if (r.session != nullptr) {
      KINEMATCH_FUZZ_CHECK(r.intervals_closed >= 0);
      KINEMATCH_FUZZ_CHECK(manager.Find(r.session->name).get() == r.session);
    }
    KINEMATCH_FUZZ_CHECK(manager.num_sessions() <= 2);
    const SessionCounters& c = manager.counters();
    KINEMATCH_FUZZ_CHECK(c.messages == messages);
    // Every message is accepted, dropped, or (a Frame with no positions) a
    // status request: exactly one of them.
    KINEMATCH_FUZZ_CHECK(
        c.frames_accepted + c.dropped_total() + c.status_requests == messages);
    manager.DropIdle(now_us);
  }
  return 0;
}
