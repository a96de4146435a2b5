// tools/cli/wire_json.h: the JSON of the service's messages, one object
// each: what `watch --json` prints, one a line, and what `serve --http`'s
// WebSocket (tools/cli/ws_gateway.h) sends, one a message. docs/wire.md
// "JSON" lists the fields.
//
//   MatchSet       {"session", "seq", "capture_time_us", "window_first_seq",
//                   "window_frames", "reason", "matches": [{"motion",
//                   "start", "end", "distance", "confidence", "label",
//                   "fps"}, ...]}  (no "type": a MatchSet is the default)
//   SessionStatus  {"type": "status", "session", "state", "reason",
//                   "detail", "seq", "frames_accepted", "frames_dropped",
//                   "suppressed"}
//   Recognition    {"type": "event", "session", "state", "label", "motion",
//                   "confidence", "first_seq", "last_seq"}
//
// Thread safety: plain functions.

#ifndef KINEMATCH_TOOLS_CLI_WIRE_JSON_H_
#define KINEMATCH_TOOLS_CLI_WIRE_JSON_H_

#include <string>
#include <string_view>

#include "adapters/wire/wire_codec.h"
#include "tools/cli/json.h"

namespace kinematch::tools {

Json MatchSetJson(const MatchSetData& set);
Json SessionStatusJson(const SessionStatusData& status);
Json RecognitionJson(const RecognitionData& event);

// Appends exactly JsonDump(MatchSetJson(set)), without building the
// document (a few times faster; what WireMessageJson writes).
void AppendMatchSetJson(const MatchSetData& set, std::string* out);

// One wire message (a KMW1 Envelope: MatchSet, SessionStatus or
// Recognition) as one line of JSON; false when it does not decode or is
// another type (*session: its session, for routing).
bool WireMessageJson(std::string_view payload, std::string* json,
                     std::string* session);

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_WIRE_JSON_H_
