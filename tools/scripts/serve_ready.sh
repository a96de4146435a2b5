#!/usr/bin/env bash
# How fast `kinematch serve` is ready on an index, and what it holds then:
# seconds from launch to its `serving:` log line, VmRSS at that moment and
# 5 s later, VmHWM, each also as a multiple of the index file's size.
# Usage: tools/scripts/serve_ready.sh INDEX [KINEMATCH_BINARY] [SERVE_FLAGS...]
set -euo pipefail
idx=${1:?usage: serve_ready.sh INDEX [KINEMATCH_BINARY] [SERVE_FLAGS...]}
bin=${2:-build/bin/kinematch}
shift $(( $# >= 2 ? 2 : 1 ))
[[ -f $idx ]] || { echo "serve_ready.sh: no index file $idx" >&2; exit 1; }
log=$(mktemp)
trap 'rm -f "$log"' EXIT
t0=$(date +%s.%N)
"$bin" serve --index "$idx" --frames tcp://127.0.0.1:27555 \
  --matches tcp://127.0.0.1:27556 --stats-every 0 "$@" >"$log" 2>&1 &
pid=$!
until grep -q "serving:" "$log"; do
  sleep 0.05
  kill -0 "$pid" 2>/dev/null || { echo "serve exited:"; cat "$log"; exit 1; }
done
t1=$(date +%s.%N)
rss=$(awk '/VmRSS/{print $2}' /proc/$pid/status)
sleep 5
rss2=$(awk '/VmRSS/{print $2}' /proc/$pid/status)
hwm=$(awk '/VmHWM/{print $2}' /proc/$pid/status)
kill -INT "$pid"
wait "$pid" || true
size=$(stat -c %s "$idx")
python3 - "$t0" "$t1" "$size" "$rss" "$rss2" "$hwm" <<'PY'
import sys
t0, t1, size, rss, rss2, hwm = map(float, sys.argv[1:])
mib = size / 2**20
print("ready %.2f s; file %.1f MiB; RSS at ready %.1f MiB (%.3fx file), "
      "after 5 s %.1f MiB (%.3fx), peak %.1f MiB (%.3fx)"
      % (t1 - t0, mib, rss / 1024, rss / 1024 / mib, rss2 / 1024,
         rss2 / 1024 / mib, hwm / 1024, hwm / 1024 / mib))
PY
