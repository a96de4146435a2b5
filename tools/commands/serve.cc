// tools/commands/serve.cc: `kinematch serve`, the live matching service.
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
#include "stream/live_matcher.h"
#include "stream/metrics.h"
#include "stream/osc_out.h"
#include "stream/service.h"
#include "stream/shard.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/cli/search_flags.h"
#include "tools/cli/systemd_notify.h"
#include "tools/cli/ws_gateway.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
std::atomic<bool> g_reload{false};
void OnSignal(int) { g_stop.store(true); }
void OnHangup(int) { g_reload.store(true); }
}  // namespace

namespace {

// Every `serve` flag's value. The service's flags are bound to the fields
// of `service`, so their defaults are ServiceOptions'.
struct ServeFlags {
  ServiceOptions service;
  std::string index, level = "info";
  std::string shard_text = "0/1", http;
  bool http_any = false;     // --http on a non-loopback address
  double http_timeout = 10;  // request header; a WebSocket idle 3x this
  bool watch_index = false;
  bool index_huge_pages = IndexCopyOptions().huge_pages;
  double watch_every = 1.0;
  std::string window_mode = WindowModeName(LiveWindowOptions().mode);
  // Live defaults trade depth of ranking for latency (SearchOptions::Live()).
  SearchFlags search{SearchOptions::Live()};
  JointMapFlag joint_map;
  std::string curve_secret, curve_authorized;
  std::vector<std::string> osc_out;  // udp://HOST:PORT, repeatable
};

// The anchored window's whole-take answer and its gates
// (LiveWindowOptions::clip_ratio, clip_cover, ...).
void RegisterClipAnswerFlags(Flags* flags_ptr, LiveWindowOptions* w) {
  Flags& flags = *flags_ptr;
  flags.AddFloat(
      "clip-answer", &w->clip_ratio,
      "anchored: also match the anchored window against whole "
      "database motions and publish that when its best scores at "
      "most this x the window match's (0: off; 1, the default, names "
      "more whole takes at their end; searched on about one in seven "
      "MatchSets, docs/design.md)");
  flags.AddFloat("clip-cover", &w->clip_cover,
                 "clip answer: search whole takes only when the window's top "
                 "hit covers less than this share of its take (> 1: always)");
  flags.AddFloat("clip-min-window", &w->clip_min_seconds,
                 "clip answer: at --clip-answer for windows at least this "
                 "long (shorter: --clip-short-window), s");
  flags.AddFloat("clip-short-window", &w->clip_short_seconds,
                 "clip answer: windows from this long up to --clip-min-window "
                 "are searched too, at --clip-short-answer (>= "
                 "--clip-min-window: off), s");
  flags.AddFloat("clip-short-answer", &w->clip_short_ratio,
                 "clip answer: on those shorter windows it wins when its best "
                 "scores at most this x the window match's");
  flags.AddFloat("clip-backoff", &w->clip_backoff,
                 "clip answer: a clip search losing by r x skips the next "
                 "floor((r - 1) / this) MatchSets' (at most 4; 0: none)");
  flags.AddInt("clip-candidates", &w->clip_sketch_candidates,
               "clip answer: clip-sketch candidates it matches (0: the "
               "search's own share of the library)");
  flags.AddFloat("clip-warp", &w->clip_warp_penalty,
                 "clip answer: the clip search's frame warp penalty, its own "
                 "tempo (0: the live search's 0.2; docs/design.md)");
  flags.AddBool("clip-rescore", &w->clip_rescore,
                "clip answer: publish its hits scored at the live search's "
                "own penalty, so their confidence is calibrated (=false: the "
                "clip search's scores; one search fewer per won MatchSet)");
  flags.AddInt("anchored-run", &w->anchored_run,
               "with --anchored-max: 0 the anchored window grows past "
               "--window; 1 it stays clamped and the clip search reads "
               "the whole anchored run; 2 the run is also searched and "
               "published");
}

// serve's flags, one registration each: a data table (long_functions.py).
void RegisterServeFlags(Flags* flags_ptr, ServeFlags* f) {
  Flags& flags = *flags_ptr;
  ServiceOptions& o = f->service;
  flags.AddString("index", &f->index, "index file from `kinematch build`");
  flags.AddString("frames", &o.frames.endpoint,
                  "endpoint for frames, e.g. tcp://*:5555");
  flags.AddString("matches", &o.matches.endpoint,
                  "endpoint for matches, e.g. tcp://*:5556");
  flags.AddBool("frames-connect", &o.frames.connect,
                "connect the frame SUB instead of binding (XPUB proxy)");
  flags.AddBool("matches-connect", &o.matches.connect,
                "connect the match PUB instead of binding (XSUB proxy)");
  flags.AddDouble("window", &o.sessions.analyzer.window_seconds,
                  "sliding window, seconds");
  o.sessions.analyzer.history_seconds = kServeAnchoredHistorySeconds;
  flags.AddDouble("anchored-max", &o.sessions.analyzer.history_seconds,
                  "anchored: the run from where the current motion began "
                  "is searched up to this many seconds back ("
                  "see --anchored-run; 0, the default: --window; 8 names "
                  "long takes better at more search, docs/design.md)");
  flags.AddDouble("rate", &o.match_rate_hz,
                  "periodic MatchSets per session per second between "
                  "interval closes (0: only on closes)");
  flags.AddDouble("min-window", &o.min_window_seconds,
                  "no match on less, seconds");
  flags.AddString("window-mode", &f->window_mode,
                  "fixed (the last --window s), suffixes (also windows from "
                  "recent motion boundaries; the best is published) or "
                  "anchored (from where the current motion began)");
  flags.AddInt("max-suffixes", &o.window.max_suffixes,
               "windows searched per MatchSet (suffixes, anchored)");
  flags.AddFloat("switch-rise", &o.window.switch_rise,
                 "anchored: the anchored window's score must have risen "
                 "this share over its best before the anchor moves");
  flags.AddInt("switch-exclusive", &o.window.switch_exclusive,
               "anchored: the current label must be absent from this many "
               "first hits of a suffix that moves the anchor");
  flags.AddInt("switch-confirm", &o.window.switch_confirm,
               "anchored: MatchSets in a row whose suffix proposes the same "
               "new label before the anchor moves");
  flags.AddFloat("switch-margin", &o.window.switch_margin,
                 "anchored: a suffix naming another label must score this "
                 "share better to move the anchor");
  flags.AddFloat("switch-distance", &o.window.switch_distance,
                 "anchored: or its top hit's cost per frame must be under "
                 "this share of the anchored window's (0: off)");
  flags.AddFloat("switch-distance-spread", &o.window.switch_distance_spread,
                 "anchored: the spread a suffix needs for --switch-distance");
  RegisterClipAnswerFlags(&flags, &o.window);
  flags.AddFloat("event-confidence", &o.recognition.min_confidence,
                 "recognition events: top-hit confidence a vote needs");
  flags.AddInt("event-confirm", &o.recognition.confirm,
               "recognition events: consecutive votes that start a label");
  flags.AddInt("event-release", &o.recognition.release,
               "recognition events: answers without its vote that end it");
  flags.AddDouble("idle-timeout", &o.sessions.idle_timeout_seconds,
                  "drop sessions quiet this long, s");
  flags.AddInt("max-sessions", &o.sessions.max_sessions,
               "most sessions at once");
  flags.AddInt("workers", &o.workers,
               "match worker threads (0: one per core less one for "
               "ingest, std::thread::hardware_concurrency - 1, at least 2 "
               "on two cores (1 on one), at most 64; -1: none, ingest also "
               "searches and publishes)");
  f->search.Register(&flags);
  flags.AddDouble("interval-spread", &o.interval_spread_seconds,
                  "delay each session's interval-close MatchSets by its "
                  "phase of this many s (0: none; spreads lock-step bursts)");
  flags.AddInt("sndhwm", &o.matches.sndhwm,
               "match PUB high-water mark, messages");
  flags.AddInt("rcvhwm", &o.frames.rcvhwm,
               "frame SUB high-water mark, messages");
  flags.AddBool("matches-nodrop", &o.matches.nodrop,
                "count MatchSets a full subscriber queue refuses "
                "(ZMQ_XPUB_NODROP) instead of ZeroMQ dropping them silently");
  flags.AddDouble("stats-every", &o.stats_interval_seconds,
                  "stats log period, s (0: off)");
  flags.AddString("shard", &f->shard_text,
                  "I/N: serve only sessions with FNV-1a64(name) mod N == I");
  flags.AddBool("routed-frames", &o.routed_frames,
                "frames come from `kinematch proxy --route-shards N`: "
                "subscribe to frame.<I>. only (docs/operations.md, Shards)");
  flags.AddString("http", &f->http,
                  "HOST:PORT for /metrics, /healthz, /sessions and the "
                  "WebSocket /ws (e.g. 127.0.0.1:9100; off when empty)");
  flags.AddBool("http-any", &f->http_any,
                "let --http bind a non-loopback address (docs/operations.md)");
  flags.AddDouble("http-timeout", &f->http_timeout,
                  "seconds a connection has for each request header (idle "
                  "keep-alive too); a WebSocket silent for 3x this is closed");
  flags.AddBool("index-huge-pages", &f->index_huge_pages,
                "keep the index copy in 2 MiB transparent huge pages where "
                "the kernel gives them (else a sealed memfd of 4 KiB pages; "
                "docs/design.md, \"The 10 M live tail\")");
  flags.AddBool("watch-index", &f->watch_index,
                "reload the index when its file changes (inode, size, mtime)");
  flags.AddDouble("watch-every", &f->watch_every, "index file poll period, s");
  flags.AddDouble("drain", &o.drain_seconds,
                  "on SIGINT/SIGTERM, seconds to finish received frames");
  flags.AddString("log-level", &f->level, "trace, debug, info, warn, error");
  f->joint_map.Register(&flags);
  flags.AddString("curve-secret", &f->curve_secret,
                  "CURVE: this server's secret key file (kinematch keygen); "
                  "with --curve-authorized");
  flags.AddString("curve-authorized", &f->curve_authorized,
                  "CURVE: folder of the *.public keys of the clients "
                  "admitted, on both endpoints");
  flags.AddList("osc-out", &f->osc_out,
                "udp://HOST:PORT: also send the MatchSets, status and events "
                "as OSC (repeatable or comma-separated; docs/wire.md "
                "\"OSC out\")");
}

// The flags' own checks; an exit code, or -1 when they are fine.
int CheckServeFlags(const ServeFlags& f, Flags* flags, ShardSpec* shard) {
  if (f.index.empty()) return flags->UsageError("--index is required");
  const std::string& frames = f.service.frames.endpoint;
  const std::string& matches = f.service.matches.endpoint;
  if (frames.empty()) return flags->UsageError("--frames is required");
  if (matches.empty()) return flags->UsageError("--matches is required");
  if (!(f.http_timeout >= 0.1 && f.http_timeout <= 3600)) {
    return flags->UsageError("--http-timeout must be in [0.1, 3600] s");
  }
  for (const auto& [flag, ep] :
       {std::pair<const char*, const std::string&>{"frames", frames},
        {"matches", matches}}) {
    if (std::string e = EndpointError(flag, ep); !e.empty()) {
      return flags->UsageError(e);
    }
  }
  if (!(f.service.sessions.analyzer.window_seconds > 0)) {
    return flags->UsageError("--window must be > 0");
  }
  if (std::string e; !ShardSpec::Parse(f.shard_text, shard, &e)) {
    return flags->UsageError("--shard: " + e);
  }
  if (!(f.watch_every > 0) || f.watch_every > 3600) {
    return flags->UsageError("--watch-every must be in (0, 3600] s");
  }
  if (f.curve_secret.empty() != f.curve_authorized.empty()) {
    return flags->UsageError(
        "--curve-secret and --curve-authorized go together");
  }
  if (std::string e = OscOutFlagError(f.osc_out, f.service.matches.connect);
      !e.empty()) {
    return flags->UsageError(e);
  }
  return -1;
}

// The service's options from the flags; an exit code, or -1.
int ServiceOptionsFrom(const ServeFlags& f, const ShardSpec& shard,
                       Flags* flags, ServiceOptions* out) {
  ServiceOptions& o = *out;
  o = f.service;
  if (f.joint_map.get() != nullptr) {
    o.sessions.joint_map = std::make_shared<const JointMap>(*f.joint_map.get());
  }
  if (std::string e = f.search.ToOptions(&o.search); !e.empty()) {
    return flags->UsageError(e);
  }
  if (!ParseWindowMode(f.window_mode, &o.window.mode)) {
    return flags->UsageError(
        "--window-mode must be fixed, suffixes or anchored");
  }
  o.shard = shard;
  if (!f.curve_secret.empty()) {
    StatusOr<CurveOptions> c =
        CurveServerFromFiles(f.curve_secret, f.curve_authorized);
    if (!c.ok()) {
      spdlog::error("{}", c.status().ToString());
      return kExitBadInput;
    }
    o.frames.curve = o.matches.curve = std::move(*c);
    StatusOr<std::string> pub = CurvePublicKey(o.frames.curve.server_secret);
    spdlog::info("CURVE on: server key {}, {} authorised client key(s)",
                 pub.ok() ? *pub : "?", o.frames.curve.authorized.size());
  }
  if (std::string e; !o.IsValid(&e)) return flags->UsageError(e);
  return -1;
}

// Until SIGINT/SIGTERM: SIGHUP reloads the index, and the file is polled
// every watch_every seconds (reloaded on a change with --watch-index).
// Under systemd with WatchdogSec, WATCHDOG=1 every half of it while the
// service is ready (tools/cli/systemd_notify.h).
void WaitForSignal(const ServeFlags& f, IndexWatcher* watcher,
                   const SystemdNotifier* notifier = nullptr,
                   const Service* service = nullptr) {
  const bool watchdog = notifier != nullptr && notifier->enabled() &&
                        notifier->watchdog_period().count() > 0;
  auto next_ping = std::chrono::steady_clock::now();
  const auto watch_period =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(f.watch_every));
  auto next_poll = std::chrono::steady_clock::now() + watch_period;
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (watchdog && std::chrono::steady_clock::now() >= next_ping &&
        (service == nullptr || service->ready())) {
      notifier->Notify("WATCHDOG=1");
      next_ping =
          std::chrono::steady_clock::now() +
          std::chrono::duration_cast<std::chrono::steady_clock::duration>(
              notifier->watchdog_period());
    }
    if (g_reload.exchange(false)) {
      (void)watcher->Reload("SIGHUP");
    } else if (std::chrono::steady_clock::now() >= next_poll) {
      watcher->Poll(f.watch_index);  // without --watch-index: logged only
      next_poll = std::chrono::steady_clock::now() + watch_period;
    }
  }
}

// Loads the index, runs the service until a signal, drains.
int Serve(const ServeFlags& f, const ShardSpec& shard, ServiceOptions o) {
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGHUP, OnHangup);
  const SystemdNotifier notifier;  // sd_notify under systemd only
  if (!notifier.error().empty()) spdlog::warn("{}", notifier.error());
  // /healthz answers 503 from here until the service is ready.
  // GET /ws: WebSocket clients as one more source and subscriber
  // (tools/cli/ws_gateway.h); declared first, it goes after the server.
  WsGateway ws;
  HttpServer http_server;
  if (!f.http.empty()) {
    ws.Register(http_server.routes());
    http::ServerOptions http_options;
    http_options.allow_any_address = f.http_any;
    http_options.request_timeout_seconds = f.http_timeout;
    http_options.ws_idle_timeout_seconds = 3 * f.http_timeout;
    if (Status st = http_server.Start(f.http, shard.ToString(), http_options);
        !st.ok()) {
      spdlog::error("{}", st.ToString());
      return kExitBadInput;
    }
    spdlog::info("http: /metrics /healthz /sessions /ws on port {}",
                 http_server.port());
  }
  // serve searches a private copy of the file (stream/index_watcher.h).
  IndexCopyOptions copy;
  copy.huge_pages = f.index_huge_pages;
  IndexWatcher watcher(f.index, true, copy);
  StatusOr<std::shared_ptr<const Database>> db = watcher.LoadInitial();
  if (!db.ok()) {
    spdlog::error("{}", db.status().ToString());
    return kExitBadInput;
  }
  spdlog::info("index {}: {} motions, {} segments", f.index,
               (*db)->num_motions(), (*db)->total_segments());
  // --min-confidence drops every hit of an uncalibrated index (confidence
  // unknown): refuse such an index at start (docs/wire.md).
  if (o.search.min_confidence > 0 && (*db)->calibration() == nullptr) {
    spdlog::error(
        "--min-confidence: {} has no confidence calibration (built before "
        "kinematch had one); rebuild it with `kinematch build`",
        f.index);
    return kExitBadInput;
  }
  // --osc-out: a relay from the service's own match PUB (stream/osc_out.h).
  OscRelay osc;
  if (!f.osc_out.empty()) {
    if (Status st = osc.Prepare(f.osc_out, &o.matches); !st.ok()) {
      spdlog::error("{}", st.ToString());
      return kExitBadInput;
    }
  }
  if (!f.http.empty()) ws.Prepare(&o);
  Service service(std::move(*db), o);  // the service holds the only reference
  if (Status st = service.Start(); !st.ok()) {
    spdlog::error("{}", st.ToString());
    return kExitBadInput;
  }
  if (!f.osc_out.empty()) {
    if (Status st = osc.Start(service.matches_endpoint()); !st.ok()) {
      spdlog::error("{}", st.ToString());
      service.Stop();
      return kExitBadInput;
    }
  }
  if (!f.http.empty()) ws.Start(&service);
  watcher.set_service(&service);
  http_server.set_service(&service);
  // From here /healthz answers 200: READY=1 (Type=notify) only now.
  if (notifier.enabled() && service.ready()) {
    notifier.Notify("READY=1\nSTATUS=serving " + f.index +
                    (shard.sharded() ? ", shard " + shard.ToString() : ""));
  }
  WaitForSignal(f, &watcher, &notifier, &service);
  notifier.Notify("STOPPING=1\nSTATUS=draining");
  spdlog::info("signal received: draining (at most {} s)", o.drain_seconds);
  service.Stop();
  osc.Stop(
      o.drain_seconds);  // after the service: its last MatchSets go out too
  http_server.set_service(nullptr);
  http_server.Stop();
  ws.Stop();
  return kExitOk;
}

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
  ServeFlags f;
  RegisterServeFlags(&flags, &f);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (int rc = f.joint_map.Load(); rc >= 0) return rc;
  ShardSpec shard;
  if (int rc = CheckServeFlags(f, &flags, &shard); rc >= 0) return rc;
  spdlog::set_level(spdlog::level::from_str(f.level));
  // Ceres' own logging (glog) joins the service log, escaped and limited.
  RouteGlogToSpdlog();
  ServiceOptions o;
  if (int rc = ServiceOptionsFrom(f, shard, &flags, &o); rc >= 0) return rc;
  return Serve(f, shard, o);
}

}  // namespace kinematch::tools
