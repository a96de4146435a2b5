# End-to-end tests of the kinematch CLI on real data.
kinematch_test(tools_test
  SOURCES cli_test.cc
    plot_test.cc
    curve_cli_test.cc
  LIBS kinematch::adapters kinematch::core)
add_dependencies(tools_test kinematch)
