#!/usr/bin/env bash
# What a crash costs: lockstep Example 2 to T_FINAL, undisturbed and with one SIGKILL halfway
# (of agent 3, then of the world), RUNS times each, all in this one invocation and in one
# network namespace of its own. Prints a markdown table (the README's): the median wall time
# of launch.sh from start to end, the median extra time a crash costs (detection by launch.sh,
# the new process's start, discovery, and for the world its resume from the checkpoint), and
# whether every run's trajectory.csv still equals `world_node simulate`'s byte for byte.
# Needs root (network namespaces).
#
# Usage: launch_scripts/bench_restart.sh [T_FINAL] [RUNS]   (defaults 5 and 3)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
T_FINAL="${1:-5}" RUNS="${2:-3}"
if [[ -z "${FORMATION_NETNS:-}" ]]; then
  cargo build --release -q -p formation_nodes --manifest-path "$ROOT/Cargo.toml"
  FORMATION_NETNS=1 exec "$ROOT/launch_scripts/netns.sh" env FORMATION_NETNS=1 "$0" "$@"
fi
OUT="$ROOT/target/bench_restart"
rm -rf "$OUT" && mkdir -p "$OUT"
"$ROOT/target/release/world_node" simulate --scenario "$ROOT/scenarios/example2.toml" \
  --out "$OUT/simulate" --t-final "$T_FINAL" >/dev/null 2>&1
ROWS=$(awk -v t="$T_FINAL" 'BEGIN { printf "%d", t / 0.01 + 1 }')  # trajectory rows at the end

# One run: launch.sh in the background; `victim` (agent_3, world or none) is SIGKILLed once
# trajectory.csv holds half the rows. Prints "seconds same".
run() { # dir victim
  local dir="$1" victim="$2" start end pid same=no
  start=$(date +%s%N)
  "$ROOT/launch_scripts/launch.sh" --no-build --scenario "$ROOT/scenarios/example2.toml" \
    --out "$dir" --t-final "$T_FINAL" >"$dir.log" 2>&1 &
  local launch=$!
  if [[ "$victim" != none ]]; then
    local pattern="world_node run"
    [[ "$victim" == agent_3 ]] && pattern="agent_node .*--id 3 "
    # Halfway: the file has ROWS/2 lines (polled: the run gives no other signal of its progress).
    until [[ -f "$dir/trajectory.csv" && $(wc -l <"$dir/trajectory.csv") -gt $((ROWS / 2)) ]]; do
      kill -0 "$launch" 2>/dev/null || break
      sleep 0.01
    done
    pid="$(pgrep -P "$launch" -f "$pattern" | head -1)"
    [[ -n "$pid" ]] && kill -KILL "$pid"
  fi
  wait "$launch" || true
  end=$(date +%s%N)
  cmp -s "$dir/trajectory.csv" "$OUT/simulate/trajectory.csv" && same=yes
  awk -v ns=$((end - start)) -v same=$same 'BEGIN { printf "%.2f %s\n", ns / 1e9, same }'
}

median() { sort -n | awk '{ v[NR] = $1 } END { print (NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2) }'; }

declare -A MEDIAN SAME
for victim in none agent_3 world; do
  times=() SAME[$victim]=yes
  for ((r = 1; r <= RUNS; r++)); do
    read -r seconds same < <(run "$OUT/${victim}_$r" "$victim")
    times+=("$seconds")
    [[ "$same" == yes ]] || SAME[$victim]=no
  done
  MEDIAN[$victim]="$(printf '%s\n' "${times[@]}" | median)"
done
echo "| Example 2 lockstep to t = $T_FINAL, $RUNS runs each ($(nproc) cores) | median wall time (s) | a crash costs (s) | trajectory.csv = simulate |"
echo "|---|---|---|---|"
for victim in none agent_3 world; do
  label="undisturbed"
  [[ $victim == agent_3 ]] && label="agent 3 SIGKILLed halfway, restarted"
  [[ $victim == world ]] && label="the world SIGKILLed halfway, resumed from its checkpoint"
  extra="$(awk -v a="${MEDIAN[$victim]}" -v b="${MEDIAN[none]}" 'BEGIN { printf "%.2f", a - b }')"
  [[ $victim == none ]] && extra="-"
  echo "| $label | ${MEDIAN[$victim]} | $extra | ${SAME[$victim]} |"
done
