# The live path: wire codec, session validation, end-to-end over loopback.

# A client built from the wire schema before SessionStatus (v1.1): its
# generated code, in namespace kinematch::wire_v1_1, plays the old client.
if(TARGET flatbuffers::flatc)
  set(KINEMATCH_OLD_FLATC flatbuffers::flatc)
else()
  find_program(KINEMATCH_OLD_FLATC flatc REQUIRED)
endif()
set(KINEMATCH_OLD_WIRE_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen/tests/stream)
set(KINEMATCH_OLD_WIRE_HEADER ${KINEMATCH_OLD_WIRE_DIR}/wire_v1_1_generated.h)
add_custom_command(
  OUTPUT ${KINEMATCH_OLD_WIRE_HEADER}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${KINEMATCH_OLD_WIRE_DIR}
  COMMAND ${KINEMATCH_OLD_FLATC} --cpp --scoped-enums -o ${KINEMATCH_OLD_WIRE_DIR}
          ${CMAKE_CURRENT_SOURCE_DIR}/wire_v1_1.fbs
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/wire_v1_1.fbs
  COMMENT "flatc: generating the v1.1 wire header (compatibility test)"
  VERBATIM)

kinematch_test(stream_test
  SOURCES
    wire_codec_test.cc
    wire_compat_test.cc
    ${KINEMATCH_OLD_WIRE_HEADER}
    session_manager_test.cc
    session_status_test.cc
    frame_subscriber_test.cc
    service_test.cc
    curve_test.cc
    glog_to_spdlog_test.cc
    fuzz_regression_test.cc
    lockstep_test.cc
    live_matcher_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core)
target_include_directories(stream_test PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/gen)
# Production operation: shards, proxy, index swap, metrics, drain.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB_TEST REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json REQUIRED)
kinematch_test(prod_test
  SOURCES prod_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core
       PkgConfig::HTTPLIB_TEST nlohmann_json::nlohmann_json)
