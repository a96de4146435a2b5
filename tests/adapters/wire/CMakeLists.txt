# adapters/wire: the codec's round trips and damaged buffers, and old
# clients against the current schema.

# A client built from the wire schema before SessionStatus (v1.1): its
# generated code, in namespace kinematch::wire_v1_1, plays the old client.
if(TARGET flatbuffers::flatc)
  set(KINEMATCH_OLD_FLATC flatbuffers::flatc)
else()
  find_program(KINEMATCH_OLD_FLATC flatc REQUIRED)
endif()
set(KINEMATCH_OLD_WIRE_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen/tests/adapters/wire)
set(KINEMATCH_OLD_WIRE_HEADER ${KINEMATCH_OLD_WIRE_DIR}/wire_v1_1_generated.h)
add_custom_command(
  OUTPUT ${KINEMATCH_OLD_WIRE_HEADER}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${KINEMATCH_OLD_WIRE_DIR}
  COMMAND ${KINEMATCH_OLD_FLATC} --cpp --scoped-enums -o ${KINEMATCH_OLD_WIRE_DIR}
          ${CMAKE_CURRENT_SOURCE_DIR}/wire_v1_1.fbs
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/wire_v1_1.fbs
  COMMENT "flatc: generating the v1.1 wire header (compatibility test)"
  VERBATIM)

kinematch_test(wire_test
  SOURCES
    wire_codec_test.cc
    wire_compat_test.cc
    ${KINEMATCH_OLD_WIRE_HEADER}
  LIBS kinematch::wire kinematch::adapters kinematch::core)
target_include_directories(wire_test PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/gen)
