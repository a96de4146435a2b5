// tools/cmd_watch.cc: `kinematch watch`, a minimal match client.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <memory>

#include "adapters/index_file.h"
#include "adapters/wire/wire_codec.h"
#include "stream/frame_subscriber.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/json.h"
#include "tools/live_view.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }

void PrintStatus(const SessionStatusData& s, bool json) {
  if (json) {
    const Json line = {{"type", "status"},
                       {"session", s.session},
                       {"state", SessionStateName(s.state)},
                       {"reason", s.reason},
                       {"detail", s.detail},
                       {"seq", s.seq},
                       {"frames_accepted", s.frames_accepted},
                       {"frames_dropped", s.frames_dropped},
                       {"suppressed", s.suppressed}};
    std::printf("%s\n", JsonDump(line).c_str());
  } else {
    std::printf("%s status: %s (%s)%s%s", s.session.c_str(),
                SessionStateName(s.state), s.reason.c_str(),
                s.detail.empty() ? "" : ": ", s.detail.c_str());
    if (s.suppressed > 0) std::printf(" [+%u more]", s.suppressed);
    std::printf("\n");
  }
  std::fflush(stdout);
}
// One MatchSet as a --json line's object.
Json MatchSetJson(const MatchSetData& set) {
  Json matches = Json::array();
  for (const MatchData& m : set.matches) {
    matches.push_back({{"motion", m.motion},
                       {"start", m.start_frame},
                       {"end", m.end_frame},
                       {"distance", JsonNumber(m.distance)}});
  }
  return {{"session", set.session},
          {"seq", set.seq},
          {"capture_time_us", set.capture_time_us},
          {"window_first_seq", set.window_first_seq},
          {"window_frames", set.window_frames},
          {"reason", wire::EnumNameMatchReason(set.reason)},
          {"matches", std::move(matches)}};
}

}  // namespace

int RunWatch(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch watch --from ENDPOINT [--session NAME] [--json]",
      "Prints MatchSets as they arrive (topic match.<session>; all sessions "
      "by default)\nand SessionStatus messages (topic status.<session>: "
      "started, reset, expired,\nframes dropped and why). With --json, one "
      "object per line; a status line\nhas \"type\":\"status\".");
  std::string from, session;
  bool json = false, bind = false;
  int count = 0;
  double timeout = 0;
  flags.AddString("from", &from, "match endpoint, e.g. tcp://127.0.0.1:5556");
  flags.AddString("session", &session, "only this session");
  flags.AddBool("json", &json, "one JSON object per line");
  flags.AddBool("bind", &bind, "bind instead of connect");
  flags.AddInt("count", &count, "exit after this many MatchSets (0: never)");
  flags.AddDouble("timeout", &timeout,
                  "exit after this many seconds without a MatchSet (0: never)");
  std::string http, frames_from, index;
  flags.AddString("http", &http,
                  "serve a live page on 127.0.0.1:PORT (Server-Sent Events)");
  flags.AddString("frames", &frames_from,
                  "also subscribe to this frame endpoint (live skeletons)");
  flags.AddString("index", &index,
                  "index the service uses (live page: match poses, timelines)");
  std::string curve_server, curve_secret;
  flags.AddString("curve-server", &curve_server,
                  "CURVE: the server's public key file; with --curve-secret");
  flags.AddString("curve-secret", &curve_secret,
                  "CURVE: this client's secret key file");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (from.empty()) return flags.UsageError("--from is required");
  if (curve_server.empty() != curve_secret.empty()) {
    return flags.UsageError("--curve-server and --curve-secret go together");
  }
  if (std::string e = EndpointError("from", from); !e.empty()) {
    return flags.UsageError(e);
  }
  if (!frames_from.empty()) {
    if (std::string e = EndpointError("frames", frames_from); !e.empty()) {
      return flags.UsageError(e);
    }
  }
  std::unique_ptr<Database> db;
  LiveView live;
  MatchSubscriber frames;
  if (!http.empty()) {
    if (!index.empty()) {
      StatusOr<std::unique_ptr<Database>> loaded = LoadIndex(index);
      if (!loaded.ok()) {
        std::fprintf(stderr, "error: %s\n", loaded.status().ToString().c_str());
        return kExitBadInput;
      }
      db = std::move(loaded.value());
    }
    if (Status st = live.Start(http, db.get(), DefaultDataRoot()); !st.ok()) {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return kExitBadInput;
    }
    std::fprintf(stderr, "live page on http://127.0.0.1:%d/\n", live.port());
  }
  if (!frames_from.empty()) {
    SubscriberOptions fo;
    fo.endpoint = frames_from;
    fo.connect = true;
    fo.topics = {FrameTopic(session)};
    fo.poll_timeout_ms = 0;
    if (Status st = frames.Open(fo); !st.ok()) {
      std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
      return kExitBadInput;
    }
  }
  MatchSubscriber sub;
  SubscriberOptions o;
  o.endpoint = from;
  o.connect = !bind;
  // "match." / "status." alone: every session.
  o.topics = {MatchTopic(session), StatusTopic(session)};
  o.poll_timeout_ms = frames_from.empty() ? 100 : 5;
  if (!curve_server.empty()) {
    StatusOr<CurveOptions> c = CurveClientFromFiles(curve_server, curve_secret);
    if (!c.ok()) {
      std::fprintf(stderr, "error: %s\n", c.status().ToString().c_str());
      return kExitBadInput;
    }
    o.curve = std::move(*c);
  }
  if (Status st = sub.Open(o); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  int seen = 0;
  double last = NowSeconds();
  MatchSetData set;
  SessionStatusData status;
  while (!g_stop.load()) {
    std::string_view topic, payload;
    for (int i = 0; !frames_from.empty() && i < 1000; ++i) {
      if (frames.Receive(&topic, &payload) != MatchSubscriber::Result::kMessage)
        break;
      FrameView fv;
      if (DecodeFrame(payload.data(), payload.size(), &fv).ok()) {
        live.OnFrame(fv);
      }
    }
    const auto r = sub.Receive(&topic, &payload);
    if (r != MatchSubscriber::Result::kMessage) {
      if (timeout > 0 && NowSeconds() - last > timeout) break;
      continue;
    }
    if (topic.substr(0, kStatusTopicPrefix.size()) == kStatusTopicPrefix) {
      if (Status st =
              DecodeSessionStatus(payload.data(), payload.size(), &status);
          !st.ok()) {
        std::fprintf(stderr, "skipped: %s\n", st.ToString().c_str());
      } else {
        PrintStatus(status, json);
        live.OnStatus(status);
      }
      continue;
    }
    if (Status st = DecodeMatchSet(payload.data(), payload.size(), &set);
        !st.ok()) {
      std::fprintf(stderr, "skipped: %s\n", st.ToString().c_str());
      continue;
    }
    last = NowSeconds();
    live.OnMatchSet(set);
    if (json) {
      std::printf("%s\n", JsonDump(MatchSetJson(set)).c_str());
    } else {
      std::printf("%s seq %llu (frames %llu-%llu, %s):", set.session.c_str(),
                  static_cast<unsigned long long>(set.seq),
                  static_cast<unsigned long long>(set.window_first_seq),
                  static_cast<unsigned long long>(set.seq),
                  wire::EnumNameMatchReason(set.reason));
      for (size_t i = 0; i < set.matches.size(); ++i) {
        const MatchData& m = set.matches[i];
        std::printf("%s %s [%u,%u) %.4g", i ? "," : "", m.motion.c_str(),
                    m.start_frame, m.end_frame, m.distance);
      }
      std::printf("\n");
    }
    std::fflush(stdout);
    if (count > 0 && ++seen >= count) break;
  }
  live.Stop();
  return kExitOk;
}

}  // namespace kinematch::tools
