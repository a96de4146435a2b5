add_executable(kinematch
  kinematch_main.cc
)
target_link_libraries(kinematch PRIVATE kinematch::adapters kinematch::core kinematch_warnings)
