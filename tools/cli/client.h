// tools/cli/client.h: what the commands that connect to a service (replay,
// bridge, watch) share: the client's CURVE key flags, the flags of a frame
// sender and the options of the frame publisher they send with.
//
// Thread safety: none needed (used once per process, before any thread).

#ifndef KINEMATCH_TOOLS_CLI_CLIENT_H_
#define KINEMATCH_TOOLS_CLI_CLIENT_H_

#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "stream/curve.h"
#include "stream/match_publisher.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"

namespace kinematch::tools {

// --curve-server FILE --curve-secret FILE: a client's CURVE keys
// (stream/curve.h, docs/operations.md); both or neither.
struct CurveClientFlags {
  std::string server, secret;

  void Register(Flags* flags) {
    flags->AddString(
        "curve-server", &server,
        "CURVE: the server's public key file; with --curve-secret");
    flags->AddString("curve-secret", &secret,
                     "CURVE: this client's secret key file");
  }
  // A usage message, or "" when the two flags go together.
  std::string Check() const {
    if (server.empty() != secret.empty()) {
      return "--curve-server and --curve-secret go together";
    }
    return "";
  }
  // The client's CURVE options read from the two files; the default
  // (CURVE off) without the flags. An error names a file that is missing or
  // not a key. REQUIRES: Check() is "".
  StatusOr<CurveOptions> Load() const {
    if (server.empty()) return CurveOptions();
    return CurveClientFromFiles(server, secret);
  }
};

// The flags of a command that sends frames (replay, bridge): --joint-map
// for its motion sources, then the client's CURVE keys.
struct SenderFlags {
  JointMapFlag joint_map;
  CurveClientFlags curve;

  void Register(Flags* flags) {
    joint_map.Register(flags);
    curve.Register(flags);
  }
  // Parses args, then reads the joint map. -1 to go on, or the exit code
  // (after the usage or the error is printed).
  int Parse(Flags* flags, const std::vector<std::string>& args) {
    if (int rc = flags->Parse(args); rc >= 0) return rc;
    return joint_map.Load();
  }
  // The CURVE options into *out. -1 to go on, or the exit code: a usage
  // error when the two flags are apart, kExitBadInput (the error printed)
  // when a key file is missing or not a key.
  int LoadCurve(const Flags& flags, CurveOptions* out) const {
    if (std::string e = curve.Check(); !e.empty()) return flags.UsageError(e);
    StatusOr<CurveOptions> c = curve.Load();
    if (!c.ok()) {
      std::fprintf(stderr, "error: %s\n", c.status().ToString().c_str());
      return kExitBadInput;
    }
    *out = std::move(c).value();
    return -1;
  }
};

// The frame publisher of a client command (replay, bridge): to `endpoint`,
// connecting unless `connect` is false, up to 10,000 frames queued and
// 2 s to flush them on close.
inline PublisherOptions ClientPublisherOptions(const std::string& endpoint,
                                               bool connect,
                                               const CurveOptions& curve) {
  PublisherOptions p;
  p.endpoint = endpoint;
  p.connect = connect;
  p.sndhwm = 10000;
  p.linger_ms = 2000;
  p.curve = curve;
  return p;
}

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_CLIENT_H_
