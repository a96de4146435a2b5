#!/usr/bin/env bash
# Reconstruction error vs compression over the dev split, per source and tau:
# runs `kinematch reconstruct --json` on every HDM05 and Bandai file of
# splits/dev.csv and prints frame-weighted means (max over files).
# Usage: tools/scripts/reconstruct_table.sh [TAU_CM...]   (default 0.5 1 2 4)
# `reconstruct --tau` is in body sizes; this table holds tau fixed in cm, so
# each file's tau is TAU_CM / 100 / its body size (`info --json`).
# Env: KM = kinematch binary (default build/bin/kinematch), RECON_ARGS =
# extra reconstruct flags (e.g. "--shared-boundaries"), SOURCES = sources.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
KM="${KM:-$ROOT/build/bin/kinematch}"
read -r -a EXTRA <<< "${RECON_ARGS:-}"
DATA="${KINEMATCH_DATA:-$(cd "$ROOT/../shared/data" && pwd)}"
TAUS=("$@"); [ ${#TAUS[@]} -gt 0 ] || TAUS=(0.5 1 2 4)
printf "%-8s %6s %10s %10s %8s %12s %12s\n" source tau_cm mean_cm max_cm ratio key_mean_cm key_max_cm
for src in ${SOURCES:-hdm05 bandai-namco-1}; do
  for tau in "${TAUS[@]}"; do
    tail -n +2 "$DATA/splits/dev.csv" | awk -F, -v s="$src" '$2==s {print $1}' |
    while read -r f; do
      frames=$(awk -F, -v p="$f" '$1==p {print $10}' "$DATA/splits/dev.csv")
      body=$("$KM" info --json "$DATA/$f" | python3 -c 'import json,sys; print(json.load(sys.stdin)["body_size_m"])')
      tau_bs=$(python3 -c "print($tau / 100 / $body)")
      echo "$frames $("$KM" reconstruct "$DATA/$f" --tau "$tau_bs" --json ${EXTRA[@]+"${EXTRA[@]}"})"
    done | python3 -c '
import json, sys
rows = [(int(l.split(" ", 1)[0]), json.loads(l.split(" ", 1)[1])) for l in sys.stdin if l.strip()]
w = sum(f for f, _ in rows)
mean = lambda k: sum(f * r[k] for f, r in rows) / w
# ratio: total raw floats / total stored floats = frame-weighted harmonic form
raw = sum(r.get("raw_floats", 0) for _, r in rows)
stored = sum(r.get("stored_floats", 0) for _, r in rows)
ratio = raw / stored if stored else mean("ratio")
print("%-8s %6s %10.3f %10.2f %8.1f %12.3f %12.2f" % (sys.argv[1][:8], sys.argv[2], mean("mean_cm"),
      max(r["max_cm"] for _, r in rows), ratio, mean("keyframe_mean_cm"), max(r["keyframe_max_cm"] for _, r in rows)))
' "$src" "$tau"
  done
done
