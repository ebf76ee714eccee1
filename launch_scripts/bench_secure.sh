#!/usr/bin/env bash
# What DDS Security costs: a scenario (default Example 2) in lockstep, plain and `--secure` in turn,
# ROUNDS times in one invocation (so that the machine's load falls on both alike), each run in
# a network namespace of its own (launch.sh --isolated). One markdown table: steps/s after
# start-up and start-up to the first step (world_run.json "startup"), the CPU seconds of the
# whole launch (user + system of every process it started, from bash's `time`), whether
# trajectory.csv is `world_node simulate`'s byte for byte, then the medians and their ratios. The secured runs
# share one keystore (launch_scripts/keystore.sh), made before the first round. Needs root.
#
# Usage: launch_scripts/bench_secure.sh [--scenario FILE] [--rounds N] [--t-final T] [--no-build]
#   --scenario FILE  the scenario (default scenarios/example2.toml)
#   --rounds N       plain/secure pairs (default 3)
#   --t-final T      simulated seconds per run (default 10: 1,000 steps)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ROUNDS=3 T_FINAL=10 BUILD=1 SCENARIO="$ROOT/scenarios/example2.toml"
die() { echo "bench_secure.sh: error: $*" >&2; exit 2; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds) [[ "${2:-}" =~ ^[1-9][0-9]*$ ]] || die "--rounds: expected a positive integer, got '${2:-}'"; ROUNDS="$2"; shift 2 ;;
    --t-final) [[ "${2:-}" =~ ^[0-9]+(\.[0-9]+)?$ ]] || die "--t-final: expected seconds, got '${2:-}'"; T_FINAL="$2"; shift 2 ;;
    --scenario) [[ -f "${2:-}" ]] || die "--scenario: no such file '${2:-}'"; SCENARIO="$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"; shift 2 ;;
    --no-build) BUILD=0; shift ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ $(id -u) -eq 0 ]] || die "needs root (launch.sh --isolated)"
BIN="$ROOT/target/release"
[[ $BUILD -eq 0 ]] || cargo build --release -q -p formation_nodes --manifest-path "$ROOT/Cargo.toml"
OUT="$ROOT/target/bench_secure"
rm -rf "$OUT" && mkdir -p "$OUT"
WORLD_NODE="$BIN/world_node" "$ROOT/launch_scripts/keystore.sh" "$OUT/keystore" "$SCENARIO" >/dev/null
"$BIN/world_node" simulate --scenario "$SCENARIO" --out "$OUT/simulate" --t-final "$T_FINAL" >/dev/null 2>&1 \
  || die "world_node simulate failed"

startup() { # world_run.json key: a number of its "startup" record
  python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["startup"][sys.argv[2]])' "$1" "$2"
}

echo "| round | $(basename "$SCENARIO") lockstep, $T_FINAL s | steps/s after start-up | start-up to the first step (s) | CPU s, all processes | trajectory.csv = simulate |"
echo "|---|---|---|---|---|---|"
: >"$OUT/rates"
for ((r = 1; r <= ROUNDS; r++)); do
  for mode in plain secure; do
    o="$OUT/${mode}_$r"
    args=()
    [[ $mode == secure ]] && args=(--secure --keystore "$OUT/keystore")
    TIMEFORMAT='%U %S'
    if ! { time "$ROOT/launch_scripts/launch.sh" --isolated --no-build --quiet --scenario "$SCENARIO" \
        --out "$o" --t-final "$T_FINAL" "${args[@]}" >"$o.log" 2>&1; } 2>"$o.cpu"; then
      echo "| $r | $mode | failed, see $o.log | | | |"
      continue
    fi
    rate="$(startup "$o/world_run.json" steady_steps_per_second)"
    first="$(startup "$o/world_run.json" first_step_seconds)"
    cpu="$(awk '{ print $1 + $2 }' "$o.cpu")"
    same=no
    cmp -s "$o/trajectory.csv" "$OUT/simulate/trajectory.csv" && same=yes
    echo "$mode $rate $first $cpu" >>"$OUT/rates"
    printf '| %d | %s | %.0f | %.2f | %.1f | %s |\n' "$r" "$mode" "$rate" "$first" "$cpu" "$same"
  done
done
python3 - "$OUT/rates" <<'EOF'
import statistics, sys
runs = {"plain": [], "secure": []}
for line in open(sys.argv[1]):
    mode, *values = line.split()
    runs[mode].append([float(v) for v in values])
if not runs["plain"] or not runs["secure"]:
    sys.exit("no complete pair of runs")
med = {m: [statistics.median(r[k] for r in runs[m]) for k in range(3)] for m in runs}
(p, pf, pc), (s, sf, sc) = med["plain"], med["secure"]
print(f"\nmedian steps/s: plain {p:.0f}, secure {s:.0f}: secure runs at {s / p:.2f} of plain "
      f"({100 * (p / s - 1):.0f}% more time per step)")
print(f"median start-up to the first step: plain {pf:.2f} s, secure {sf:.2f} s ({sf / pf:.1f}x); "
      f"median CPU: plain {pc:.1f} s, secure {sc:.1f} s ({sc / pc:.1f}x)")
EOF
