// tools/cmd_serve.cc: `kinematch serve`, the live matching service.
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <thread>

#include "adapters/index_file.h"
#include "stream/curve.h"
#include "stream/glog_to_spdlog.h"
#include "stream/index_watcher.h"
#include "stream/metrics.h"
#include "stream/service.h"
#include "stream/shard.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/search_flags.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
std::atomic<bool> g_reload{false};
void OnSignal(int) { g_stop.store(true); }
void OnHangup(int) { g_reload.store(true); }
}  // namespace

int RunServe(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch serve --index INDEX --frames ENDPOINT --matches ENDPOINT "
      "[options]",
      "Subscribes to skeleton frames (topic frame.<session>), grows kinetic "
      "intervals\nand Gaussian segments per session as frames arrive, and "
      "publishes the closest\ndatabase motions of each session's sliding "
      "window (topic match.<session>).\nBoth endpoints are bound unless "
      "--frames-connect / --matches-connect (for an\nXSUB/XPUB proxy, "
      "kinematch proxy). --shard I/N serves only the "
      "sessions\nwhose name hashes to I (FNV-1a 64 mod N). SIGHUP re-opens "
      "the index path\n(sessions keep their state). SIGINT/SIGTERM drain what "
      "was received and exit 0.\nProtocol: docs/wire.md; operations: "
      "docs/operations.md.");
  std::string index, frames, matches, level = "info";
  std::string shard_text = "0/1", http;
  bool frames_connect = false, matches_connect = false, nodrop = false;
  bool watch_index = false;
  double watch_every = 1.0, drain = 1.0;
  double window = 4.0, rate = 4.0, idle = 10.0, stats = 10.0, min_window = 0.5;
  int workers = 1, sndhwm = 1000, rcvhwm = 100000, max_sessions = 1024;
  // Live defaults trade depth of ranking for latency (SearchOptions::Live()).
  SearchFlags search(SearchOptions::Live());
  flags.AddString("index", &index, "index file from `kinematch build`");
  flags.AddString("frames", &frames, "endpoint for frames, e.g. tcp://*:5555");
  flags.AddString("matches", &matches,
                  "endpoint for matches, e.g. tcp://*:5556");
  flags.AddBool("frames-connect", &frames_connect,
                "connect the frame SUB instead of binding (XPUB proxy)");
  flags.AddBool("matches-connect", &matches_connect,
                "connect the match PUB instead of binding (XSUB proxy)");
  flags.AddDouble("window", &window, "sliding window, seconds");
  flags.AddDouble("rate", &rate,
                  "periodic MatchSets per session per second between "
                  "interval closes (0: only on closes)");
  flags.AddDouble("min-window", &min_window, "no match on less, seconds");
  flags.AddDouble("idle-timeout", &idle, "drop sessions quiet this long, s");
  flags.AddInt("max-sessions", &max_sessions, "most sessions at once");
  flags.AddInt("workers", &workers, "match worker threads");
  search.Register(&flags);
  flags.AddInt("sndhwm", &sndhwm, "match PUB high-water mark, messages");
  flags.AddInt("rcvhwm", &rcvhwm, "frame SUB high-water mark, messages");
  flags.AddBool("matches-nodrop", &nodrop,
                "count MatchSets a full subscriber queue refuses "
                "(ZMQ_XPUB_NODROP) instead of ZeroMQ dropping them silently");
  flags.AddDouble("stats-every", &stats, "stats log period, s (0: off)");
  flags.AddString("shard", &shard_text,
                  "I/N: serve only sessions with FNV-1a64(name) mod N == I");
  flags.AddString("http", &http,
                  "HOST:PORT for /metrics, /healthz, /sessions "
                  "(e.g. 127.0.0.1:9100; off when empty)");
  flags.AddBool("watch-index", &watch_index,
                "reload the index when its file changes (inode, size, mtime)");
  flags.AddDouble("watch-every", &watch_every, "index file poll period, s");
  flags.AddDouble("drain", &drain,
                  "on SIGINT/SIGTERM, seconds to finish received frames");
  flags.AddString("log-level", &level, "trace, debug, info, warn, error");
  JointMapFlag joint_map;
  joint_map.Register(&flags);
  std::string curve_secret, curve_authorized;
  flags.AddString("curve-secret", &curve_secret,
                  "CURVE: this server's secret key file (kinematch keygen); "
                  "with --curve-authorized");
  flags.AddString("curve-authorized", &curve_authorized,
                  "CURVE: folder of the *.public keys of the clients "
                  "admitted, on both endpoints");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (int rc = joint_map.Load(); rc >= 0) return rc;
  if (index.empty()) return flags.UsageError("--index is required");
  if (frames.empty()) return flags.UsageError("--frames is required");
  if (matches.empty()) return flags.UsageError("--matches is required");
  for (const auto& [flag, ep] :
       {std::pair<const char*, const std::string&>{"frames", frames},
        {"matches", matches}}) {
    if (std::string e = EndpointError(flag, ep); !e.empty()) {
      return flags.UsageError(e);
    }
  }
  if (!(window > 0)) return flags.UsageError("--window must be > 0");
  ShardSpec shard;
  if (std::string e; !ShardSpec::Parse(shard_text, &shard, &e)) {
    return flags.UsageError("--shard: " + e);
  }
  if (!(watch_every > 0) || watch_every > 3600) {
    return flags.UsageError("--watch-every must be in (0, 3600] s");
  }
  spdlog::set_level(spdlog::level::from_str(level));
  // Ceres' own logging (glog) joins the service log, escaped and limited.
  RouteGlogToSpdlog();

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
  if (joint_map.get() != nullptr) {
    o.sessions.joint_map = std::make_shared<const JointMap>(*joint_map.get());
  }
  if (std::string e = search.ToOptions(&o.search); !e.empty()) {
    return flags.UsageError(e);
  }
  o.match_rate_hz = rate;
  o.min_window_seconds = min_window;
  o.workers = workers;
  o.stats_interval_seconds = stats;
  o.shard = shard;
  o.drain_seconds = drain;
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

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGHUP, OnHangup);
  // /healthz answers 503 from here until the service is ready.
  HttpServer http_server;
  if (!http.empty()) {
    if (Status st = http_server.Start(http, shard.ToString()); !st.ok()) {
      spdlog::error("{}", st.ToString());
      return kExitBadInput;
    }
    spdlog::info("http: /metrics /healthz /sessions on port {}",
                 http_server.port());
  }
  // serve searches a private copy of the file (stream/index_watcher.h).
  IndexWatcher watcher(index, true);
  StatusOr<std::shared_ptr<const Database>> db = watcher.LoadInitial();
  if (!db.ok()) {
    spdlog::error("{}", db.status().ToString());
    return kExitBadInput;
  }
  spdlog::info("index {}: {} motions, {} segments", index, (*db)->num_motions(),
               (*db)->total_segments());
  // --min-confidence drops every hit of an uncalibrated index (confidence
  // unknown): refuse such an index at start (docs/wire.md).
  if (o.search.min_confidence > 0 && (*db)->calibration() == nullptr) {
    spdlog::error(
        "--min-confidence: {} has no confidence calibration (built before "
        "kinematch had one); rebuild it with `kinematch build`",
        index);
    return kExitBadInput;
  }
  Service service(std::move(*db), o);  // the service holds the only reference
  if (Status st = service.Start(); !st.ok()) {
    spdlog::error("{}", st.ToString());
    return kExitBadInput;
  }
  watcher.set_service(&service);
  http_server.set_service(&service);
  const auto watch_period =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(watch_every));
  auto next_poll = std::chrono::steady_clock::now() + watch_period;
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (g_reload.exchange(false)) {
      (void)watcher.Reload("SIGHUP");
    } else if (std::chrono::steady_clock::now() >= next_poll) {
      watcher.Poll(watch_index);  // without --watch-index: logged only
      next_poll = std::chrono::steady_clock::now() + watch_period;
    }
  }
  spdlog::info("signal received: draining (at most {} s)", drain);
  service.Stop();
  http_server.set_service(nullptr);
  http_server.Stop();
  return kExitOk;
}

}  // namespace kinematch::tools
