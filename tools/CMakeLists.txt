add_executable(kinematch
  kinematch_main.cc
  flags.cc
  common.cc
  cmd_build_query.cc
  cmd_match.cc
  cmd_reconstruct.cc
  cmd_info.cc
  cmd_eval.cc
  cmd_serve.cc
  cmd_replay.cc
  cmd_watch.cc
  cmd_bench.cc
  cmd_plot.cc
  cmd_keygen.cc
  svg.cc
  bench_retrieval.cc
)
target_include_directories(kinematch PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(kinematch PRIVATE kinematch::stream kinematch::adapters kinematch::core kinematch_warnings)
