// tools/cmd_serve.cc: `kinematch serve`, the live matching service.
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <thread>

#include "adapters/index_file.h"
#include "stream/service.h"
#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/search_flags.h"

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
  std::string index, frames, matches, level = "info";
  bool frames_connect = false, matches_connect = false, nodrop = false;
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
  flags.AddString("log-level", &level, "trace, debug, info, warn, error");
  JointMapFlag joint_map;
  joint_map.Register(&flags);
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
