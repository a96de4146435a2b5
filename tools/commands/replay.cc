// tools/commands/replay.cc: `kinematch replay`, recorded files as a live
// stream.
#include <atomic>
#include <csignal>
#include <cstdio>

#include "stream/bridge.h"
#include "stream/curve.h"
#include "stream/replayer.h"
#include "tools/cli/client.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }
}  // namespace

// replay --as SCHEME --to udp://HOST:PORT (stream/bridge.h ReplayVendor).
int ReplayAs(Flags& flags, const ReplayOptions& r, const std::string& as,
             bool lz4, const std::string& to, double amc_fps,
             const JointMapFlag& joint_map) {
  if (VendorDefaultPort(as) == 0) {
    std::string known;
    for (const std::string& s : VendorSchemes()) {
      known += (known.empty() ? "" : ", ") + s;
    }
    return flags.UsageError("--as " + as + ": unknown (known: " + known + ")");
  }
  StatusOr<BridgeUrl> url = to.rfind("udp://", 0) == 0
                                ? ParseBridgeUrl(as + "://" + to.substr(6))
                                : StatusOr<BridgeUrl>(Status::InvalidArgument(
                                      "with --as, --to is udp://HOST:PORT"));
  if (!url.ok()) return flags.UsageError("--to " + url.status().message());
  if (flags.positional().empty()) return flags.UsageError("no FILE given");
  if (!(r.rate >= 0)) return flags.UsageError("--rate must be >= 0");
  std::vector<Motion> motions;
  std::vector<std::vector<int>> mappings;
  for (const std::string& path : flags.positional()) {
    StatusOr<LoadedBody> b = LoadBody(path, amc_fps, 0, joint_map.get());
    StatusOr<std::vector<int>> map =
        b.ok() ? MapToBody(b->motion.skeleton, joint_map.get())
               : StatusOr<std::vector<int>>(b.status());
    if (!map.ok()) {
      std::fprintf(stderr, "error: %s\n", map.status().ToString().c_str());
      return kExitBadInput;
    }
    motions.push_back(std::move(b->motion));
    mappings.push_back(std::move(*map));
  }
  VendorOptions vendor;
  vendor.subject = r.session;
  vendor.lz4 = lz4;
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  ReplayStats stats;
  Status st = ReplayVendor(motions, mappings, as, vendor, url->host, url->port,
                           r, &g_stop, &stats);
  std::fprintf(stderr,
               "replayed %llu frames (%llu dropped) of %zu file(s) as %s to "
               "udp://%s:%d\n",
               static_cast<unsigned long long>(stats.frames_sent),
               static_cast<unsigned long long>(stats.frames_dropped),
               motions.size(), as.c_str(), url->host.c_str(), url->port);
  if (!st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  return kExitOk;
}

int RunReplay(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch replay FILE... --to ENDPOINT [--session NAME] [--rate 1.0] "
      "[--loop] [--as vmc|rokoko|natnet|mvn]",
      "Publishes the frames of BVH/AMC files as session NAME (topic "
      "frame.<NAME>),\npaced in real time (--rate 0: as fast as possible), "
      "connecting its PUB to the\nservice's frame endpoint (--bind to bind "
      "instead).\nWith --as SCHEME the frames go out as that capture "
      "system's stream (--to\nudp://HOST:PORT) for `kinematch bridge`: "
      "docs/sources.md.");
  // The replay's flags are bound to ReplayOptions' fields (its defaults).
  ReplayOptions r;
  std::string to;
  double amc_fps = kDefaultAmcFps;
  bool bind = false;
  flags.AddString("to", &to, "frame endpoint, e.g. tcp://127.0.0.1:5555");
  flags.AddString("session", &r.session, "session name");
  flags.AddDouble("rate", &r.rate, "playback speed (0: as fast as possible)");
  flags.AddBool("loop", &r.loop, "start over at the end");
  flags.AddBool("bind", &bind, "bind instead of connect");
  flags.AddDouble("delay", &r.start_delay_seconds,
                  "seconds to wait before the first frame");
  flags.AddInt("max-frames", &r.max_frames,
               "stop after this many (0: no limit)");
  flags.AddDouble("amc-fps", &amc_fps, "frame rate of AMC files");
  std::string as;
  bool lz4 = false;
  flags.AddString("as", &as,
                  "send as a vendor stream: vmc, rokoko, natnet, mvn (--to "
                  "udp://HOST:PORT)");
  flags.AddBool("lz4", &lz4, "with --as rokoko: LZ4-compress each datagram");
  SenderFlags sender;
  sender.Register(&flags);
  if (int rc = sender.Parse(&flags, args); rc >= 0) return rc;
  if (to.empty()) return flags.UsageError("--to is required");
  if (!as.empty())
    return ReplayAs(flags, r, as, lz4, to, amc_fps, sender.joint_map);
  if (std::string e = EndpointError("to", to); !e.empty()) {
    return flags.UsageError(e);
  }
  if (flags.positional().empty()) return flags.UsageError("no FILE given");
  if (!(r.rate >= 0)) return flags.UsageError("--rate must be >= 0");
  if (r.session.empty() || r.session.size() > kMaxSessionName) {
    return flags.UsageError("--session must be 1-128 characters");
  }
  CurveOptions curve;
  if (int rc = sender.LoadCurve(flags, &curve); rc >= 0) return rc;
  std::vector<Motion> motions;
  for (const std::string& path : flags.positional()) {
    StatusOr<LoadedBody> b = LoadBody(path, amc_fps, 0, sender.joint_map.get());
    if (!b.ok()) {
      std::fprintf(stderr, "error: %s\n", b.status().ToString().c_str());
      return kExitBadInput;
    }
    motions.push_back(std::move(b->motion));
  }
  FramePublisher pub;
  PublisherOptions p = ClientPublisherOptions(to, !bind, curve);
  p.nodrop = true;  // --rate 0 waits for the service instead of dropping
  if (Status st = pub.Open(p); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  ReplayStats stats;
  Status st = Replay(motions, r, &pub, &g_stop, &stats);
  pub.Close();
  std::fprintf(stderr,
               "replayed %llu frames (%llu dropped) of %zu file(s) as '%s'\n",
               static_cast<unsigned long long>(stats.frames_sent),
               static_cast<unsigned long long>(stats.frames_dropped),
               motions.size(), r.session.c_str());
  if (!st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  return kExitOk;
}

}  // namespace kinematch::tools
