// tools/commands/watch.cc: `kinematch watch`, a minimal match client.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <memory>

#include "adapters/index_file.h"
#include "adapters/wire/wire_codec.h"
#include "core/escape.h"
#include "stream/frame_subscriber.h"
#include "tools/cli/client.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/json.h"
#include "tools/cli/wire_json.h"
#include "tools/commands/commands.h"
#include "tools/viewer/live_view.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }

// The text lines print what a service (or anyone who can publish to it)
// sent: escaped (core/escape.h), so that no ESC, BEL, CR or LF of a session
// name, motion or detail reaches the terminal, and cut.
std::string Shown(const std::string& s, size_t max_bytes = 256) {
  return EscapeText(s, max_bytes);
}

void PrintStatus(const SessionStatusData& s, bool json) {
  if (json) {
    std::printf("%s\n", JsonDump(SessionStatusJson(s)).c_str());
  } else {
    std::printf("%s status: %s (%s)%s%s", Shown(s.session).c_str(),
                SessionStateName(s.state), Shown(s.reason).c_str(),
                s.detail.empty() ? "" : ": ", Shown(s.detail, 2048).c_str());
    if (s.suppressed > 0) std::printf(" [+%u more]", s.suppressed);
    std::printf("\n");
  }
  std::fflush(stdout);
}
// A Recognition (v1.4, topic event.<session>): a motion started or ended.
void PrintEvent(const RecognitionData& e, bool json) {
  if (json) {
    std::printf("%s\n", JsonDump(RecognitionJson(e)).c_str());
  } else {
    std::printf("%s event: %s %s (frames %llu-%llu", Shown(e.session).c_str(),
                Shown(e.label).c_str(), RecognitionStateName(e.state),
                static_cast<unsigned long long>(e.first_seq),
                static_cast<unsigned long long>(e.last_seq));
    if (e.confidence >= 0) std::printf(", conf %.2f", e.confidence);
    std::printf(", %s)\n", Shown(e.motion).c_str());
  }
  std::fflush(stdout);
}

// MatchSet lines: JSON, or one line of text.
void PrintMatchSet(const MatchSetData& set, bool json) {
  if (json) {
    std::printf("%s\n", JsonDump(MatchSetJson(set)).c_str());
  } else {
    std::printf(
        "%s seq %llu (frames %llu-%llu, %s):", Shown(set.session).c_str(),
        static_cast<unsigned long long>(set.seq),
        static_cast<unsigned long long>(set.window_first_seq),
        static_cast<unsigned long long>(set.seq),
        wire::EnumNameMatchReason(set.reason));
    for (size_t i = 0; i < set.matches.size(); ++i) {
      const MatchData& m = set.matches[i];
      std::printf("%s %s [%u,%u) %.4g", i ? "," : "", Shown(m.motion).c_str(),
                  m.start_frame, m.end_frame, m.distance);
      if (m.confidence >= 0) std::printf(" conf %.2f", m.confidence);
    }
    // No match at all, or none at --min-confidence (docs/wire.md).
    if (set.matches.empty()) std::printf(" nothing close");
    std::printf("\n");
  }
  std::fflush(stdout);
}

struct WatchFlags {
  std::string from, session;
  bool json = false, bind = false;
  int count = 0;
  double timeout = 0;
  std::string http, frames_from, index;
  CurveClientFlags curve;

  void Register(Flags* flags) {
    flags->AddString("from", &from,
                     "match endpoint, e.g. tcp://127.0.0.1:5556");
    flags->AddString("session", &session, "only this session");
    flags->AddBool("json", &json, "one JSON object per line");
    flags->AddBool("bind", &bind, "bind instead of connect");
    flags->AddInt("count", &count, "exit after this many MatchSets (0: never)");
    flags->AddDouble(
        "timeout", &timeout,
        "exit after this many seconds without a MatchSet (0: never)");
    flags->AddString(
        "http", &http,
        "serve a live page on 127.0.0.1:PORT (Server-Sent Events)");
    flags->AddString("frames", &frames_from,
                     "also subscribe to this frame endpoint (live skeletons)");
    flags->AddString(
        "index", &index,
        "index the service uses (live page: match poses, timelines)");
    curve.Register(flags);
  }
  // A usage message, or "" when the flags go together.
  std::string Check() const {
    if (from.empty()) return "--from is required";
    if (std::string e = curve.Check(); !e.empty()) return e;
    if (std::string e = EndpointError("from", from); !e.empty()) return e;
    if (!frames_from.empty()) return EndpointError("frames", frames_from);
    return "";
  }
};

// --http: loads --index (if any) into *db and starts the live page.
Status StartLive(const WatchFlags& wf, std::unique_ptr<Database>* db,
                 LiveView* live) {
  if (wf.http.empty()) return Status::Ok();
  if (!wf.index.empty()) {
    StatusOr<std::unique_ptr<Database>> loaded = LoadIndex(wf.index);
    if (!loaded.ok()) return loaded.status();
    *db = std::move(loaded.value());
  }
  if (Status st = live->Start(wf.http, db->get(), DefaultDataRoot());
      !st.ok()) {
    return st;
  }
  std::fprintf(stderr, "live page on http://127.0.0.1:%d/\n", live->port());
  return Status::Ok();
}

// Opens the match/status subscription and, with --frames, the frame one.
Status OpenSubscribers(const WatchFlags& wf, MatchSubscriber* sub,
                       MatchSubscriber* frames) {
  if (!wf.frames_from.empty()) {
    SubscriberOptions fo;
    fo.endpoint = wf.frames_from;
    fo.connect = true;
    fo.topics = {FrameTopic(wf.session)};
    fo.poll_timeout_ms = 0;
    if (Status st = frames->Open(fo); !st.ok()) return st;
  }
  SubscriberOptions o;
  o.endpoint = wf.from;
  o.connect = !wf.bind;
  // "match." / "status." / "event." alone: every session.
  o.topics = {MatchTopic(wf.session), StatusTopic(wf.session),
              EventTopic(wf.session)};
  o.poll_timeout_ms = wf.frames_from.empty() ? 100 : 5;
  StatusOr<CurveOptions> curve = wf.curve.Load();
  if (!curve.ok()) return curve.status();
  o.curve = std::move(*curve);
  return sub->Open(o);
}

// Prints what arrives until a signal, --count MatchSets or --timeout.
void Watch(const WatchFlags& wf, MatchSubscriber* sub, MatchSubscriber* frames,
           LiveView* live) {
  int seen = 0;
  double last = NowSeconds();
  MatchSetData set;
  SessionStatusData status;
  RecognitionData event;
  while (!g_stop.load()) {
    std::string_view topic, payload;
    for (int i = 0; !wf.frames_from.empty() && i < 1000; ++i) {
      if (frames->Receive(&topic, &payload) !=
          MatchSubscriber::Result::kMessage)
        break;
      FrameView fv;
      if (DecodeFrame(payload.data(), payload.size(), &fv).ok()) {
        live->OnFrame(fv);
      }
    }
    const auto r = sub->Receive(&topic, &payload);
    if (r != MatchSubscriber::Result::kMessage) {
      if (wf.timeout > 0 && NowSeconds() - last > wf.timeout) break;
      continue;
    }
    if (topic.substr(0, kStatusTopicPrefix.size()) == kStatusTopicPrefix) {
      if (Status st =
              DecodeSessionStatus(payload.data(), payload.size(), &status);
          !st.ok()) {
        std::fprintf(stderr, "skipped: %s\n",
                     Shown(st.ToString(), 512).c_str());
      } else {
        PrintStatus(status, wf.json);
        live->OnStatus(status);
      }
      continue;
    }
    if (topic.substr(0, kEventTopicPrefix.size()) == kEventTopicPrefix) {
      if (Status st = DecodeRecognition(payload.data(), payload.size(), &event);
          !st.ok()) {
        std::fprintf(stderr, "skipped: %s\n",
                     Shown(st.ToString(), 512).c_str());
      } else {
        PrintEvent(event, wf.json);
      }
      continue;
    }
    if (Status st = DecodeMatchSet(payload.data(), payload.size(), &set);
        !st.ok()) {
      std::fprintf(stderr, "skipped: %s\n", Shown(st.ToString(), 512).c_str());
      continue;
    }
    last = NowSeconds();
    live->OnMatchSet(set);
    PrintMatchSet(set, wf.json);
    if (wf.count > 0 && ++seen >= wf.count) break;
  }
}

}  // namespace

int RunWatch(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch watch --from ENDPOINT [--session NAME] [--json]",
      "Prints MatchSets as they arrive (topic match.<session>; all sessions "
      "by default)\nand SessionStatus messages (topic status.<session>: "
      "started, reset, expired,\nframes dropped and why) and recognition "
      "events (topic event.<session>: a\nmotion started or ended). With "
      "--json, one object per line; a status line\nhas \"type\":\"status\", "
      "an event line \"type\":\"event\".");
  WatchFlags wf;
  wf.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (std::string e = wf.Check(); !e.empty()) return flags.UsageError(e);
  std::unique_ptr<Database> db;
  LiveView live;
  MatchSubscriber frames, sub;
  if (Status st = StartLive(wf, &db, &live); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  if (Status st = OpenSubscribers(wf, &sub, &frames); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  Watch(wf, &sub, &frames, &live);
  live.Stop();
  return kExitOk;
}

}  // namespace kinematch::tools
