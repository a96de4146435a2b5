#!/usr/bin/env bash
# kinematch demo: installs what is missing, builds, then
#   1. indexes the 30 files of splits/dev.csv (HDM05, Bandai-Namco, CMU),
#   2. ranks the database against a held-out query clip (another actor's
#      squat) with both methods, the true label beside each match,
#   3. runs the live path: `serve` on the index, `watch` as a client, and
#      `replay` of a held-out clip as a live 120 Hz stream; prints matches.
# Usage: tools/demo.sh            (data from $KINEMATCH_DATA or ../shared/data)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/scripts/setup.sh"
cd "$KINEMATCH_ROOT"
KM="$KINEMATCH_ROOT/build/bin/kinematch"
DATA="${KINEMATCH_DATA:-$(cd "$KINEMATCH_ROOT/../shared/data" && pwd)}"
WORK="$KINEMATCH_ROOT/build/demo"
mkdir -p "$WORK"

echo
echo "== 1. build an index over splits/dev.csv =="
"$KM" build --out "$WORK/dev.kmi" --root "$DATA" "$DATA/splits/dev.csv"
"$KM" info "$WORK/dev.kmi"

QUERY="$DATA/hdm05/train/10/HDM_dg_squat1Reps_025_120.amc"
echo
echo "== 2. query: $(basename "$QUERY") (true label: squat1Reps; actor dg is not in the index) =="
for method in two-level exhaustive; do
  echo "-- $method: rank, distance, confidence, label of the match, matched frames, file"
  "$KM" query --index "$WORK/dev.kmi" --top 5 --method "$method" "$QUERY"
done

LIVE="$DATA/hdm05/train/7/HDM_dg_lieDownFloor_011_120.amc"
FRAMES="tcp://127.0.0.1:${KINEMATCH_DEMO_FRAMES_PORT:-5755}"
MATCHES="tcp://127.0.0.1:${KINEMATCH_DEMO_MATCHES_PORT:-5756}"
echo
echo "== 3. live: replay $(basename "$LIVE") (true label: lieDownFloor; a 6 s clip at 120 Hz) =="
"$KM" serve --index "$WORK/dev.kmi" --frames "$FRAMES" --matches "$MATCHES" \
  --top 3 --log-level warn &
SERVE=$!
trap 'kill -INT $SERVE 2>/dev/null || true' EXIT
"$KM" watch --from "$MATCHES" --session demo --timeout 15 > "$WORK/watch.txt" &
WATCH=$!
sleep 1
"$KM" replay "$LIVE" --to "$FRAMES" --session demo --rate 1.0
sleep 1
kill -INT $WATCH 2>/dev/null || true
wait $WATCH 2>/dev/null || true
kill -INT $SERVE 2>/dev/null || true
wait $SERVE 2>/dev/null || true
trap - EXIT
echo "-- matches published while the clip played (best match first, [start,end) in its frames):"
if [ "$(wc -l < "$WORK/watch.txt")" -le 16 ]; then
  cat "$WORK/watch.txt"
else
  head -n 10 "$WORK/watch.txt"; echo "   ..."; tail -n 5 "$WORK/watch.txt"
fi
echo "($(grep -vc " status: " "$WORK/watch.txt") MatchSets and $(grep -c " status: " "$WORK/watch.txt") SessionStatus in $WORK/watch.txt)"
