#!/usr/bin/env bash
# Builds kinematch and runs every test (ctest). Exits non-zero on any failure.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
bash "$KINEMATCH_ROOT/tools/check_format.sh"
cd "$KINEMATCH_ROOT/build"
ctest --output-on-failure -j "$JOBS" --timeout 600
