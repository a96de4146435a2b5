#include "adapters/version.h"

#ifndef KINEMATCH_VERSION_STRING
#error "KINEMATCH_VERSION_STRING is set by adapters/CMakeLists.txt"
#endif

namespace kinematch {

const char* KinematchVersion() { return KINEMATCH_VERSION_STRING; }

}  // namespace kinematch
