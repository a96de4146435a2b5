find_package(nlohmann_json REQUIRED)

# End-to-end tests of the kinematch CLI on real data.
kinematch_test(tools_test
  SOURCES cli_test.cc
    reconstruct_test.cc
    fault_test.cc
    plot_test.cc
    rig_test.cc
    vocabulary_test.cc
    curve_cli_test.cc
    confidence_cli_test.cc
    plot_pareto_test.cc
    query_batch_test.cc
  LIBS kinematch::adapters kinematch::core nlohmann_json::nlohmann_json)
add_dependencies(tools_test kinematch)

# view and watch through the binary; this test also plays a stream client
# and reads watch --http's /state (cpp-httplib client).
find_package(PkgConfig REQUIRED)
pkg_check_modules(KINEMATCH_TEST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
kinematch_test(view_watch_test
  SOURCES view_watch_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core
       nlohmann_json::nlohmann_json PkgConfig::KINEMATCH_TEST_HTTPLIB)
add_dependencies(view_watch_test kinematch)

# The viewer pages in headless Chromium (DevTools protocol from Python's
# standard library). Skipped (exit 77) only when no Chromium is installed;
# tools/scripts/setup.sh installs Debian's.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME browser_test
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.py
            --kinematch $<TARGET_FILE:kinematch>
            --data ${KINEMATCH_DEFAULT_DATA})
  set_tests_properties(browser_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
  # examples/web/index.html: pick a BVH file, stream it over serve --http's
  # WebSocket, see the live matches (the same DevTools client).
  add_test(NAME web_example_test
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/web_example_test.py
            --kinematch $<TARGET_FILE:kinematch>
            --data ${KINEMATCH_DEFAULT_DATA})
  set_tests_properties(web_example_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# serve and proxy as processes: index changes on disk, shards behind proxies.
pkg_check_modules(HTTPLIB_TOOLS_TEST REQUIRED IMPORTED_TARGET cpp-httplib)
kinematch_test(serve_ops_test
  SOURCES serve_ops_test.cc
    systemd_notify_test.cc
  LIBS PkgConfig::HTTPLIB_TOOLS_TEST nlohmann_json::nlohmann_json)
add_dependencies(serve_ops_test kinematch)

# tools/eval/eval.h's metric functions (and Evaluate on real data), in process.
kinematch_test(eval_test
  SOURCES eval_test.cc
    performance_test.cc
  LIBS kinematch::tools)

# bench stream: its /metrics reader, and the floor row through real
# processes (serve and proxy children of the binary).
kinematch_test(bench_stream_test
  SOURCES bench_stream_test.cc
  LIBS kinematch::tools)
add_dependencies(bench_stream_test kinematch)
# tools/scripts/check_docs.py (run by tools/test.sh before the build) on tiny
# temporary docs trees: a clean one passes, each kind of break is reported.
if(Python3_Interpreter_FOUND)
  add_test(NAME check_docs_test
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_docs_test.py)
endif()

# serve --osc-out as processes: the OSC packets, read raw and decoded from
# the OSC 1.0 spec (tests/osc_spec_decoder.h), against watch --json.
kinematch_test(osc_cli_test
  SOURCES osc_cli_test.cc
  LIBS nlohmann_json::nlohmann_json)
add_dependencies(osc_cli_test kinematch)

# The CLI's shared flags (tools/cli): defaults from the options structs.
kinematch_test(cli_flags_test
  SOURCES search_flags_test.cc
  LIBS kinematch::tools)

# deploy/ (tests/deploy/deploy_test.py, python3-yaml): the k8s entrypoint's
# ordinal -> --shard mapping, the manifests' names, ports and args, and the
# systemd unit, against the binary's own flags.
if(EXISTS /usr/bin/python3)
  add_test(NAME deploy_test
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/deploy/deploy_test.py
            ${PROJECT_SOURCE_DIR} $<TARGET_FILE:kinematch>)
endif()

# Issue 26's defects 1-3: the HTTP doors of serve --http and watch --http
# under slow, idle, malformed and huge requests (raw-socket client).
kinematch_test(http_doors_test
  SOURCES http_doors_test.cc
  LIBS kinematch::tools)

# serve --http's WebSocket through Python's `websockets` (an independent
# client): JSON frames give the same MatchSets as replay over ZeroMQ; bad
# input is refused or dropped with a reason. Needs the Python module.
if(TARGET kinematch_python)
  add_test(NAME ws_test
    COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/ws_test.py
            --kinematch $<TARGET_FILE:kinematch>
            --python $<TARGET_FILE_DIR:kinematch_python>
            --data ${KINEMATCH_DEFAULT_DATA})
  set_tests_properties(ws_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
# Hardening round 3 (issue 26): FIFOs, joint-map limits, escaping, proxy
# loops, key files and the live page's sessions, through the binary and in
# process, every child under a watchdog.
kinematch_test(harden_test
  SOURCES harden_test.cc
  LIBS kinematch::tools nlohmann_json::nlohmann_json)
add_dependencies(harden_test kinematch)
# The vendor bridges end to end (replay --as -> bridge -> serve -> watch).
kinematch_test(bridge_cli_test
  SOURCES bridge_cli_test.cc
  LIBS kinematch::adapters kinematch::core nlohmann_json::nlohmann_json)
add_dependencies(bridge_cli_test kinematch)
# The WebSocket's JSON fast paths against the document-based reference
# (tools/cli/ws_request.h, tools/cli/wire_json.h).
kinematch_test(ws_json_test
  SOURCES ws_json_test.cc
  LIBS kinematch::tools nlohmann_json::nlohmann_json)

# "Not copyable or movable" in the stream and tools headers, at compile time.
kinematch_test(noncopyable_test
  SOURCES noncopyable_test.cc
  LIBS kinematch::tools)
