# The live path: session validation, end-to-end over loopback (the wire
# codec is tested beside adapters/wire: tests/adapters/wire).

kinematch_test(stream_test
  SOURCES
    session_manager_test.cc
    session_status_test.cc
    frame_subscriber_test.cc
    service_test.cc
    curve_test.cc
    glog_to_spdlog_test.cc
    fuzz_regression_test.cc
    lockstep_test.cc
    osc_out_test.cc
    options_test.cc
    live_matcher_test.cc
    bridge_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core)
# Production operation: shards, proxy, index swap, metrics, drain.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB_TEST REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json REQUIRED)
kinematch_test(prod_test
  SOURCES
    shard_test.cc
    shard_router_test.cc
    proxy_test.cc
    index_watcher_test.cc
    metrics_test.cc
    http_server_test.cc
    service_drain_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core
       PkgConfig::HTTPLIB_TEST nlohmann_json::nlohmann_json)
# The in-process door (Service::Inject, ServiceOptions::local_sink) that the
# WebSocket gateway uses, against the service's own ZeroMQ PUB.
kinematch_test(service_inject_test
  SOURCES service_inject_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core)
