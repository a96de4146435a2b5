// tools/commands/bridge.cc: `kinematch bridge`, a capture system's own UDP
// stream (VMC, Rokoko, NatNet, MVN) in, kinematch Frames out.
#include "stream/bridge.h"

#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>
#include <cstdio>

#include "adapters/vendor/vendor.h"
#include "stream/curve.h"
#include "tools/cli/client.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

namespace {
std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }
}  // namespace

int RunBridge(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch bridge --from SCHEME://HOST:PORT --to ENDPOINT "
      "[--session NAME] [--joint-map FILE]",
      "Receives a capture system's stream over UDP and publishes each subject "
      "as a\nsession of Frames to a service's frame endpoint, as `replay` "
      "does. Sources\n(docs/sources.md): vmc://HOST:39539 (VMC protocol), "
      "rokoko://HOST:14043\n(Rokoko Studio Live JSON v3), natnet://HOST:1511 "
      "(OptiTrack, multicast\n239.255.42.99 joined), mvn://HOST:9763 (Xsens "
      "MVN). HOST 0.0.0.0 listens\non every address. Sessions: the subject's "
      "name, NAME.subject with --session\n(an unnamed VMC performer: NAME or "
      "'vmc').");
  BridgeOptions o;
  std::string from, to, level = "info";
  flags.AddString("from", &from, "source URL, e.g. vmc://0.0.0.0:39539");
  flags.AddString("to", &to, "frame endpoint, e.g. tcp://127.0.0.1:5555");
  flags.AddString("session", &o.session,
                  "session name (unnamed subject) or prefix (named ones)");
  flags.AddString("interface", &o.interface,
                  "multicast: the local IPv4 address to join the group on");
  flags.AddDouble("fps", &o.fps,
                  "frame rate (0: the vendor's, else estimated from the "
                  "first frames)");
  flags.AddDouble("subject-timeout", &o.subject_timeout_seconds,
                  "seconds without frames before a subject is dropped");
  flags.AddDouble("log-every", &o.log_interval_seconds,
                  "seconds between drop logs of one reason");
  flags.AddDouble("stats-every", &o.stats_every_seconds,
                  "seconds between stats lines (0: at exit only)");
  flags.AddString("log-level", &level, "trace, debug, info, warn, error");
  SenderFlags sender;
  sender.Register(&flags);
  if (int rc = sender.Parse(&flags, args); rc >= 0) return rc;
  if (from.empty()) return flags.UsageError("--from is required");
  StatusOr<BridgeUrl> url = ParseBridgeUrl(from);
  if (!url.ok()) return flags.UsageError("--from " + url.status().message());
  o.from = *url;
  if (to.empty()) return flags.UsageError("--to is required");
  if (std::string e = EndpointError("to", to); !e.empty()) {
    return flags.UsageError(e);
  }
  if (!flags.positional().empty()) {
    return flags.UsageError("bridge takes no FILE arguments");
  }
  if (std::string e; !o.IsValid(&e)) return flags.UsageError(e);
  CurveOptions curve;
  if (int rc = sender.LoadCurve(flags, &curve); rc >= 0) return rc;
  if (const JointMap* map = sender.joint_map.get(); map != nullptr) {
    o.joint_map = std::make_shared<const JointMap>(*map);
  }
  spdlog::set_level(spdlog::level::from_str(level));
  StatusOr<std::unique_ptr<VendorDecoder>> decoder =
      MakeVendorDecoder(o.from.scheme);
  if (!decoder.ok()) return flags.UsageError(decoder.status().message());
  FramePublisher pub;
  if (Status st = pub.Open(ClientPublisherOptions(to, true, curve)); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  Bridge bridge(o, std::move(*decoder), &pub);
  if (Status st = bridge.Open(); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  spdlog::info("bridge: {}://{}:{} -> {}", o.from.scheme, o.from.host,
               bridge.port(), to);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  Status st = bridge.Run(&g_stop);
  pub.Close();
  std::fprintf(stderr, "%s\n", bridge.StatsLine().c_str());
  if (!st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  return kExitOk;
}

}  // namespace kinematch::tools
