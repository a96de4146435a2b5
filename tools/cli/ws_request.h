// tools/cli/ws_request.h: one text message of a WebSocket client of
// `serve --http` (docs/wire.md "JSON over WebSocket"), parsed and checked:
// a pure function, shared by the gateway (tools/cli/ws_gateway.h), its
// tests and its fuzzer (tests/fuzz/ws_request_fuzz.cc).
//
// Checked here: JSON that parses, nested at most kMaxWsJsonDepth deep, an
// object with a known "type" and "session" a string (at most
// kMaxSessionName bytes for a subscription); a frame's "seq" an unsigned
// integer, "fps" a number, "capture_time_us" (optional) an unsigned
// integer, "positions" an array of numbers, "skeleton" (optional) an object
// with "joints" (strings) and "parents" (integers in [-1, 32767]). What the
// service checks on every frame (counts that agree, parents before their
// children, finite values, session names) it checks here too, as for
// ZeroMQ clients: that is its job.
//
// Thread safety: a plain function.

#ifndef KINEMATCH_TOOLS_CLI_WS_REQUEST_H_
#define KINEMATCH_TOOLS_CLI_WS_REQUEST_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "core/motion.h"

namespace kinematch::tools {

inline constexpr int kMaxWsJsonDepth = 8;  // a frame needs 2

struct WsRequest {
  enum class Kind { kFrame, kSubscribe, kUnsubscribe };
  Kind kind = Kind::kFrame;
  std::string session;  // a frame's session, or a subscription prefix
  uint64_t seq = 0;
  uint64_t capture_time_us = 0;
  float fps = 0;
  std::vector<float> positions;
  bool has_skeleton = false;
  Skeleton skeleton;  // names and parents only

  // The frame to encode (views into this request: valid while it lives).
  FrameData frame() const;
};

// "" when `text` is a request (then in *out, whose buffers are reused), else
// why not, in a sentence naming the field ("\"seq\" must be an unsigned
// integer"). Never throws.
std::string ParseWsRequest(std::string_view text, WsRequest* out);

// The same answer as ParseWsRequest, always through a parsed document
// (nlohmann::ordered_json): the reference that its one-pass fast path for
// plain frames (no document built) is tested against.
std::string ParseWsRequestReference(std::string_view text, WsRequest* out);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_WS_REQUEST_H_
