# kinematch::adapters: file formats (BVH, ASF/AMC), joint maps, the index
# file and the FlatBuffers wire schema. Depends on core only (and, inside
# joint_map.cc, on the header-only nlohmann-json for JSON joint-map files).
find_package(nlohmann_json REQUIRED)
kinematch_library(adapters
  text_scanner.cc
  bvh_reader.cc
  asf_amc_reader.cc
  joint_map.cc
  motion_io.cc
  crc32c.cc
  mapped_file.cc
  index_file.cc
  version.cc
)
target_link_libraries(kinematch_adapters
  PUBLIC kinematch::core
  PRIVATE $<BUILD_INTERFACE:kinematch_warnings>
          $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
# Only version.cc sees the version, so a version bump recompiles one file.
set_source_files_properties(version.cc PROPERTIES
  COMPILE_DEFINITIONS KINEMATCH_VERSION_STRING="${PROJECT_VERSION}")
add_subdirectory(wire)
# The generated wire header, for the install rule in the top-level file.
set(KINEMATCH_WIRE_GEN_HEADER ${KINEMATCH_WIRE_GEN_HEADER} PARENT_SCOPE)
add_subdirectory(vendor)
