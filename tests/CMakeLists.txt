find_package(GTest REQUIRED)
include(GoogleTest)

# Where the real data lives when $KINEMATCH_DATA is not set.
set(KINEMATCH_DEFAULT_DATA "${PROJECT_SOURCE_DIR}/../shared/data")

# kinematch_test(NAME SOURCES... LIBS ...): one GoogleTest binary per folder.
function(kinematch_test name)
  cmake_parse_arguments(KT "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${KT_SOURCES} ${PROJECT_SOURCE_DIR}/tests/test_data.cc)
  target_link_libraries(${name} PRIVATE ${KT_LIBS} GTest::gtest GTest::gtest_main kinematch_warnings)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  # C++17 even when no kinematch library brings it (clang 14 defaults to 14).
  target_compile_features(${name} PRIVATE cxx_std_17)
  target_compile_definitions(${name} PRIVATE
    KINEMATCH_DEFAULT_DATA="${KINEMATCH_DEFAULT_DATA}"
    KINEMATCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    KINEMATCH_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(core)
add_subdirectory(adapters)
if(KINEMATCH_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
add_subdirectory(stream)
if(KINEMATCH_FUZZ)
  add_subdirectory(fuzz)
endif()
