#include "tests/test_data.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

namespace kinematch::testing {

std::string DataDir() {
  const char* env = std::getenv("KINEMATCH_DATA");
  if (env != nullptr && env[0] != '\0') return env;
  return KINEMATCH_DEFAULT_DATA;
}

std::string DataPath(const std::string& relative) {
  return DataDir() + "/" + relative;
}

std::string TempDir() {
  static const std::string dir = [] {
    std::string base = std::filesystem::temp_directory_path().string() +
                       "/kinematch_test_" + std::to_string(::getpid());
    std::filesystem::remove_all(base);
    std::filesystem::create_directories(base);
    return base;
  }();
  return dir;
}

std::string KinematchBinary() {
  return std::string(KINEMATCH_BINARY_DIR) + "/bin/kinematch";
}

namespace {
std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
}  // namespace

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)),
                     std::istreambuf_iterator<char>());
}

void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

RunResult Kinematch(const std::vector<std::string>& args) {
  static int counter = 0;
  const std::string base = TempDir() + "/run" + std::to_string(++counter);
  std::string cmd = Quote(KinematchBinary());
  for (const std::string& a : args) cmd += " " + Quote(a);
  cmd += " >" + Quote(base + ".out") + " 2>" + Quote(base + ".err") +
         " </dev/null";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = ReadAll(base + ".out");
  r.err = ReadAll(base + ".err");
  return r;
}

std::string Describe(const RunResult& r) {
  return "exit " + std::to_string(r.code) + "\nstdout:\n" + r.out +
         "\nstderr:\n" + r.err;
}

}  // namespace kinematch::testing
