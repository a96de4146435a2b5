# End-to-end tests of the kinematch CLI on real data.
kinematch_test(tools_test
  SOURCES cli_test.cc
    plot_test.cc
  LIBS kinematch::adapters kinematch::core)
add_dependencies(tools_test kinematch)
# serve and proxy as processes: index changes on disk, shards behind proxies.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB_TOOLS_TEST REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json REQUIRED)
kinematch_test(serve_ops_test
  SOURCES serve_ops_test.cc
  LIBS PkgConfig::HTTPLIB_TOOLS_TEST nlohmann_json::nlohmann_json)
add_dependencies(serve_ops_test kinematch)
