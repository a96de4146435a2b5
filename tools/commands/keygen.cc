// tools/commands/keygen.cc: `kinematch keygen NAME`, a CURVE key pair for
// serve, replay and watch (docs/wire.md, "Security: CURVE").
#include <cstdio>

#include "stream/curve.h"
#include "tools/cli/flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {

int RunKeygen(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch keygen NAME",
      "Writes a fresh ZeroMQ CURVE key pair: NAME.public and NAME.secret "
      "(mode 0600),\neach one line of 40 Z85 characters as zmq_curve_keypair "
      "makes them. Existing\nfiles are never replaced. The server's secret "
      "goes to `serve --curve-secret`,\nits public key to clients' "
      "`--curve-server`; a client's public key goes into\nthe folder of "
      "`serve --curve-authorized`.");
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  if (flags.positional().size() != 1) {
    return flags.UsageError("give exactly one NAME");
  }
  const std::string& name = flags.positional()[0];
  std::string pub;
  if (Status st = WriteCurveKeyPair(name, &pub); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    return kExitBadInput;
  }
  std::printf("%s.public  %s\n%s.secret  (mode 0600)\n", name.c_str(),
              pub.c_str(), name.c_str());
  return kExitOk;
}

}  // namespace kinematch::tools
