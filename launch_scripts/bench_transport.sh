#!/usr/bin/env bash
# The transport's own limit on Example 3's traffic, DDS against Zenoh (issue 11): `swarmbench`
# (a world-like hub, 50 agent-like spokes that each read their own and 2 neighbours' states),
# one markdown table, every row measured in this invocation, each run in a network namespace
# of its own (launch_scripts/netns.sh). Also Example 2's shape (6 spokes) and the round trip
# of one spoke. Needs root (network namespaces).
#
# Usage: launch_scripts/bench_transport.sh [--bin DIR] [--steps K] [--no-build]
#   --bin DIR    the swarmbench binary's directory (default target/release, built here with the
#                `zenoh` feature; FORMATION_BIN_DIR)
#   --steps K    steps timed per run (default 2000)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${FORMATION_BIN_DIR:-$ROOT/target/release}" STEPS=2000 BUILD=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --bin) BIN="$(cd "$2" && pwd)"; shift 2 ;;
    --steps) STEPS="$2"; shift 2 ;;
    --no-build) BUILD=0; shift ;;
    *) echo "bench_transport.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
if [[ $BUILD -eq 1 && "$BIN" == "$ROOT/target/release" ]]; then
  cargo build --release -q -p formation_nodes --features zenoh --bin swarmbench --manifest-path "$ROOT/Cargo.toml"
fi
OUT="$ROOT/target/bench_transport"
rm -rf "$OUT" && mkdir -p "$OUT"

# One run: hub + spokes in one namespace; prints "steps/s median p99 cpu_us_per_spoke_step".
run() { # transport spokes neighbours
  local t="$1" n="$2" k="$3" dir="$OUT/$1_$2"
  mkdir -p "$dir"
  /usr/bin/time -f "%U %S" -o "$dir/cpu" "$ROOT/launch_scripts/netns.sh" bash -c '
    bin="$1" t="$2" n="$3" k="$4" steps="$5" dir="$6"
    for ((i = 0; i < n; i++)); do
      "$bin/swarmbench" --transport "$t" --spokes "$n" --neighbors "$k" spoke --id "$i" 2>"$dir/spoke_$i.log" &
    done
    "$bin/swarmbench" --transport "$t" --spokes "$n" --neighbors "$k" hub --steps "$steps" >"$dir/hub.json" 2>"$dir/hub.log"
    wait
  ' bench "$BIN" "$t" "$n" "$k" "$STEPS" "$dir" || { echo "bench_transport.sh: $t with $n spokes failed, see $dir" >&2; echo "- - - -"; return; }
  python3 - "$dir/hub.json" "$dir/cpu" "$n" "$STEPS" <<'EOF'
import json, sys
h = json.load(open(sys.argv[1]))
user, system = map(float, open(sys.argv[2]).read().split()[-2:])
n, steps = int(sys.argv[3]), int(sys.argv[4])
# CPU of the whole run (discovery included) per spoke-step.
print(f"{h['steps_per_second']:.0f} {h['median_us']:.0f} {h['p99_us']:.0f} {(user + system) * 1e6 / (n * steps):.0f}")
EOF
}

echo "| $STEPS steps, $(nproc) cores | DDS (RustDDS, patched) | Zenoh (router hub, client spokes, TCP) |"
echo "|---|---|---|"
for shape in "1 0" "6 2" "50 2" "50 5"; do
  read -r n k <<<"$shape"
  read -r d_rate d_med d_p99 d_cpu <<<"$(run dds "$n" "$k")"
  read -r z_rate z_med z_p99 z_cpu <<<"$(run zenoh "$n" "$k")"
  echo "| $n spokes x $((k + 1)) states read: steps/s | $d_rate | $z_rate |"
  echo "| $n spokes: step time median / p99 | $d_med us / $d_p99 us | $z_med us / $z_p99 us |"
  echo "| $n spokes: CPU per spoke-step (whole run, user + system) | $d_cpu us | $z_cpu us |"
done
