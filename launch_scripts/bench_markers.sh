#!/usr/bin/env bash
# What the live view costs: Example 2 lockstep with --markers-every 0, 10 (the default) and 1,
# ROUNDS times in turn in one invocation (the machine's load is then shared alike), and the
# size of the final marker array of Example 2 and Example 3 (world_run.json "markers").
#
# Usage: launch_scripts/bench_markers.sh [ROUNDS]      (default 2; needs root: --isolated)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ROUNDS="${1:-2}"
OUT="$ROOT/target/bench-markers"
rm -rf "$OUT"
field() { python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@"; }
echo "| run | --markers-every | steps/s | arrays | mean us per array (build) | final array bytes |"
echo "|---|---|---|---|---|---|"
for r in $(seq 1 "$ROUNDS"); do
  for k in 0 10 1; do
    o="$OUT/ex2_${r}_$k"
    "$ROOT/launch_scripts/launch.sh" --isolated --no-build --scenario "$ROOT/scenarios/example2.toml" \
      --out "$o" --markers-every "$k" >/dev/null 2>&1
    j="$o/world_run.json"
    echo "| example2 #$r | $k | $(field "$j" 'round(r["steps_per_second"])') | $(field "$j" 'r["markers"]["published"]') | $(field "$j" 'round(r["markers"]["mean_microseconds"])') ($(field "$j" 'round(r["markers"]["mean_build_microseconds"])')) | $(field "$j" 'r["markers"]["final_bytes"]') |"
  done
done
o="$OUT/ex3"
"$ROOT/launch_scripts/launch.sh" --isolated --no-build --scenario "$ROOT/scenarios/example3.toml" \
  --out "$o" --t-final 5 >/dev/null 2>&1
j="$o/world_run.json"
echo "| example3 (5 s) | 10 | $(field "$j" 'round(r["steps_per_second"])') | $(field "$j" 'r["markers"]["published"]') | $(field "$j" 'round(r["markers"]["mean_microseconds"])') ($(field "$j" 'round(r["markers"]["mean_build_microseconds"])')) | $(field "$j" 'r["markers"]["final_bytes"]') |"
