#!/usr/bin/env bash
# tools/scripts/sanitize.sh [--build-only]: builds kinematch with clang under
# AddressSanitizer + UndefinedBehaviorSanitizer, libFuzzer harnesses
# included (KINEMATCH_FUZZ), into build-asan/, then runs the whole ctest
# suite there: every unit and CLI test (the CLI tests run build-asan's own
# sanitized bin/kinematch: tests/test_data.cc, KINEMATCH_BINARY_DIR) and a
# bounded run of each fuzz harness (tests/fuzz, the runs set in tests/fuzz/CMakeLists.txt).
# Called by tools/test.sh (so by .ci/run); needs the packages of setup.sh.
#
# Clang's lock analysis (-Wthread-safety, core/thread_annotations.h) is an
# error here, so CI fails on a guarded member touched without its lock.
#
# Any sanitizer report fails its test: UBSan does not recover
# (-fno-sanitize-recover=undefined, and halt_on_error below), ASan halts on
# the first error and LeakSanitizer runs at exit. No suppressions.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD="${KINEMATCH_ASAN_BUILD:-$ROOT/build-asan}"
JOBS="${KINEMATCH_JOBS:-$(nproc)}"
LAUNCHER=()
command -v ccache >/dev/null && LAUNCHER=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
# -O1 with line tables: ASan's recommended speed/report trade-off; NDEBUG as
# in Release, so the suite tests what ships.
cmake -S "$ROOT" -B "$BUILD" -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" \
  -DKINEMATCH_FUZZ=ON -DKINEMATCH_BUILD_BENCHMARKS=OFF \
  -DKINEMATCH_THREAD_SAFETY_ERRORS=ON \
  "${LAUNCHER[@]}" >/dev/null
cmake --build "$BUILD" -j "$JOBS"
[ "${1:-}" = "--build-only" ] && exit 0
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=1:detect_leaks=1:strict_string_checks=1:check_initialization_order=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" --timeout 900
