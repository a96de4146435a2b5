# The live path: wire codec, session validation, end-to-end over loopback.
kinematch_test(stream_test
  SOURCES
    wire_codec_test.cc
    session_manager_test.cc
    service_test.cc
    curve_test.cc
    fuzz_regression_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core)
