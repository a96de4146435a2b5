// tools/cli/wire_json.cc
#include "tools/cli/wire_json.h"

namespace kinematch::tools {

Json MatchSetJson(const MatchSetData& set) {
  Json matches = Json::array();
  for (const MatchData& m : set.matches) {
    matches.push_back(
        {{"motion", m.motion},
         {"start", m.start_frame},
         {"end", m.end_frame},
         {"distance", JsonNumber(m.distance)},
         // v1.3 fields: unknown confidence (-1) as null, an
         // unsent rate (0) as null
         {"confidence",
          m.confidence >= 0 ? JsonFixed(m.confidence, 4) : Json(nullptr)},
         {"label", m.label},
         {"fps", m.fps > 0 ? JsonNumber(m.fps) : Json(nullptr)}});
  }
  return {{"session", set.session},
          {"seq", set.seq},
          {"capture_time_us", set.capture_time_us},
          {"window_first_seq", set.window_first_seq},
          {"window_frames", set.window_frames},
          {"reason", wire::EnumNameMatchReason(set.reason)},
          {"matches", std::move(matches)}};
}

namespace {

// A SessionStatus's or a Recognition's JSON: what it is, its session and its
// state's name, then the message's own `fields` in their order.
Json SessionMessageJson(const char* type, const std::string& session,
                        const char* state, const Json& fields) {
  Json j = {{"type", type}, {"session", session}, {"state", state}};
  j.update(fields);
  return j;
}

}  // namespace

Json SessionStatusJson(const SessionStatusData& s) {
  return SessionMessageJson("status", s.session, SessionStateName(s.state),
                            {{"reason", s.reason},
                             {"detail", s.detail},
                             {"seq", s.seq},
                             {"frames_accepted", s.frames_accepted},
                             {"frames_dropped", s.frames_dropped},
                             {"suppressed", s.suppressed}});
}

Json RecognitionJson(const RecognitionData& e) {
  return SessionMessageJson(
      "event", e.session, RecognitionStateName(e.state),
      {{"label", e.label},
       {"motion", e.motion},
       {"confidence",
        e.confidence >= 0 ? JsonFixed(e.confidence, 4) : Json(nullptr)},
       {"first_seq", e.first_seq},
       {"last_seq", e.last_seq}});
}

namespace {

// Appends what JsonDump writes for the scalar `v`, with one nlohmann
// serializer per thread (JsonDump makes one per call, and with it a
// 512-byte indentation buffer).
void Put(const Json& v, std::string* out) {
  struct Writer {
    std::string text;
    nlohmann::detail::serializer<Json> serializer{
        nlohmann::detail::output_adapter<char, std::string>(text), ' ',
        Json::error_handler_t::replace};
  };
  thread_local Writer w;
  w.text.clear();
  w.serializer.dump(v, /*pretty_print=*/false, /*ensure_ascii=*/false,
                    /*indent_step=*/0);
  *out += w.text;
}

// Appends ,"key": (no comma for the first of an object).
void Key(std::string_view key, bool first, std::string* out) {
  if (!first) out->push_back(',');
  out->push_back('"');
  out->append(key.data(), key.size());
  out->append("\":", 2);
}

// Appends ,"key":v (no comma for the first of an object).
void Field(std::string_view key, const Json& v, bool first, std::string* out) {
  Key(key, first, out);
  Put(v, out);
}

}  // namespace

void AppendMatchSetJson(const MatchSetData& set, std::string* out) {
  // The text of JsonDump(MatchSetJson(set)), written as it goes (no
  // document: a MatchSet goes out to WebSocket clients on the service's
  // worker thread, once per subscribed MatchSet).
  out->push_back('{');
  Field("session", set.session, true, out);
  Field("seq", set.seq, false, out);
  Field("capture_time_us", set.capture_time_us, false, out);
  Field("window_first_seq", set.window_first_seq, false, out);
  Field("window_frames", set.window_frames, false, out);
  Field("reason", wire::EnumNameMatchReason(set.reason), false, out);
  Key("matches", false, out);
  out->push_back('[');
  bool first = true;
  for (const MatchData& m : set.matches) {
    if (!first) out->push_back(',');
    first = false;
    out->push_back('{');
    Field("motion", m.motion, true, out);
    Field("start", m.start_frame, false, out);
    Field("end", m.end_frame, false, out);
    Field("distance", JsonNumber(m.distance), false, out);
    Field("confidence",
          m.confidence >= 0 ? JsonFixed(m.confidence, 4) : Json(nullptr), false,
          out);
    Field("label", m.label, false, out);
    Field("fps", m.fps > 0 ? JsonNumber(m.fps) : Json(nullptr), false, out);
    out->push_back('}');
  }
  out->append("]}", 2);
}

bool WireMessageJson(std::string_view payload, std::string* json,
                     std::string* session) {
  const wire::Envelope* env = nullptr;
  if (!VerifyEnvelope(payload.data(), payload.size(), &env).ok()) return false;
  switch (env->payload_type()) {
    case wire::Payload::MatchSet: {
      MatchSetData set;
      if (!DecodeMatchSet(payload.data(), payload.size(), &set).ok()) break;
      json->clear();
      AppendMatchSetJson(set, json);
      *session = set.session;
      return true;
    }
    case wire::Payload::SessionStatus: {
      SessionStatusData st;
      if (!DecodeSessionStatus(payload.data(), payload.size(), &st).ok()) {
        break;
      }
      *json = JsonDump(SessionStatusJson(st));
      *session = st.session;
      return true;
    }
    case wire::Payload::Recognition: {
      RecognitionData ev;
      if (!DecodeRecognition(payload.data(), payload.size(), &ev).ok()) break;
      *json = JsonDump(RecognitionJson(ev));
      *session = ev.session;
      return true;
    }
    default:
      break;
  }
  return false;
}

}  // namespace kinematch::tools
