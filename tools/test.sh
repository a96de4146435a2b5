#!/usr/bin/env bash
# Builds kinematch and runs every test (ctest), then builds it again with clang
# under ASan + UBSan and runs the whole suite there, fuzz harnesses included
# (tools/scripts/sanitize.sh, build-asan/). Exits non-zero on any failure.
# KINEMATCH_SKIP_SANITIZE=1 skips the second part (a quick local run; CI
# always runs it).
set -euo pipefail
# The docs name only files and sections that exist: checked before the build
# (no build needed), or after setup.sh where it had to install python3.
CHECK_DOCS="$(dirname "${BASH_SOURCE[0]}")/scripts/check_docs.py"
if command -v python3 >/dev/null; then python3 "$CHECK_DOCS"; CHECK_DOCS=; fi
source "$(dirname "${BASH_SOURCE[0]}")/scripts/setup.sh"
[ -z "$CHECK_DOCS" ] || python3 "$CHECK_DOCS"
bash "$KINEMATCH_ROOT/tools/scripts/check_format.sh"
cd "$KINEMATCH_ROOT/build"
ctest --output-on-failure -j "$JOBS" --timeout 600
# The Python module's tests (tests/python), with the interpreter the module
# was built for. A module that is missing or does not import fails them, as
# does pytest finding no tests (its exit code 5).
PYTHON="$(cat "$KINEMATCH_ROOT/build/python/interpreter" 2>/dev/null || echo /usr/bin/python3)"
PYTHONDONTWRITEBYTECODE=1 PYTHONPATH="$KINEMATCH_ROOT/build/python" \
  "$PYTHON" -m pytest -q -p no:cacheprovider "$KINEMATCH_ROOT/tests/python" || {
  rc=$?
  [ "$rc" -ne 5 ] || echo "error: pytest found no tests in tests/python" >&2
  exit "$rc"
}
if [ "${KINEMATCH_SKIP_SANITIZE:-0}" != 1 ]; then
  bash "$KINEMATCH_ROOT/tools/scripts/sanitize.sh"
fi
