# The live path: wire codec, session validation, end-to-end over loopback.
kinematch_test(stream_test
  SOURCES
    wire_codec_test.cc
    session_manager_test.cc
    service_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core)
# Production operation: shards, proxy, index swap, metrics, drain.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB_TEST REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json REQUIRED)
kinematch_test(prod_test
  SOURCES prod_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core
       PkgConfig::HTTPLIB_TEST nlohmann_json::nlohmann_json)
