// adapters/version.h: the version of this kinematch build.
//
// KinematchVersion() is the project version from the top-level
// CMakeLists.txt ("0.1.0"); `kinematch --version` prints it and SaveIndex
// records it in every index it writes (docs/index_format.md, section 14), so
// that `kinematch info INDEX` can say which build wrote a file.
//
// Thread safety: returns a static string.

#ifndef KINEMATCH_ADAPTERS_VERSION_H_
#define KINEMATCH_ADAPTERS_VERSION_H_

namespace kinematch {

const char* KinematchVersion();

}  // namespace kinematch

#endif  // KINEMATCH_ADAPTERS_VERSION_H_
