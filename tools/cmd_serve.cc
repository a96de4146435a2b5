// tools/cmd_serve.cc: `kinematch serve`, the live matching service.
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <thread>

#include "adapters/index_file.h"
#include "stream/curve.h"
#include "stream/service.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }
}  // namespace

int RunServe(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch serve --index INDEX --frames ENDPOINT --matches ENDPOINT "
      "[options]",
      "Subscribes to skeleton frames (topic frame.<session>), grows kinetic "
      "intervals\nand Gaussian segments per session as frames arrive, and "
      "publishes the closest\ndatabase motions of each session's sliding "
      "window (topic match.<session>).\nBoth endpoints are bound unless "
      "--frames-connect / --matches-connect (for an\nXSUB/XPUB proxy). "
      "SIGINT/SIGTERM drain and exit 0. Protocol: docs/wire.md.");
  std::string index, frames, matches, method = "two-level", level = "info";
  bool frames_connect = false, matches_connect = false, nodrop = false;
  double window = 4.0, rate = 4.0, idle = 10.0, stats = 10.0, min_window = 0.5;
  int top = 5, workers = 1, sndhwm = 1000, rcvhwm = 100000, max_sessions = 1024;
  // Live defaults trade depth of ranking for latency: the first hits are
  // what a live client shows. kinematch eval --max-leaves 8
  // --max-candidates 16 --refine-top 3: P@1 1.000 / 0.957, P@5 0.967 / 0.949
  // on hdm05-xsubject / bandai2-content (offline defaults: 1.000 / 0.957,
  // 0.979 / 0.949); bench stream p99 at 8 sessions 2.5 -> ~1.7 ms.
  int max_leaves = 8, max_candidates = 16, refine_top = 3;
  flags.AddString("index", &index, "index file from `kinematch build`");
  flags.AddString("frames", &frames, "endpoint for frames, e.g. tcp://*:5555");
  flags.AddString("matches", &matches,
                  "endpoint for matches, e.g. tcp://*:5556");
  flags.AddBool("frames-connect", &frames_connect,
                "connect the frame SUB instead of binding (XPUB proxy)");
  flags.AddBool("matches-connect", &matches_connect,
                "connect the match PUB instead of binding (XSUB proxy)");
  flags.AddDouble("window", &window, "sliding window, seconds");
  flags.AddInt("top", &top, "matches per MatchSet");
  flags.AddDouble("rate", &rate,
                  "periodic MatchSets per session per second between "
                  "interval closes (0: only on closes)");
  flags.AddDouble("min-window", &min_window, "no match on less, seconds");
  flags.AddDouble("idle-timeout", &idle, "drop sessions quiet this long, s");
  flags.AddInt("max-sessions", &max_sessions, "most sessions at once");
  flags.AddInt("workers", &workers, "match worker threads");
  flags.AddString("method", &method, "two-level or exhaustive");
  flags.AddInt("max-leaves", &max_leaves, "tree leaves per query segment");
  flags.AddInt("max-candidates", &max_candidates,
               "candidate motions matched, best by segment votes (0 = all)");
  flags.AddInt("refine-top", &refine_top,
               "best candidates re-ranked by frame-level DTW");
  flags.AddInt("sndhwm", &sndhwm, "match PUB high-water mark, messages");
  flags.AddInt("rcvhwm", &rcvhwm, "frame SUB high-water mark, messages");
  flags.AddBool("matches-nodrop", &nodrop,
                "count MatchSets a full subscriber queue refuses "
                "(ZMQ_XPUB_NODROP) instead of ZeroMQ dropping them silently");
  flags.AddDouble("stats-every", &stats, "stats log period, s (0: off)");
  flags.AddString("log-level", &level, "trace, debug, info, warn, error");
  std::string curve_secret, curve_authorized;
  flags.AddString("curve-secret", &curve_secret,
                  "CURVE: this server's secret key file (kinematch keygen); "
                  "with --curve-authorized");
  flags.AddString("curve-authorized", &curve_authorized,
                  "CURVE: folder of the *.public keys of the clients "
                  "admitted, on both endpoints");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (index.empty()) return flags.UsageError("--index is required");
  if (frames.empty()) return flags.UsageError("--frames is required");
  if (matches.empty()) return flags.UsageError("--matches is required");
  if (top < 1) return flags.UsageError("--top must be >= 1");
  if (!(window > 0)) return flags.UsageError("--window must be > 0");
  spdlog::set_level(spdlog::level::from_str(level));

  ServiceOptions o;
  o.frames.endpoint = frames;
  o.frames.connect = frames_connect;
  o.frames.rcvhwm = rcvhwm;
  o.matches.endpoint = matches;
  o.matches.connect = matches_connect;
  o.matches.sndhwm = sndhwm;
  o.matches.nodrop = nodrop;
  o.sessions.analyzer.window_seconds = window;
  o.sessions.idle_timeout_seconds = idle;
  o.sessions.max_sessions = max_sessions;
  if (!ParseSearchMethod(method, &o.search.method)) {
    return flags.UsageError("--method must be two-level or exhaustive");
  }
  o.search.top_k = top;
  o.search.max_leaves = max_leaves;
  o.search.max_candidates = max_candidates;
  o.search.refine_top = refine_top;
  o.match_rate_hz = rate;
  o.min_window_seconds = min_window;
  o.workers = workers;
  o.stats_interval_seconds = stats;
  if (curve_secret.empty() != curve_authorized.empty()) {
    return flags.UsageError(
        "--curve-secret and --curve-authorized go together");
  }
  if (!curve_secret.empty()) {
    StatusOr<CurveOptions> c =
        CurveServerFromFiles(curve_secret, curve_authorized);
    if (!c.ok()) {
      spdlog::error("{}", c.status().ToString());
      return kExitBadInput;
    }
    o.frames.curve = o.matches.curve = std::move(*c);
    StatusOr<std::string> pub = CurvePublicKey(o.frames.curve.server_secret);
    spdlog::info("CURVE on: server key {}, {} authorised client key(s)",
                 pub.ok() ? *pub : "?", o.frames.curve.authorized.size());
  }
  if (std::string e; !o.IsValid(&e)) return flags.UsageError(e);

  StatusOr<std::unique_ptr<Database>> db = LoadIndex(index);
  if (!db.ok()) {
    spdlog::error("{}", db.status().ToString());
    return kExitBadInput;
  }
  spdlog::info("index {}: {} motions, {} segments", index, (*db)->num_motions(),
               (*db)->total_segments());
  Service service(db->get(), o);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  if (Status st = service.Start(); !st.ok()) {
    spdlog::error("{}", st.ToString());
    return kExitBadInput;
  }
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  spdlog::info("signal received: draining");
  service.Stop();
  return kExitOk;
}

}  // namespace kinematch::tools
