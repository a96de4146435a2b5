# kinematch::adapters: file formats (BVH, ASF/AMC), joint maps, the index
# file and the FlatBuffers wire schema. Depends on core only.
add_library(kinematch_adapters
  text_scanner.cc
  bvh_reader.cc
  asf_amc_reader.cc
  joint_map.cc
  motion_io.cc
  crc32c.cc
  mapped_file.cc
  index_file.cc
)
add_library(kinematch::adapters ALIAS kinematch_adapters)
target_include_directories(kinematch_adapters PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kinematch_adapters
  PUBLIC kinematch::core
  PRIVATE kinematch_warnings)
add_subdirectory(wire)
