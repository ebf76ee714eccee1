#!/usr/bin/env bash
# Lockstep Example 2 under impaired links (launch.sh --hosts --impair), one run per row, all
# in this one invocation on this machine: steps/s, the ratio to the unimpaired --hosts run,
# and whether trajectory.csv still equals `world_node simulate`'s byte for byte; then real
# time at 1x over the whole horizon, without and with impairment: the share of agent-steps that
# held an older command (stale) and the objectives. Prints markdown tables (the README's).
# Needs root (network namespaces) and iptables.
#
# Usage: launch_scripts/bench_impair.sh [T_FINAL] [--no-realtime]   (default 10: 1000 steps)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
T_FINAL="${1:-10}"
REALTIME=1
[[ "${2:-}" == --no-realtime ]] && REALTIME=0
OUT="$ROOT/target/bench_impair"
rm -rf "$OUT" && mkdir -p "$OUT"
cargo build --release -q -p formation_nodes -p formation_netem --manifest-path "$ROOT/Cargo.toml"
"$ROOT/target/release/world_node" simulate --scenario "$ROOT/scenarios/example2.toml" \
  --out "$OUT/simulate" --t-final "$T_FINAL" >/dev/null 2>&1

rate() { # dir: steps/s of the run
  awk -F': ' '/"steps_per_second"/ { gsub(/,/, "", $2); printf "%.0f", $2 }' "$1/world_run.json"
}

run() { # label, launch.sh args...
  local label="$1" dir="$OUT/run_$2"; shift 2
  "$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" \
    --out "$dir" --t-final "$T_FINAL" "$@" >"$dir.log" 2>&1 || true
  local same=no r
  cmp -s "$dir/trajectory.csv" "$OUT/simulate/trajectory.csv" && same=yes
  r="$(rate "$dir" 2>/dev/null || echo 0)"
  echo "$label|$r|$same"
}

rows=()
rows+=("$(run "one namespace, loopback" lo --isolated)")
rows+=("$(run "--hosts, no impairment" hosts --hosts)")
base="$(cut -d'|' -f2 <<<"${rows[1]}")"
i=0
for imp in "loss 1%" "loss 5%" "duplicate 5%" "loss 5% duplicate 1%" "loss 10%" "loss 20%" \
  "delay 2ms" "delay 2ms 1ms" "delay 2ms reorder 5%" "loss 5% delay 2ms 1ms duplicate 1%"; do
  rows+=("$(run "--hosts --impair \"$imp\"" "imp$i" --hosts --impair "$imp")")
  i=$((i + 1))
done
echo "| Example 2 lockstep, $T_FINAL s ($(nproc) cores) | steps/s | vs --hosts unimpaired | trajectory.csv = simulate |"
echo "|---|---|---|---|"
for r in "${rows[@]}"; do
  IFS='|' read -r label steps same <<<"$r"
  ratio="$(awk -v a="$steps" -v b="$base" 'BEGIN { if (b > 0) printf "%.2f", a / b; else print "-" }')"
  echo "| $label | $steps | $ratio | $same |"
done

[[ $REALTIME -eq 1 ]] || exit 0
realtime() { # label, launch.sh args...
  local label="$1" dir="$OUT/rt_$2"; shift 2
  "$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" \
    --out "$dir" --mode realtime --realtime-factor 1 "$@" >"$dir.log" 2>&1 || true
  local line stale total
  line="$(grep -o '[0-9]* of [0-9]* agent-steps held a command older' "$dir/logs/world.log" || echo "0 of 0")"
  stale="$(awk '{ print $1 }' <<<"$line")" total="$(awk '{ print $3 }' <<<"$line")"
  awk -v s="$stale" -v n="$total" -v label="$label" -f - "$dir/summary.json" <<'AWK'
/"final_formation_error"/ { gsub(/,/, "", $2); fe = $2 }
/"connected_throughout"/ { gsub(/,/, "", $2); conn = $2 }
/"collision"/ { gsub(/,/, "", $2); coll = $2 }
END { printf "| %s | %.2f%% (%d of %d) | %s | %s | %s |\n", label, (n > 0 ? 100 * s / n : 0), s, n, conn, (coll == "false" ? "none" : "YES"), fe }
AWK
}
echo
echo "| Example 2 real time at 1x, whole horizon | stale agent-steps | connected throughout | collision | final formation error |"
echo "|---|---|---|---|---|"
realtime "--hosts" hosts --hosts
realtime "--hosts --impair \"loss 5%\"" loss5 --hosts --impair "loss 5%"
realtime "--hosts --impair \"loss 5% delay 2ms 1ms duplicate 1%\"" all --hosts \
  --impair "loss 5% delay 2ms 1ms duplicate 1%"
