// kinematch: the command-line front end. `kinematch COMMAND --help` for each.
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "tools/commands.h"
#include "tools/flags.h"

namespace {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>&);
};

const Command kCommands[] = {
    {"build", "build an index over motion files", kinematch::tools::RunBuild},
    {"query", "rank database motions against a query file",
     kinematch::tools::RunQuery},
    {"match", "distance between two motion files", kinematch::tools::RunMatch},
    {"reconstruct", "rebuild a motion from its kinetic-interval features",
     kinematch::tools::RunReconstruct},
    {"info", "describe a motion file or an index", kinematch::tools::RunInfo},
    {"eval", "retrieval quality (P@1, P@5, mAP) on a labelled split",
     kinematch::tools::RunEval},
    {"serve", "live service: frames in over ZeroMQ, matches out",
     kinematch::tools::RunServe},
    {"replay", "publish BVH/AMC files as a live frame stream",
     kinematch::tools::RunReplay},
    {"watch", "print the matches a service publishes",
     kinematch::tools::RunWatch},
    {"bench", "benchmark workloads (stream, ...)", kinematch::tools::RunBench},
    {"plot", "SVG figures: intervals, match, curves",
     kinematch::tools::RunPlot},
    {"keygen", "write a CURVE key pair (NAME.public, NAME.secret)",
     kinematch::tools::RunKeygen},
};

void PrintUsage(std::FILE* out) {
  std::fprintf(out,
               "usage: kinematch COMMAND [options]\n\n"
               "Motion retrieval by kinetic intervals (Huang et al., ICMI "
               "2012).\n\ncommands:\n");
  for (const Command& c : kCommands) {
    std::fprintf(out, "  %-12s %s\n", c.name, c.summary);
  }
  std::fprintf(out, "\n`kinematch COMMAND --help` describes each.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    PrintUsage(stderr);
    return kinematch::tools::kExitUsage;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    PrintUsage(stdout);
    return kinematch::tools::kExitOk;
  }
  std::vector<std::string> args(argv + 2, argv + argc);
  for (const Command& c : kCommands) {
    if (name == c.name) return c.run(args);
  }
  std::fprintf(stderr, "error: unknown command '%s'\n\n", name.c_str());
  PrintUsage(stderr);
  return kinematch::tools::kExitUsage;
}
