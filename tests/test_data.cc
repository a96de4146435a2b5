#include "tests/test_data.h"

#include <cstdlib>
#include <filesystem>
#include <unistd.h>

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

}  // namespace kinematch::testing
