# kinematch::wire: the FlatBuffers wire schema (kinematch.fbs) and its codec.
# flatc generates kinematch_generated.h into the build tree at build time;
# consumers include it as "adapters/wire/kinematch_generated.h".
find_package(FlatBuffers REQUIRED CONFIG)

set(KINEMATCH_WIRE_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(KINEMATCH_WIRE_GEN_HEADER
    ${KINEMATCH_WIRE_GEN_DIR}/adapters/wire/kinematch_generated.h)
if(TARGET flatbuffers::flatc)
  set(KINEMATCH_FLATC flatbuffers::flatc)
else()
  find_program(KINEMATCH_FLATC flatc REQUIRED)
endif()
add_custom_command(
  OUTPUT ${KINEMATCH_WIRE_GEN_HEADER}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${KINEMATCH_WIRE_GEN_DIR}/adapters/wire
  COMMAND ${KINEMATCH_FLATC} --cpp --scoped-enums
          -o ${KINEMATCH_WIRE_GEN_DIR}/adapters/wire
          ${CMAKE_CURRENT_SOURCE_DIR}/kinematch.fbs
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/kinematch.fbs
  COMMENT "flatc: generating the kinematch wire header"
  VERBATIM)
add_custom_target(kinematch_wire_codegen DEPENDS ${KINEMATCH_WIRE_GEN_HEADER})

kinematch_library(wire wire_codec.cc ${KINEMATCH_WIRE_GEN_HEADER})
add_dependencies(kinematch_wire kinematch_wire_codegen)
target_include_directories(kinematch_wire PUBLIC
  $<BUILD_INTERFACE:${KINEMATCH_WIRE_GEN_DIR}>)
target_link_libraries(kinematch_wire
  PUBLIC kinematch::core flatbuffers::flatbuffers_shared
  PRIVATE $<BUILD_INTERFACE:kinematch_warnings>)
set(KINEMATCH_WIRE_GEN_HEADER ${KINEMATCH_WIRE_GEN_HEADER} PARENT_SCOPE)
