#!/usr/bin/env bash
# tools/soak.sh MINUTES [OUT_DIR]: the service under a long, mixed load
# (issue 26, "A soak"), sampled every 10 s.
#
#   - `serve --http --watch-index` with the index over every real file
#     ($SOAK_INDEX, else /work/all.kmi, else one built here from
#     $KINEMATCH_DATA or ../shared/data);
#   - 32 sessions x 120 Hz in lock step for the whole run (`kinematch bench
#     stream --frames-to/--matches-from --check-sessions`: its client, its
#     p99, and its session check: session s sends seqs from (s+1) x 10^9 + 1,
#     every MatchSet and SessionStatus received must name the session whose
#     seqs it carries (0 mixed up), and each session's expiry status must
#     count every frame it sent as accepted (0 lost));
#   - sessions joining and leaving: a `replay` under a new name every 5 s,
#     5 s long (the service expires it after --idle-timeout);
#   - an index swap every minute (a copy renamed over the served path: the
#     watcher reloads it; live sessions are kept);
#   - one `watch --http` live page open in headless Chromium;
#   - a hostile client at 1 % of the frame traffic (tools/soak_hostile.py:
#     ZMTP publishers sending garbage, truncated and bit-flipped frames,
#     mismatched topics, half-open and garbage connections; HTTP garbage);
#   - every 10 s: serve's RSS (and its anonymous and file-backed parts),
#     descriptors and threads (and watch's RSS),
#     and /metrics counters, into OUT/samples.csv, plotted into
#     OUT/soak.svg (`kinematch plot curves`).
# Prints a summary at the end (growth after the warm-up, the first third:
# a 30-minute run's last 20 minutes; p99; frames lost; sessions mixed up;
# reloads; hostile messages sent) and a line of goals, and exits 1 when a
# process died, a session was mixed up, or a valid frame was lost.
# SOAK_REF_P99_MS=X (e.g. a 1-minute run's p99) adds the goal p99 <= 1.2 X.
#
# Needs: build/bin/kinematch (KINEMATCH=... for another), python3, curl,
# chromium (the page is skipped, with a note, without it).
set -euo pipefail

MINUTES=${1:?usage: tools/soak.sh MINUTES [OUT_DIR]}
OUT=${2:-/tmp/kinematch_soak_$$}
HERE=$(cd "$(dirname "$0")/.." && pwd)
KM=${KINEMATCH:-$HERE/build/bin/kinematch}
DATA=${KINEMATCH_DATA:-$HERE/../shared/data}
SECONDS_TOTAL=$(python3 -c "print(int(float('$MINUTES') * 60))")
mkdir -p "$OUT"
echo "soak: $MINUTES min, output in $OUT"

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT

free_port() {
  python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'
}

# The index over every real file.
INDEX_SRC=${SOAK_INDEX:-}
if [[ -z "$INDEX_SRC" && -f /work/all.kmi ]]; then INDEX_SRC=/work/all.kmi; fi
if [[ -z "$INDEX_SRC" ]]; then
  INDEX_SRC=$OUT/all.kmi
  echo "soak: building $INDEX_SRC from $DATA"
  "$KM" build --quiet --out "$INDEX_SRC" "$DATA"
fi
INDEX=$OUT/index.kmi
cp "$INDEX_SRC" "$INDEX"

PF=$(free_port); PM=$(free_port); PH=$(free_port); PW=$(free_port)
FRAMES=tcp://127.0.0.1:$PF
MATCHES=tcp://127.0.0.1:$PM
"$KM" serve --index "$INDEX" --frames "$FRAMES" --matches "$MATCHES" \
  --http "127.0.0.1:$PH" --watch-index --idle-timeout 3 --stats-every 0 \
  >"$OUT/serve.log" 2>&1 &
SERVE=$!; pids+=("$SERVE")
for _ in $(seq 600); do
  curl -sf "http://127.0.0.1:$PH/healthz" >/dev/null 2>&1 && break
  sleep 0.1
done
curl -sf "http://127.0.0.1:$PH/healthz" >/dev/null || {
  echo "soak: serve did not come up"; cat "$OUT/serve.log"; exit 1; }

"$KM" watch --from "$MATCHES" --http "127.0.0.1:$PW" --index "$INDEX" \
  --json >/dev/null 2>"$OUT/watch.log" &
WATCH=$!; pids+=("$WATCH")
sleep 1
if command -v chromium >/dev/null; then
  chromium --headless=new --no-sandbox --disable-gpu --no-first-run \
    --user-data-dir="$OUT/chromium" --remote-debugging-port=0 \
    "http://127.0.0.1:$PW/" >"$OUT/chromium.log" 2>&1 &
  pids+=("$!")
else
  echo "soak: no chromium; the live page is served but not opened"
fi

# The lock-step load for the whole run (its own summary at the end).
"$KM" bench stream --index "$INDEX" --root "$DATA" --frames-to "$FRAMES" \
  --matches-from "$MATCHES" --sessions 32 --hz 120 --lockstep \
  --seconds "$SECONDS_TOTAL" --check-sessions --check-wait 15 \
  >"$OUT/bench.txt" 2>"$OUT/bench.err" &
BENCH=$!; pids+=("$BENCH")

# The hostile client: 1 % of 32 x 120 frames/s.
python3 "$HERE/tools/soak_hostile.py" --frames-port "$PF" --http-port "$PH" \
  --rate 38 --seconds "$SECONDS_TOTAL" >"$OUT/hostile.txt" 2>&1 &
HOSTILE=$!; pids+=("$HOSTILE")

# Joiners: a new name every 5 s, each 5 s of a real clip.
mapfile -t CLIPS < <(find "$DATA/hdm05" -name '*.amc' | sort | head -40)
(
  n=0
  while sleep 5; do
    n=$((n + 1))
    "$KM" replay "${CLIPS[$((n % ${#CLIPS[@]}))]}" --to "$FRAMES" \
      --session "joiner-$n" --max-frames 600 --delay 0.2 \
      >/dev/null 2>&1 || true
  done
) &
pids+=("$!")

# An index swap every minute (a new inode renamed over the path).
(
  while sleep 60; do
    cp "$INDEX_SRC" "$INDEX.next" && mv "$INDEX.next" "$INDEX"
  done
) &
pids+=("$!")

metric() {  # metric TEXT NAME: the sum of the samples of NAME
  awk -v n="$2" '$1 == n || index($1, n "{") == 1 { s += $NF } END { printf "%d", s }' <<<"$1"
}
CSV=$OUT/samples.csv
echo "t_s,rss_mb,fds,threads,watch_rss_mb,frames_received,frames_accepted,frames_dropped,sessions,sessions_expired,index_swaps,matchsets_published,healthz_ms,rss_anon_mb,rss_file_mb" >"$CSV"
START=$(date +%s)
while kill -0 "$BENCH" 2>/dev/null; do
  t=$(( $(date +%s) - START ))
  if ! kill -0 "$SERVE" 2>/dev/null; then echo "soak: serve died"; exit 1; fi
  rss=$(awk '/VmRSS/ {print $2}' "/proc/$SERVE/status")
  thr=$(awk '/Threads/ {print $2}' "/proc/$SERVE/status")
  ranon=$(awk '/RssAnon/ {print $2}' "/proc/$SERVE/status")
  rfile=$(awk '/RssFile/ {print $2}' "/proc/$SERVE/status")
  fds=$(ls "/proc/$SERVE/fd" | wc -l)
  wrss=$(awk '/VmRSS/ {print $2}' "/proc/$WATCH/status" 2>/dev/null || echo 0)
  hz=$(curl -s -o /dev/null -w '%{time_total}' --max-time 5 \
    "http://127.0.0.1:$PH/healthz" || echo 5)
  m=$(curl -s --max-time 5 "http://127.0.0.1:$PH/metrics" || true)
  printf '%d,%.1f,%d,%d,%.1f,%s,%s,%s,%s,%s,%s,%s,%.1f,%.1f,%.1f\n' "$t" \
    "$(bc -l <<<"$rss/1024")" "$fds" "$thr" "$(bc -l <<<"$wrss/1024")" \
    "$(metric "$m" kinematch_frames_received_total)" \
    "$(metric "$m" kinematch_frames_accepted_total)" \
    "$(metric "$m" kinematch_frames_dropped_total)" \
    "$(metric "$m" kinematch_sessions)" \
    "$(metric "$m" kinematch_sessions_expired_total)" \
    "$(metric "$m" kinematch_index_swaps_total)" \
    "$(metric "$m" kinematch_matchsets_published_total)" \
    "$(bc -l <<<"$hz*1000")" "$(bc -l <<<"$ranon/1024")" \
    "$(bc -l <<<"$rfile/1024")" >>"$CSV"
  sleep 10
done
wait "$BENCH" || true
kill -0 "$SERVE" 2>/dev/null || { echo "soak: serve died"; exit 1; }
kill -0 "$WATCH" 2>/dev/null || { echo "soak: watch died"; exit 1; }

# The plot: RSS (MB), descriptors and threads of serve against time.
python3 - "$CSV" "$OUT/samples.jsonl" <<'EOF'
import csv, json, sys
with open(sys.argv[1]) as f, open(sys.argv[2], "w") as out:
    for row in csv.DictReader(f):
        for k in ("rss_mb", "fds", "threads", "watch_rss_mb"):
            out.write(json.dumps({"t_s": float(row["t_s"]), "series": k,
                                  "value": float(row[k])}) + "\n")
EOF
"$KM" plot curves "$OUT/samples.jsonl" --out "$OUT/soak.svg" --x t_s \
  --y value --series series --title "soak: serve RSS (MB), fds, threads" \
  --xlabel "seconds" --ylabel "value" >/dev/null

echo "--- bench stream (32 sessions x 120 Hz, lock step)"
cat "$OUT/bench.txt"
echo "--- hostile client"
tail -3 "$OUT/hostile.txt"
echo "--- index reloads: $(grep -c 'index reloaded' "$OUT/serve.log" || true)," \
  "failed: $(grep -c 'index reload (' "$OUT/serve.log" || true)"
python3 - "$CSV" "$OUT/bench.txt" "${SOAK_REF_P99_MS:-}" <<'EOF' && status=0 || status=$?
import csv, re, sys
rows = list(csv.DictReader(open(sys.argv[1])))
bench = open(sys.argv[2]).read()
ok = True
# After a warm-up of the first third: a 30-minute run's last 20 minutes.
tail = rows[len(rows) // 3:] if len(rows) > 1 else rows
span = (float(tail[-1]["t_s"]) - float(tail[0]["t_s"])) / 60 if tail else 0
# Growth: the median of the window's last 5 minutes over its first 5
# minutes' (a quarter of the window in shorter runs), beside the first and
# last samples. Single samples swing: the hostile client's connections come
# and go (descriptors by 5), and a sample inside a reload sees the new copy
# beside the old one (+64 MB), so 5 minutes hold 5 swap periods.
def median(v):
    v = sorted(v)
    return (v[(len(v) - 1) // 2] + v[len(v) // 2]) / 2
t0, t1 = float(tail[0]["t_s"]), float(tail[-1]["t_s"])
w = min(300.0, (t1 - t0) / 4)
head_rows = [r for r in tail if float(r["t_s"]) <= t0 + w] or tail[:1]
last_rows = [r for r in tail if float(r["t_s"]) >= t1 - w] or tail[-1:]
# The goal compares like with like: serve settles at one of two levels
# after each reload, by the reload count's parity (30 minutes at 6305bd0:
# RSS 92.5 MB after an even count, 95.8 MB after an odd one, 3.3 MB of
# glibc heap; descriptors 40 / 39), and a window of 5 minutes holds 2.5 of
# those 2-minute cycles, so its median flips between the levels. Growth is
# the larger of the two parities' (the median of the window's last minutes
# over its first minutes' within each), printed beside the plain medians.
def pct(a, b):
    return (b - a) / a * 100 if a else 0
def parity(r):
    return int(float(r["index_swaps"])) % 2
growth = {}
for k in ("rss_mb", "rss_anon_mb", "rss_file_mb", "fds", "threads",
          "watch_rss_mb"):
    a, b = float(tail[0][k]), float(tail[-1][k])
    vals = [float(r[k]) for r in tail]
    ma = median([float(r[k]) for r in head_rows])
    mb = median([float(r[k]) for r in last_rows])
    by_parity = []
    for p in (0, 1):
        ha = [float(r[k]) for r in head_rows if parity(r) == p]
        lb = [float(r[k]) for r in last_rows if parity(r) == p]
        if ha and lb:
            by_parity.append((p, median(ha), median(lb)))
    growth[k] = (max(pct(x, y) for _, x, y in by_parity) if by_parity
                 else pct(ma, mb))
    per = ", ".join(f"{'even' if p == 0 else 'odd'} reloads {x:g} -> {y:g} "
                    f"({pct(x, y):+.1f} %)" for p, x, y in by_parity)
    print(f"{k}: over the last {span:.1f} min, median of the first "
          f"{w / 60:.1f} min {ma:g} -> of the last {mb:g} "
          f"({pct(ma, mb):+.1f} %); by reload parity: {per or 'n/a'}; "
          f"growth {growth[k]:+.1f} %; samples "
          f"{a:g} -> {b:g} ({pct(a, b):+.1f} %), "
          f"min {min(vals):g}, max {max(vals):g}")
print(f"healthz max {max(float(r['healthz_ms']) for r in rows):.1f} ms")
goals = []
flat = all(growth[k] <= 2.0 for k in ("rss_mb", "fds", "threads"))
goals.append("serve rss/fds/threads growth <= 2 % after warm-up: "
             + ("PASS" if flat else "FAIL"))
m = re.search(r"(\d+) mixed up; frames (\d+) sent, (\d+) accepted, (\d+) "
              r"lost; final status from (\d+) of (\d+)", bench)
if m:
    mixed, lost = int(m.group(1)), int(m.group(4))
    finals, n = int(m.group(5)), int(m.group(6))
    goals.append(f"sessions mixed up {mixed}: "
                 + ("PASS" if mixed == 0 else "FAIL"))
    good = lost == 0 and finals == n
    goals.append(f"valid frames lost {lost} (final status from {finals} of "
                 f"{n}): " + ("PASS" if good else "FAIL"))
    ok = ok and mixed == 0 and good
else:
    goals.append("session check: no line from bench stream: FAIL")
    ok = False
row = re.search(r"^\S+\s+lockstep\s+\d+\s+\d+\s+\S+\s+\d+\s+\d+\s+\d+\s+"
                r"([\d.]+)\s+([\d.]+)", bench, re.M)
if row:
    p99 = float(row.group(2))
    line = f"p99 {p99:.2f} ms (capture -> MatchSet, at the client)"
    if sys.argv[3]:
        ref = float(sys.argv[3])
        line += (f", {p99 / ref:.2f}x the reference {ref:.2f} ms: "
                 + ("PASS" if p99 <= 1.2 * ref else "FAIL"))
    goals.append(line)
print("goals: " + "; ".join(goals))
sys.exit(0 if ok else 1)
EOF
echo "samples: $CSV, plot: $OUT/soak.svg"
exit "$status"
