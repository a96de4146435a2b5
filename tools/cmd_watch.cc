// tools/cmd_watch.cc: `kinematch watch`, a minimal match client.
#include <atomic>
#include <csignal>
#include <cstdio>

#include "adapters/wire/wire_codec.h"
#include "stream/frame_subscriber.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }
}  // namespace

int RunWatch(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch watch --from ENDPOINT [--session NAME] [--json]",
      "Prints MatchSets as they arrive (topic match.<session>; all sessions "
      "by default).\nWith --json, one object per MatchSet.");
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
  MatchSubscriber sub;
  SubscriberOptions o;
  o.endpoint = from;
  o.connect = !bind;
  o.topics = {MatchTopic(session)};  // "match." alone: every session
  o.poll_timeout_ms = 100;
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
  while (!g_stop.load()) {
    std::string_view topic, payload;
    const auto r = sub.Receive(&topic, &payload);
    if (r != MatchSubscriber::Result::kMessage) {
      if (timeout > 0 && NowSeconds() - last > timeout) break;
      continue;
    }
    if (Status st = DecodeMatchSet(payload.data(), payload.size(), &set);
        !st.ok()) {
      std::fprintf(stderr, "skipped: %s\n", st.ToString().c_str());
      continue;
    }
    last = NowSeconds();
    if (json) {
      std::printf(
          "{\"session\":%s,\"seq\":%llu,\"capture_time_us\":%llu,"
          "\"window_first_seq\":%llu,\"reason\":\"%s\",\"matches\":[",
          JsonString(set.session).c_str(),
          static_cast<unsigned long long>(set.seq),
          static_cast<unsigned long long>(set.capture_time_us),
          static_cast<unsigned long long>(set.window_first_seq),
          wire::EnumNameMatchReason(set.reason));
      for (size_t i = 0; i < set.matches.size(); ++i) {
        const MatchData& m = set.matches[i];
        std::printf(
            "%s{\"motion\":%s,\"start\":%u,\"end\":%u,\"distance\":%.6g}",
            i ? "," : "", JsonString(m.motion).c_str(), m.start_frame,
            m.end_frame, m.distance);
      }
      std::printf("]}\n");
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
  return kExitOk;
}

}  // namespace kinematch::tools
