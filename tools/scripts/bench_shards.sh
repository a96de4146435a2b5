#!/usr/bin/env bash
# tools/scripts/bench_shards.sh: frame -> match latency with the services as separate
# processes: 2 `kinematch proxy` + N `kinematch serve --shard i/N`, driven by
# `kinematch bench stream --frames-to/--matches-from`, then each shard's
# /metrics summed against the frames sent. Loopback only.
#
#   tools/scripts/bench_shards.sh INDEX SHARDS SESSIONS [SECONDS] [BASE_PORT]
#
# e.g. tools/scripts/bench_shards.sh /work/all.kmi 1 8 && tools/scripts/bench_shards.sh /work/all.kmi 3 24
set -euo pipefail
INDEX="$1"; SHARDS="$2"; SESSIONS="$3"; SECONDS_RUN="${4:-8}"; BASE="${5:-27400}"
K="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)/build/bin/kinematch"
LOGS="$(mktemp -d)"
FIN=tcp://127.0.0.1:$BASE; FOUT=tcp://127.0.0.1:$((BASE + 1))
MIN=tcp://127.0.0.1:$((BASE + 2)); MOUT=tcp://127.0.0.1:$((BASE + 3))
pids=()
cleanup() { for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; wait; }
trap cleanup EXIT
"$K" proxy --frontend "$FIN" --backend "$FOUT" --stats-every 0 >"$LOGS/fp.log" 2>&1 & pids+=($!)
"$K" proxy --frontend "$MIN" --backend "$MOUT" --stats-every 0 >"$LOGS/mp.log" 2>&1 & pids+=($!)
for ((i = 0; i < SHARDS; i++)); do
  "$K" serve --index "$INDEX" --shard "$i/$SHARDS" --workers 2 --stats-every 0 \
    --frames "$FOUT" --frames-connect --matches "$MIN" --matches-connect \
    --idle-timeout 60 --http 127.0.0.1:$((BASE + 10 + i)) >"$LOGS/shard$i.log" 2>&1 & pids+=($!)
done
for ((i = 0; i < SHARDS; i++)); do  # healthz: index loaded, sockets attached
  for _ in $(seq 300); do
    curl -sf "http://127.0.0.1:$((BASE + 10 + i))/healthz" >/dev/null && break; sleep 0.1
  done
done
"$K" bench stream --index "$INDEX" --sessions "$SESSIONS" --shards "$SHARDS" \
  --seconds "$SECONDS_RUN" --frames-to "$FIN" --matches-from "$MOUT" | tail -2
sleep 1
received=0; accepted=0
for ((i = 0; i < SHARDS; i++)); do
  m="$(curl -s "http://127.0.0.1:$((BASE + 10 + i))/metrics")"
  a="$(echo "$m" | awk '/^kinematch_frames_accepted_total /{print $2}')"
  r="$(echo "$m" | awk '/^kinematch_frames_received_total /{print $2}')"
  p99="$(echo "$m" | awk '/^kinematch_latency_seconds_count /{print $2}')"
  echo "shard $i/$SHARDS: received $r accepted $a matchsets $p99"
  accepted=$((accepted + a))
done
echo "frames accepted over all shards: $accepted"
