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
  svg.cc
  bench_retrieval.cc
)
target_include_directories(kinematch PRIVATE ${PROJECT_SOURCE_DIR})
find_package(nlohmann_json REQUIRED)
target_link_libraries(kinematch PRIVATE kinematch::stream kinematch::adapters kinematch::core kinematch_warnings
  nlohmann_json::nlohmann_json)

install(TARGETS kinematch RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES kinematch.bash-completion
  DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
  RENAME kinematch)
# The man page is made from `kinematch --help` and `--version` by Debian's
# help2man, when it is installed (tools/setup.sh installs it).
find_program(KINEMATCH_HELP2MAN help2man)
if(KINEMATCH_HELP2MAN)
  set(KINEMATCH_MAN ${PROJECT_BINARY_DIR}/kinematch.1)
  add_custom_command(
    OUTPUT ${KINEMATCH_MAN}
    COMMAND ${KINEMATCH_HELP2MAN} --no-info --no-discard-stderr
            --name "real-time motion retrieval by kinetic intervals"
            --output ${KINEMATCH_MAN} $<TARGET_FILE:kinematch>
    DEPENDS kinematch
    COMMENT "help2man: kinematch.1"
    VERBATIM)
  add_custom_target(kinematch_man ALL DEPENDS ${KINEMATCH_MAN})
  install(FILES ${KINEMATCH_MAN} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endif()
