// tests/test_data.h: where tests find the real data and the built tools.
#ifndef KINEMATCH_TESTS_TEST_DATA_H_
#define KINEMATCH_TESTS_TEST_DATA_H_

#include <string>

namespace kinematch::testing {

// $KINEMATCH_DATA if set, else ../shared/data beside the checkout.
std::string DataDir();
// DataDir() + "/" + relative.
std::string DataPath(const std::string& relative);
// A fresh, empty temporary directory for this test process.
std::string TempDir();
// build/bin/kinematch of this build tree.
std::string KinematchBinary();

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_TEST_DATA_H_
