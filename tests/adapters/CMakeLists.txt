kinematch_test(adapters_test
  SOURCES
    bvh_reader_test.cc
    asf_amc_reader_test.cc
    joint_map_test.cc
    motion_io_test.cc
    index_file_test.cc
    index_calibration_test.cc
    mapped_file_test.cc
    text_scanner_test.cc
  LIBS kinematch::adapters kinematch::core)

add_subdirectory(wire)
add_subdirectory(vendor)
