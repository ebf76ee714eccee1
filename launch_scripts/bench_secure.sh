#!/usr/bin/env bash
# What DDS Security costs: a scenario (default Example 2) in lockstep, plain and `--secure` in turn,
# ROUNDS times in one invocation (so that the machine's load falls on both alike), each run in
# a network namespace of its own (launch.sh --isolated). One markdown table: steps/s after
# start-up and start-up to the first step (world_run.json "startup"), the CPU seconds of the
# whole launch (user + system of every process it started, from bash's `time`), whether
# trajectory.csv is `world_node simulate`'s byte for byte, then the medians and their ratios. The
# secured runs of a mode share one keystore (launch_scripts/keystore.sh), made before the first
# round: `origin` is what `launch.sh --secure` makes by default (RTPS protection
# ENCRYPT_WITH_ORIGIN_AUTHENTICATION, keystore.sh --origin-authentication on), `encrypt` the same
# without origin authentication (ENCRYPT, --origin-authentication off). Needs root.
#
# Usage: launch_scripts/bench_secure.sh [--scenario FILE] [--rounds N] [--t-final T]
#          [--modes LIST] [--no-build]
#   --scenario FILE  the scenario (default scenarios/example2.toml)
#   --rounds N       rounds, each one run of every mode in turn (default 3)
#   --modes LIST     comma-separated, from plain, encrypt and origin (default plain,origin); the
#                    ratios are to the first
#   --t-final T      simulated seconds per run (default 10: 1,000 steps)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ROUNDS=3 T_FINAL=10 BUILD=1 SCENARIO="$ROOT/scenarios/example2.toml" MODES=plain,origin
die() { echo "bench_secure.sh: error: $*" >&2; exit 2; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds) [[ "${2:-}" =~ ^[1-9][0-9]*$ ]] || die "--rounds: expected a positive integer, got '${2:-}'"; ROUNDS="$2"; shift 2 ;;
    --t-final) [[ "${2:-}" =~ ^[0-9]+(\.[0-9]+)?$ ]] || die "--t-final: expected seconds, got '${2:-}'"; T_FINAL="$2"; shift 2 ;;
    --scenario) [[ -f "${2:-}" ]] || die "--scenario: no such file '${2:-}'"; SCENARIO="$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"; shift 2 ;;
    --modes) [[ "${2:-}" =~ ^(plain|encrypt|origin)(,(plain|encrypt|origin))*$ ]] \
        || die "--modes: expected a comma-separated list of plain, encrypt and origin, got '${2:-}'"
      MODES="$2"; shift 2 ;;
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
IFS=, read -r -a modes <<<"$MODES"
for k in encrypt origin; do
  [[ ",$MODES," == *",$k,"* ]] || continue
  on=off; [[ $k == origin ]] && on=on
  WORLD_NODE="$BIN/world_node" "$ROOT/launch_scripts/keystore.sh" "$OUT/keystore_$k" "$SCENARIO" \
    --origin-authentication "$on" >/dev/null
done
"$BIN/world_node" simulate --scenario "$SCENARIO" --out "$OUT/simulate" --t-final "$T_FINAL" >/dev/null 2>&1 \
  || die "world_node simulate failed"

startup() { # world_run.json key: a number of its "startup" record
  python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["startup"][sys.argv[2]])' "$1" "$2"
}

echo "| round | $(basename "$SCENARIO") lockstep, $T_FINAL s | steps/s after start-up | start-up to the first step (s) | CPU s, all processes | trajectory.csv = simulate |"
echo "|---|---|---|---|---|---|"
: >"$OUT/rates"
for ((r = 1; r <= ROUNDS; r++)); do
  for mode in "${modes[@]}"; do
    o="$OUT/${mode}_$r"
    args=()
    [[ $mode == plain ]] || args=(--secure --keystore "$OUT/keystore_$mode")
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
python3 - "$OUT/rates" "${modes[@]}" <<'EOF'
import statistics, sys
order = sys.argv[2:]
runs = {m: [] for m in order}
for line in open(sys.argv[1]):
    mode, *values = line.split()
    runs[mode].append([float(v) for v in values])
if any(not runs[m] for m in order):
    sys.exit("a mode has no complete run")
med = {m: [statistics.median(r[k] for r in runs[m]) for k in range(3)] for m in order}
base = order[0]
b, bf, bc = med[base]
print()
for m in order:
    s, sf, sc = med[m]
    print(f"{m}: median {s:.0f} steps/s, start-up to the first step {sf:.2f} s, CPU {sc:.1f} s")
for m in order[1:]:
    s, sf, sc = med[m]
    print(f"{m} against {base}: steps/s {s / b:.2f}x ({100 * (b / s - 1):.0f}% more time per "
          f"step), start-up {sf / bf:.1f}x, CPU {sc / bc:.1f}x")
EOF
