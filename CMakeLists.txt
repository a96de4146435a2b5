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
option(KINEMATCH_SANITIZE
  "Build every target with ASan + UBSan (tools/sanitize.sh: build-asan/)" OFF)
option(KINEMATCH_FUZZ
  "Build the libFuzzer harnesses of tests/fuzz (clang only; implies KINEMATCH_SANITIZE)" OFF)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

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

add_subdirectory(core)
add_subdirectory(adapters)
add_subdirectory(stream)
if(KINEMATCH_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(KINEMATCH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
