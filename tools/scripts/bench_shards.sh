#!/usr/bin/env bash
# tools/scripts/bench_shards.sh: frame -> match latency with the services as separate
# processes: 2 `kinematch proxy` + N `kinematch serve --shard i/N`, driven by
# `kinematch bench stream --frames-to/--matches-from`, then each shard's
# /metrics against the frames sent, and each process's CPU per second of the
# run (utime + stime from /proc/PID/stat). Loopback only.
#
#   tools/scripts/bench_shards.sh INDEX SHARDS SESSIONS [SECONDS] [BASE_PORT]
#
# Environment:
#   ROUTE=1    the frames proxy is the routing step (`proxy --route-shards N`)
#              and each shard runs with --routed-frames: it receives only its
#              own sessions' frames (docs/operations.md, Shards). Without it
#              every shard receives every frame and drops the others'.
#   COMPARE=1  first one unsharded service with all SESSIONS (the same proxy
#              chain, plain), then the N shards, in one run: prints each
#              shard's CPU/s over the single service's.
#   WORKERS=W  serve --workers W for every service (default 2).
#   KINEMATCH=EXE  the kinematch binary for every process (default: this
#              checkout's build/bin/kinematch), e.g. a baseline's.
#   REPEAT=R   with COMPARE=1: R rounds of (one service, then the N shards),
#              each round's ratios printed, then the median over the rounds
#              of each shard's CPU, the single service's CPU and each shard's
#              ratio (the two configurations alternate, so both see the same
#              machine load; default 1).
#
# What a shard spends that does not shrink with its share (measured on the
# shared 2-core VM, 23 Dec 2026): idle, a shard in this script's setup
# spends 0.003 s/s (the ingest thread's 20 ms receive timeout and serve's
# 50 ms main loop, some 80 wakeups a second); under load it is the cost of
# a wakeup per frame. A service fed 2880 frames/s gets them from ZeroMQ in
# batches (one wakeup of the I/O, ingest and worker threads serves several
# frames); a shard fed a third as many frames wakes for nearly each one:
# per frame, ingest 19 vs 6 us, workers 27 vs 14 us, ZeroMQ I/O 13 vs 6 us
# (per-thread utime+stime over one bench, 10 800 vs 28 800 frames).
#
# e.g. tools/scripts/bench_shards.sh /work/all.kmi 1 8
#      ROUTE=1 COMPARE=1 tools/scripts/bench_shards.sh /work/all.kmi 3 24 20
set -euo pipefail
INDEX="$1"; SHARDS="$2"; SESSIONS="$3"; SECONDS_RUN="${4:-8}"; BASE="${5:-27400}"
ROUTE="${ROUTE:-0}"; COMPARE="${COMPARE:-0}"; WORKERS="${WORKERS:-2}"; REPEAT="${REPEAT:-1}"
K="${KINEMATCH:-$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)/build/bin/kinematch}"
LOGS="$(mktemp -d)"
TCK="$(getconf CLK_TCK)"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  pids=()
}
trap cleanup EXIT

# utime + stime of PID, clock ticks (fields 14 and 15 of /proc/PID/stat;
# the command name in parentheses may hold spaces, so cut after the ')').
ticks() { sed 's/^.*) //' "/proc/$1/stat" | awk '{print $12 + $13}'; }

# run_config NAME SHARDS ROUTE BASE: starts the proxies and shards, drives
# SESSIONS sessions for SECONDS_RUN s, prints the rows; sets CPU_<i> (CPU
# seconds per second of shard i) and CPU_ROUTER.
run_config() {
  local name="$1" shards="$2" route="$3" base="$4"
  local fin=tcp://127.0.0.1:$base fout=tcp://127.0.0.1:$((base + 1))
  local min=tcp://127.0.0.1:$((base + 2)) mout=tcp://127.0.0.1:$((base + 3))
  local route_flags=() routed=()
  if [[ "$route" == 1 ]]; then route_flags=(--route-shards "$shards"); routed=(--routed-frames); fi
  "$K" proxy --frontend "$fin" --backend "$fout" --stats-every 0 "${route_flags[@]}" \
    >"$LOGS/$name-fp.log" 2>&1 & pids+=($!); local fp=$!
  "$K" proxy --frontend "$min" --backend "$mout" --stats-every 0 >"$LOGS/$name-mp.log" 2>&1 & pids+=($!)
  local serve=()
  for ((i = 0; i < shards; i++)); do
    "$K" serve --index "$INDEX" --shard "$i/$shards" "${routed[@]}" --workers "$WORKERS" --stats-every 0 \
      --frames "$fout" --frames-connect --matches "$min" --matches-connect \
      --idle-timeout 60 --http 127.0.0.1:$((base + 10 + i)) >"$LOGS/$name-shard$i.log" 2>&1 &
    pids+=($!); serve+=($!)
  done
  for ((i = 0; i < shards; i++)); do  # healthz: index loaded, sockets attached
    for _ in $(seq 600); do
      curl -sf "http://127.0.0.1:$((base + 10 + i))/healthz" >/dev/null && break; sleep 0.1
    done
  done
  local t0 t1 r0 r1; local -a s0=() s1=()
  t0=$(date +%s.%N); r0=$(ticks "$fp")
  for p in "${serve[@]}"; do s0+=("$(ticks "$p")"); done
  echo "== $name: $shards service(s), $SESSIONS sessions, frames proxy $([[ $route == 1 ]] && echo "routing (--route-shards $shards)" || echo plain)"
  "$K" bench stream --index "$INDEX" --sessions "$SESSIONS" --shards "$shards" \
    --seconds "$SECONDS_RUN" --frames-to "$fin" --matches-from "$mout" | tail -2
  t1=$(date +%s.%N); r1=$(ticks "$fp")
  for p in "${serve[@]}"; do s1+=("$(ticks "$p")"); done
  local wall; wall=$(echo "$t1 - $t0" | bc -l)
  CPU_ROUTER=$(echo "($r1 - $r0) / $TCK / $wall" | bc -l)
  sleep 1
  local accepted=0
  for ((i = 0; i < shards; i++)); do
    local m a r o
    m="$(curl -s "http://127.0.0.1:$((base + 10 + i))/metrics")"
    a="$(echo "$m" | awk '/^kinematch_frames_accepted_total /{print $2}')"
    r="$(echo "$m" | awk '/^kinematch_frames_received_total /{print $2}')"
    o="$(echo "$m" | awk '/^kinematch_frames_other_shard_total /{print $2}')"
    local cpu; cpu=$(echo "(${s1[$i]} - ${s0[$i]}) / $TCK / $wall" | bc -l)
    eval "CPU_$i=$cpu"
    printf 'shard %d/%d: received %s accepted %s other-shard %s, CPU %.3f s/s\n' \
      "$i" "$shards" "$r" "$a" "$o" "$cpu"
    accepted=$((accepted + a))
    eval "ACC_$i=$a"
  done
  printf 'frames accepted over all shards: %d; frames proxy CPU %.3f s/s (over %.1f s)\n' \
    "$accepted" "$CPU_ROUTER" "$wall"
  cleanup
}

# median of the arguments
median() { printf '%s\n' "$@" | sort -g | awk '{v[NR]=$1} END {print (NR%2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }

if [[ "$COMPARE" != 1 ]]; then
  run_config sharded "$SHARDS" "$ROUTE" $((BASE + 100))
  exit 0
fi
singles=(); routers=(); plains=()
declare -A shard_cpu ratio
for ((round = 1; round <= REPEAT; round++)); do
  [[ "$REPEAT" -gt 1 ]] && echo "#### round $round of $REPEAT"
  run_config single 1 0 "$BASE"
  SINGLE_CPU=$CPU_0; SINGLE_PROXY=$CPU_ROUTER
  run_config sharded "$SHARDS" "$ROUTE" $((BASE + 100))
  total=0
  for ((i = 0; i < SHARDS; i++)); do eval "total=\$((total + ACC_$i))"; done
  for ((i = 0; i < SHARDS; i++)); do
    eval "c=\$CPU_$i; a=\$ACC_$i"
    r=$(echo "$c / $SINGLE_CPU" | bc -l)
    printf 'shard %d CPU / single service CPU: %.3f / %.3f = %.2fx (its share of the frames %.3f)\n' \
      "$i" "$c" "$SINGLE_CPU" "$r" "$(echo "$a / $total" | bc -l)"
    shard_cpu[$round,$i]=$c; ratio[$round,$i]=$r
  done
  printf 'frames proxy CPU: %s %.3f s/s vs plain %.3f s/s\n' \
    "$([[ $ROUTE == 1 ]] && echo routing || echo plain)" "$CPU_ROUTER" "$SINGLE_PROXY"
  singles+=("$SINGLE_CPU"); routers+=("$CPU_ROUTER"); plains+=("$SINGLE_PROXY")
done
if [[ "$REPEAT" -gt 1 ]]; then
  echo "#### medians over $REPEAT rounds"
  printf 'single service CPU: median %.3f s/s (rounds: %s)\n' "$(median "${singles[@]}")" "${singles[*]}"
  for ((i = 0; i < SHARDS; i++)); do
    cs=(); rs=()
    for ((round = 1; round <= REPEAT; round++)); do
      cs+=("${shard_cpu[$round,$i]}"); rs+=("${ratio[$round,$i]}")
    done
    printf 'shard %d: CPU median %.3f s/s, ratio to the single service median %.2fx (rounds: %s)\n' \
      "$i" "$(median "${cs[@]}")" "$(median "${rs[@]}")" "$(printf '%.2f ' "${rs[@]}")"
  done
  printf 'frames proxy CPU: %s median %.3f s/s vs plain %.3f s/s\n' \
    "$([[ $ROUTE == 1 ]] && echo routing || echo plain)" "$(median "${routers[@]}")" "$(median "${plains[@]}")"
fi
