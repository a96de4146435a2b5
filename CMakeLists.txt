cmake_minimum_required(VERSION 3.18)
project(kinematch VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(KINEMATCH_TOP_LEVEL OFF)
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(KINEMATCH_TOP_LEVEL ON)
endif()
option(KINEMATCH_BUILD_TESTS "Build the GoogleTest suites" ${KINEMATCH_TOP_LEVEL})
option(KINEMATCH_BUILD_TOOLS "Build the kinematch CLI" ${KINEMATCH_TOP_LEVEL})
option(KINEMATCH_BUILD_BENCHMARKS "Build Google Benchmark micro-benchmarks" ${KINEMATCH_TOP_LEVEL})
option(KINEMATCH_NATIVE "Compile with -march=native" OFF)
option(KINEMATCH_THREAD_SAFETY_ERRORS
  "Make clang's -Wthread-safety warnings errors (tools/scripts/sanitize.sh)" OFF)
option(KINEMATCH_SANITIZE
  "Build every target with ASan + UBSan (tools/scripts/sanitize.sh: build-asan/)" OFF)
option(KINEMATCH_FUZZ
  "Build the libFuzzer harnesses of tests/fuzz (clang only; implies KINEMATCH_SANITIZE)" OFF)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
include(GNUInstallDirs)
# Installed headers live under include/kinematch and are included as
# "core/database.h", "adapters/index_file.h", ... (as inside the tree).
set(KINEMATCH_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/kinematch)
set(KINEMATCH_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/kinematch)

# Sanitizers and fuzzing apply to every target below (libraries included, so
# that the fuzzers see coverage and ASan sees every access).
if(KINEMATCH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "KINEMATCH_FUZZ needs clang (libFuzzer): "
                        "-DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(KINEMATCH_SANITIZE ON)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(KINEMATCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined
                      -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(Threads REQUIRED)

# Warnings for our own targets only (never via CMAKE_CXX_FLAGS).
add_library(kinematch_warnings INTERFACE)
target_compile_options(kinematch_warnings INTERFACE -Wall -Wextra)
if(KINEMATCH_NATIVE)
  target_compile_options(kinematch_warnings INTERFACE -march=native)
endif()
# Clang checks the locks of core/thread_annotations.h (GUARDED_BY, REQUIRES)
# at compile time; gcc has no such analysis.
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  target_compile_options(kinematch_warnings INTERFACE -Wthread-safety)
  if(KINEMATCH_THREAD_SAFETY_ERRORS)
    target_compile_options(kinematch_warnings INTERFACE -Werror=thread-safety)
  endif()
endif()

include(${PROJECT_SOURCE_DIR}/cmake/KinematchLibrary.cmake)
add_subdirectory(core)
add_subdirectory(adapters)
add_subdirectory(stream)
if(KINEMATCH_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
# The Python module (python/, `import kinematch`): on by default when
# pybind11 and an interpreter with its headers are found (setup.sh installs
# pybind11-dev, python3-dev); /usr/bin/python3 is preferred (Debian's numpy
# and pytest are its). Not in the sanitizer build.
set(KINEMATCH_PYTHON_DEFAULT OFF)
if(KINEMATCH_BUILD_TOOLS AND NOT KINEMATCH_SANITIZE)
  if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python 3 QUIET COMPONENTS Interpreter Development.Module)
  if(Python_FOUND)
    find_package(pybind11 CONFIG QUIET)
    set(KINEMATCH_PYTHON_DEFAULT ${pybind11_FOUND})
  endif()
endif()
option(KINEMATCH_BUILD_PYTHON "Build the kinematch Python module"
  ${KINEMATCH_PYTHON_DEFAULT})
if(KINEMATCH_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(KINEMATCH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---------------------------------------------------------------------------
# Install: `cmake --install build --prefix P` gives P/bin/kinematch, the
# headers under P/include/kinematch, the static libraries, the CMake package
# (find_package(kinematch): kinematch::core, ::adapters, ::wire, ::stream),
# kinematch.pc, the LICENSE, a bash completion and (with help2man) a man page.
include(CMakePackageConfigHelpers)
install(TARGETS kinematch_core kinematch_adapters kinematch_wire
                kinematch_stream kinematch_vendor
  EXPORT kinematchTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${KINEMATCH_INSTALL_INCLUDEDIR})
foreach(dir core adapters stream)
  install(DIRECTORY ${dir}/ DESTINATION ${KINEMATCH_INSTALL_INCLUDEDIR}/${dir}
    FILES_MATCHING PATTERN "*.h")
endforeach()
install(FILES ${KINEMATCH_WIRE_GEN_HEADER}
  DESTINATION ${KINEMATCH_INSTALL_INCLUDEDIR}/adapters/wire)
install(EXPORT kinematchTargets
  NAMESPACE kinematch::
  DESTINATION ${KINEMATCH_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/kinematchConfig.cmake.in
  ${PROJECT_BINARY_DIR}/kinematchConfig.cmake
  INSTALL_DESTINATION ${KINEMATCH_INSTALL_CMAKEDIR})
# 0.x: a minor release may break the API, so only the same minor matches.
write_basic_package_version_file(
  ${PROJECT_BINARY_DIR}/kinematchConfigVersion.cmake
  VERSION ${PROJECT_VERSION}
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/kinematchConfig.cmake
              ${PROJECT_BINARY_DIR}/kinematchConfigVersion.cmake
  DESTINATION ${KINEMATCH_INSTALL_CMAKEDIR})
file(RELATIVE_PATH KINEMATCH_PC_TO_PREFIX
  /p/${CMAKE_INSTALL_LIBDIR}/pkgconfig /p)
configure_file(cmake/kinematch.pc.in ${PROJECT_BINARY_DIR}/kinematch.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/kinematch.pc
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(FILES LICENSE NOTICE DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/kinematch)

# The sanitizer build (tools/scripts/sanitize.sh) leaves it out: its static libraries
# need the sanitizer runtimes, which a plain consumer does not link; the
# Release suite runs it.
if(KINEMATCH_BUILD_TESTS AND KINEMATCH_BUILD_TOOLS AND NOT KINEMATCH_SANITIZE)
  # Installs into build/install-test and builds examples/consumer against it.
  add_test(NAME install_consumer
    COMMAND ${CMAKE_COMMAND}
      -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
      -DDATA_DIR=${PROJECT_SOURCE_DIR}/../shared/data
      -DCXX=${CMAKE_CXX_COMPILER} -DLAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}
      -DVERSION=${PROJECT_VERSION} -DLIBDIR=${CMAKE_INSTALL_LIBDIR}
      -P ${PROJECT_SOURCE_DIR}/cmake/InstallConsumerTest.cmake)
  set_tests_properties(install_consumer PROPERTIES
    TIMEOUT 900 SKIP_REGULAR_EXPRESSION "SKIPPED:")
endif()
