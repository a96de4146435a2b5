// tools/bench/bench.cc: what every `kinematch bench` workload shares.
#include "tools/bench/bench.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <sstream>
#include <thread>

#include "tools/cli/common.h"

namespace kinematch::tools {

void PrintMachine() {
  char host[256] = "?";
  gethostname(host, sizeof(host) - 1);
  std::string model = "?";
  {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("model name", 0) == 0) {
        model = line.substr(line.find(':') + 2);
        break;
      }
    }
  }
  double mem_gib = 0;
  {
    std::ifstream in("/proc/meminfo");
    std::string key;
    long kb = 0;
    in >> key >> kb;
    mem_gib = kb / 1048576.0;
  }
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  std::printf("kinematch bench\n");
  std::printf("date:      %s\n", date);
  std::printf("host:      %s, %u hardware threads, %s, %.1f GiB RAM\n", host,
              std::thread::hardware_concurrency(), model.c_str(), mem_gib);
}

// Writes one object as a line to --json, if given.
void WriteJsonLine(BenchContext* ctx, const Json& row) {
  if (ctx->json == nullptr) return;
  std::fprintf(ctx->json, "%s\n", JsonDump(row).c_str());
  std::fflush(ctx->json);
}

double PeakRssMiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // KiB on Linux
}

double CurrentRssMiB() {
  std::ifstream in("/proc/self/statm");
  long pages = 0, resident = 0;
  in >> pages >> resident;
  return resident * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1 << 20);
}

int DefaultThreads() {
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> out;
  for (const std::string& item : SplitComma(s)) {
    out.push_back(std::atoi(item.c_str()));
  }
  return out;
}

std::vector<std::string> SplitArgs(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (in >> item) out.push_back(item);
  return out;
}

std::string SelfExe() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  return n > 0 ? std::string(buf, n) : std::string("kinematch");
}
}  // namespace kinematch::tools
