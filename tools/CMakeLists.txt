# The viewer page and script, embedded as string literals (tools/viewer).
set(KINEMATCH_VIEWER_HEADER ${CMAKE_CURRENT_BINARY_DIR}/gen/tools/viewer_assets.h)
add_custom_command(
  OUTPUT ${KINEMATCH_VIEWER_HEADER}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/gen/tools
  COMMAND ${CMAKE_COMMAND}
          -DHTML=${CMAKE_CURRENT_SOURCE_DIR}/viewer/viewer.html
          -DJS=${CMAKE_CURRENT_SOURCE_DIR}/viewer/viewer.js
          -DOUT=${KINEMATCH_VIEWER_HEADER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/viewer/embed.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/viewer/viewer.html
          ${CMAKE_CURRENT_SOURCE_DIR}/viewer/viewer.js
          ${CMAKE_CURRENT_SOURCE_DIR}/viewer/embed.cmake
  COMMENT "embedding the viewer page"
  VERBATIM)

add_executable(kinematch
  kinematch_main.cc
  flags.cc
  search_flags.cc
  common.cc
  json.cc
  cmd_build_query.cc
  cmd_match.cc
  cmd_reconstruct.cc
  cmd_info.cc
  cmd_eval.cc
  eval.cc
  cmd_serve.cc
  cmd_proxy.cc
  cmd_replay.cc
  cmd_watch.cc
  cmd_bench.cc
  cmd_plot.cc
  plot.cc
  plot_intervals.cc
  plot_match.cc
  plot_curves.cc
  plot_pareto.cc
  cmd_view.cc
  live_view.cc
  viewer_data.cc
  ${KINEMATCH_VIEWER_HEADER}
  cmd_keygen.cc
  svg.cc
  bench_retrieval.cc
)
find_package(nlohmann_json REQUIRED)
target_include_directories(kinematch PRIVATE ${PROJECT_SOURCE_DIR}
  ${CMAKE_CURRENT_BINARY_DIR}/gen)
# cpp-httplib (Debian libcpp-httplib-dev: a shared library, found through
# pkg-config) serves `watch --http`.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(KINEMATCH_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
target_link_libraries(kinematch PRIVATE Threads::Threads PkgConfig::KINEMATCH_HTTPLIB kinematch::stream kinematch::adapters kinematch::core kinematch_warnings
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
