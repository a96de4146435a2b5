#!/usr/bin/env bash
# Fails when a tracked C++ file differs from what clang-format (the repository's
# .clang-format, Google style) makes of it. `tools/scripts/check_format.sh --fix` rewrites them.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
mapfile -t files < <(git ls-files '*.cc' '*.h')
if [ "${1:-}" = "--fix" ]; then
  clang-format -i "${files[@]}"
  exit 0
fi
if ! clang-format --dry-run --Werror "${files[@]}" 2>/tmp/kinematch-format.$$; then
  grep -E '^[^ ].*: (error|warning):' /tmp/kinematch-format.$$ | cut -d: -f1 | sort -u | sed 's/^/needs clang-format: /' >&2
  rm -f /tmp/kinematch-format.$$
  echo "run tools/scripts/check_format.sh --fix" >&2
  exit 1
fi
rm -f /tmp/kinematch-format.$$
echo "clang-format: ${#files[@]} files clean"
