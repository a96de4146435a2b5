// tests/test_data.h: where tests find the real data and the built tools.
#ifndef KINEMATCH_TESTS_TEST_DATA_H_
#define KINEMATCH_TESTS_TEST_DATA_H_

#include <string>
#include <vector>

namespace kinematch::testing {

// $KINEMATCH_DATA if set, else ../shared/data beside the checkout.
std::string DataDir();
// DataDir() + "/" + relative.
std::string DataPath(const std::string& relative);
// A fresh, empty temporary directory for this test process.
std::string TempDir();
// build/bin/kinematch of this build tree.
std::string KinematchBinary();

// A finished process: exit code (128 + signal when killed) and its output.
struct RunResult {
  int code = -1;
  std::string out, err;
};
// Runs build/bin/kinematch with `args` (no shell expansion: each argument is
// quoted), stdin from /dev/null, capturing stdout and stderr.
RunResult Kinematch(const std::vector<std::string>& args);
// "exit N / stdout / stderr", for assertion messages.
std::string Describe(const RunResult& r);
// Whole file as bytes ("" if unreadable); and its inverse.
std::string ReadAll(const std::string& path);
void WriteAll(const std::string& path, const std::string& bytes);

#define EXPECT_CONTAINS(text, part)                          \
  EXPECT_NE(std::string(text).find(part), std::string::npos) \
      << "\"" << (text) << "\" does not contain \"" << (part) << "\""

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_TEST_DATA_H_
