#!/usr/bin/env bash
# Builds kinematch and runs every test (ctest), then builds it again with clang
# under ASan + UBSan and runs the whole suite there, fuzz harnesses included
# (tools/scripts/sanitize.sh, build-asan/). Exits non-zero on any failure.
# KINEMATCH_SKIP_SANITIZE=1 skips the second part (a quick local run; CI
# always runs it).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/scripts/setup.sh"
bash "$KINEMATCH_ROOT/tools/scripts/check_format.sh"
cd "$KINEMATCH_ROOT/build"
ctest --output-on-failure -j "$JOBS" --timeout 600
if [ "${KINEMATCH_SKIP_SANITIZE:-0}" != 1 ]; then
  bash "$KINEMATCH_ROOT/tools/scripts/sanitize.sh"
fi
