# kinematch::stream: the live service. Only frame_subscriber and
# match_publisher see ZeroMQ; the session manager and the service loop are
# plain objects around core::LiveAnalyzer. spdlog is used here and in tools/.
find_package(cppzmq REQUIRED)
find_package(spdlog REQUIRED)

add_library(kinematch_stream
  frame_subscriber.cc
  match_publisher.cc
  session_manager.cc
  service.cc
  replayer.cc
  curve.cc
)
add_library(kinematch::stream ALIAS kinematch_stream)
target_include_directories(kinematch_stream PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(kinematch_stream PUBLIC cxx_std_17)
target_link_libraries(kinematch_stream
  PUBLIC kinematch::wire kinematch::adapters kinematch::core cppzmq
         spdlog::spdlog Threads::Threads
  PRIVATE kinematch_warnings)
