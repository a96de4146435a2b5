# kinematch::stream: the live service. Only frame_subscriber,
# match_publisher and proxy see ZeroMQ, only http_server sees Boost.Beast, only osc_out sees liblo; the
# session manager and the service loop are plain objects around
# core::LiveAnalyzer. spdlog is used here and in tools/.
find_package(cppzmq REQUIRED)
find_package(spdlog REQUIRED)
# glog: what Ceres logs through (stream/glog_to_spdlog.h routes it).
find_package(glog REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(PkgConfig REQUIRED)
# Boost.Beast/Asio (Debian libboost-dev, header-only) serves HTTP and
# WebSockets (http_server.cc, the only file that includes it).
find_package(Boost 1.71 REQUIRED)
# liblo (Debian liblo-dev) writes and sends OSC for --osc-out (osc_out.cc).
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)

kinematch_library(stream
  frame_subscriber.cc
  match_publisher.cc
  session_manager.cc
  service.cc
  live_matcher.cc
  shard.cc
  shard_router.cc
  proxy.cc
  index_watcher.cc
  metrics.cc
  http_server.cc
  replayer.cc
  curve.cc
  glog_to_spdlog.cc
  osc_out.cc
  bridge.cc
)
target_link_libraries(kinematch_stream
  PUBLIC kinematch::wire kinematch::adapters kinematch::vendor kinematch::core
         cppzmq
         spdlog::spdlog Threads::Threads glog::glog
  PRIVATE $<BUILD_INTERFACE:kinematch_warnings> nlohmann_json::nlohmann_json
          Boost::headers PkgConfig::LIBLO)
