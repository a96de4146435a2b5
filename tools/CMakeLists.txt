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

# Everything but main() is one library, kinematch_tools, that the kinematch
# binary and the tests (tests/tools) link: each source is compiled once.
#   cli/       flags, search flags, JSON, inputs and the build helper
#   commands/  one file per command (commands.h lists them)
#   bench/     `kinematch bench` workloads
#   eval/      `kinematch eval`: protocols and metrics
#   plot/      `kinematch plot` SVG figures
#   viewer/    `kinematch view` / `watch --http` pages and their data
#   scripts/   shell scripts (setup, sanitize, fuzz, format, benchmarks)
add_library(kinematch_tools STATIC
  cli/flags.cc
  cli/search_flags.cc
  cli/live_flags.cc
  cli/common.cc
  cli/json.cc
  cli/wire_json.cc
  cli/ws_gateway.cc
  cli/ws_request.cc
  commands/build.cc
  commands/query.cc
  commands/match.cc
  commands/reconstruct.cc
  commands/info.cc
  commands/eval.cc
  commands/serve.cc
  commands/proxy.cc
  commands/replay.cc
  commands/watch.cc
  commands/bench.cc
  commands/plot.cc
  commands/view.cc
  commands/keygen.cc
  commands/bridge.cc
  bench/bench.cc
  bench/stream.cc
  cli/prometheus.cc
  cli/processes.cc
  cli/checked_write.cc
  cli/stats.cc
  cli/systemd_notify.cc
  bench/load.cc
  bench/bridge.cc
  bench/split.cc
  bench/match.cc
  bench/scale.cc
  bench/quality.cc
  eval/eval.cc
  eval/performance.cc
  plot/plot.cc
  plot/intervals.cc
  plot/match.cc
  plot/curves.cc
  plot/pareto.cc
  plot/svg.cc
  viewer/live_view.cc
  viewer/viewer_data.cc
  ${KINEMATCH_VIEWER_HEADER}
)
add_library(kinematch::tools ALIAS kinematch_tools)
find_package(nlohmann_json REQUIRED)
target_include_directories(kinematch_tools PUBLIC ${PROJECT_SOURCE_DIR}
  ${CMAKE_CURRENT_BINARY_DIR}/gen)
# cpp-httplib (Debian libcpp-httplib-dev: a shared library, found through
# pkg-config): the HTTP client that tools/cli/processes and `bench stream`
# scrape /metrics with (the servers are stream/http_server.h's).
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(KINEMATCH_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
target_link_libraries(kinematch_tools
  PUBLIC Threads::Threads PkgConfig::KINEMATCH_HTTPLIB kinematch::stream
         kinematch::adapters kinematch::core nlohmann_json::nlohmann_json
  PRIVATE kinematch_warnings)
# libsystemd (Debian libsystemd-dev): its header types sd_notify, which
# serve opens with dlopen only under systemd (tools/cli/systemd_notify.h),
# so the binary does not link it and no command loads it at start-up.
pkg_check_modules(KINEMATCH_SYSTEMD REQUIRED libsystemd)
target_include_directories(kinematch_tools PRIVATE
  ${KINEMATCH_SYSTEMD_INCLUDE_DIRS})
target_link_libraries(kinematch_tools PRIVATE ${CMAKE_DL_LIBS})

add_executable(kinematch kinematch_main.cc)
target_link_libraries(kinematch PRIVATE kinematch_tools kinematch_warnings)
install(TARGETS kinematch RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES scripts/kinematch.bash-completion
  DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
  RENAME kinematch)
# The man page is made from `kinematch --help` and `--version` by Debian's
# help2man, when it is installed (tools/scripts/setup.sh installs it).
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
