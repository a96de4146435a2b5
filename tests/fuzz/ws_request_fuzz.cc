// tests/fuzz/ws_request_fuzz.cc: libFuzzer harness for the WebSocket's JSON
// messages (tools/cli/ws_request.h), as `serve --http`'s /ws reads them.
//
// Input: one text message. ParseWsRequest must accept it or say why (a
// non-empty reason), never throw or crash, and give the answer of
// ParseWsRequestReference (the same reason, or the same request). An
// accepted frame is encoded as
// the gateway does (WireEncoder) and must decode back (DecodeFrame) to the
// same session, seq and number of positions, with a skeleton exactly when
// the message had one.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "adapters/wire/wire_codec.h"
#include "tests/fuzz/fuzz_check.h"
#include "tools/cli/ws_request.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static kinematch::tools::WsRequest request;  // reused, as the gateway does
  static kinematch::WireEncoder encoder;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::string why = kinematch::tools::ParseWsRequest(text, &request);
  // The fast path agrees with the document-based reference.
  static kinematch::tools::WsRequest reference;
  KINEMATCH_FUZZ_CHECK(
      why == kinematch::tools::ParseWsRequestReference(text, &reference));
  if (!why.empty()) return 0;
  KINEMATCH_FUZZ_CHECK(request.kind == reference.kind);
  KINEMATCH_FUZZ_CHECK(request.session == reference.session);
  if (request.kind == kinematch::tools::WsRequest::Kind::kFrame) {
    KINEMATCH_FUZZ_CHECK(request.seq == reference.seq);
    KINEMATCH_FUZZ_CHECK(request.positions.size() ==
                         reference.positions.size());
    KINEMATCH_FUZZ_CHECK(request.has_skeleton == reference.has_skeleton);
  }
  if (request.kind != kinematch::tools::WsRequest::Kind::kFrame) {
    KINEMATCH_FUZZ_CHECK(request.session.size() <= kinematch::kMaxSessionName);
    return 0;
  }
  const std::string_view wire = encoder.EncodeFrame(request.frame());
  kinematch::FrameView f;
  KINEMATCH_FUZZ_CHECK(
      kinematch::DecodeFrame(wire.data(), wire.size(), &f).ok());
  KINEMATCH_FUZZ_CHECK(f.session == request.session);
  KINEMATCH_FUZZ_CHECK(f.seq == request.seq);
  KINEMATCH_FUZZ_CHECK(f.num_positions == request.positions.size());
  KINEMATCH_FUZZ_CHECK((f.skeleton != nullptr) == request.has_skeleton);
  return 0;
}
