// kinematch: the command-line front end. `kinematch COMMAND --help` (or
// `kinematch help COMMAND`) for each; `kinematch --version` (or `version`)
// prints the build's version.
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "adapters/version.h"
#include "tools/cli/flags.h"
#include "tools/commands/commands.h"

namespace kinematch::tools {
namespace {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>&);
};

const Command kCommands[] = {
    {"build", "build an index over motion files", RunBuild},
    {"query", "rank database motions against a query file", RunQuery},
    {"match", "distance between two motion files", RunMatch},
    {"reconstruct", "rebuild a motion from its kinetic-interval features",
     RunReconstruct},
    {"info", "describe a motion file or an index", RunInfo},
    {"eval", "retrieval quality (P@1, P@5, mAP) on a labelled split", RunEval},
    {"serve", "live service: frames in over ZeroMQ, matches out", RunServe},
    {"proxy", "XSUB/XPUB forwarder in front of sharded services", RunProxy},
    {"replay", "publish BVH/AMC files as a live frame stream", RunReplay},
    {"watch", "print the matches a service publishes", RunWatch},
    {"bench", "benchmark workloads (stream, ...)", RunBench},
    {"plot", "SVG figures: intervals, match, curves", RunPlot},
    {"view", "self-contained HTML viewer: 3D skeletons of a query and matches",
     RunView},
    {"keygen", "write a CURVE key pair (NAME.public, NAME.secret)", RunKeygen},
    {"bridge", "VMC, Rokoko, NatNet or MVN stream in, frames out", RunBridge},
};

void PrintUsage(std::FILE* out) {
  std::fprintf(out,
               "usage: kinematch COMMAND [options]\n\n"
               "Motion retrieval by kinetic intervals (Huang et al., ICMI "
               "2012).\n\ncommands:\n");
  PrintSummaries(out, kCommands, 12);
  std::fprintf(out,
               "  %-12s %s\n  %-12s %s\n\n"
               "`kinematch COMMAND --help` or `kinematch help COMMAND` "
               "describes each.\n",
               "help", "help CMD: that command's options", "version",
               "print the version (also --version)");
}

int UnknownCommand(const std::string& name) {
  std::fprintf(stderr, "error: unknown command '%s'\n\n", name.c_str());
  PrintUsage(stderr);
  return kExitUsage;
}

// `kinematch ARGS...`: the command named by argv[1] on the rest.
int Main(int argc, char** argv) {
  if (argc < 2) {
    PrintUsage(stderr);
    return kExitUsage;
  }
  const std::string name = argv[1];
  if (name == "--version" || name == "version") {
    std::printf("kinematch %s\n", KinematchVersion());
    return kExitOk;
  }
  if (name == "--help" || name == "-h" || name == "help") {
    if (argc >= 3) {
      // `help CMD [SUB]` is `CMD [SUB] --help` (plot and bench have
      // subcommands).
      const Command* c = FindByName(kCommands, argv[2]);
      if (c == nullptr) return UnknownCommand(argv[2]);
      std::vector<std::string> args(argv + 3, argv + argc);
      args.push_back("--help");
      return c->run(args);
    }
    PrintUsage(stdout);
    return kExitOk;
  }
  std::vector<std::string> args(argv + 2, argv + argc);
  if (const Command* c = FindByName(kCommands, name)) return c->run(args);
  return UnknownCommand(name);
}

}  // namespace
}  // namespace kinematch::tools

int main(int argc, char** argv) { return kinematch::tools::Main(argc, argv); }
