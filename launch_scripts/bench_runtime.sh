#!/usr/bin/env bash
# The distributed runtime's speed (issue 11), one markdown table, every row measured in this one
# invocation on this machine, each run in a network namespace of its own (launch.sh --isolated):
#   - the transport's own limit: pingpong (two processes, the state/command QoS), round trip;
#   - Example 2 lockstep: steps/s after start-up and time per step / round trip;
#   - the same with six plain rclpy agents (launch.sh --rclpy-agents: rclpy_agent.py, the peer a
#     Python ROS user would write), and how many times faster the Rust agents are;
#   - Example 3 lockstep (52 processes): steps/s to t = 5 s and CPU per agent-step (user +
#     system of every process, t = 5 s run minus t = 1 s run, over the 400 steps between);
#   - start-up: launch to the first step's last command, 8 and 52 processes;
#   - real time: stale agent-steps of Example 2 at 4x and 10x, of Example 3 at 1x;
#   - idle CPU of a waiting run (Example 2 without a certifier: the world and agents wait).
# Needs root (network namespaces).
#
# Usage: launch_scripts/bench_runtime.sh [--bin DIR] [--label TEXT] [--ex3-realtime T] [--no-build]
#   --bin DIR          node binaries to measure (default target/release; FORMATION_BIN_DIR)
#   --label TEXT       the table's first column (default: the binaries' directory)
#   --ex3-realtime T   horizon of Example 3 in real time at 1x (default 20 s; its whole
#                      horizon is 800, about 14 minutes)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${FORMATION_BIN_DIR:-$ROOT/target/release}" LABEL="" EX3_RT=20 BUILD=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --bin) BIN="$(cd "$2" && pwd)"; shift 2 ;;
    --label) LABEL="$2"; shift 2 ;;
    --ex3-realtime) EX3_RT="$2"; shift 2 ;;
    --no-build) BUILD=0; shift ;;
    *) echo "bench_runtime.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
LABEL="${LABEL:-$BIN}"
OUT="$ROOT/target/bench_runtime"
rm -rf "$OUT" && mkdir -p "$OUT"
if [[ $BUILD -eq 1 && "$BIN" == "$ROOT/target/release" ]]; then
  cargo build --release -q -p formation_nodes --manifest-path "$ROOT/Cargo.toml"
fi
export FORMATION_BIN_DIR="$BIN"

json() { # file key...: a number from a JSON file
  python3 -c 'import json, sys
v = json.load(open(sys.argv[1]))
for k in sys.argv[2:]:
    v = v[k]
print(v)' "$@"
}

# Runs launch.sh with a fresh OUT; prints the user + system CPU seconds of the whole tree.
launch() { # dir, launch.sh args...
  local dir="$1"; shift
  /usr/bin/time -f "%U %S" -o "$dir.cpu" "$ROOT/launch_scripts/launch.sh" --no-build --isolated \
    --quiet --out "$dir" "$@" >"$dir.log" 2>&1 || echo "bench_runtime.sh: $dir failed, see $dir.log" >&2
  awk '{ printf "%.3f", $1 + $2 }' "$dir.cpu"
}

stale() { # dir: the stale agent-steps of a real-time run, "P% (S of N)"
  local line s n
  line="$(grep -o '[0-9]* of [0-9]* agent-steps held a command older' "$1/logs/world.log" || echo "0 of 0")"
  s="$(awk '{ print $1 }' <<<"$line")" n="$(awk '{ print $3 }' <<<"$line")"
  awk -v s="$s" -v n="$n" 'BEGIN { printf "%.2f%% (%d of %d)", (n > 0 ? 100 * s / n : 0), s, n }'
}

# 1. The transport: pingpong round trip.
"$ROOT/launch_scripts/netns.sh" bash -c "'$BIN/pingpong' pong & pong=\$!; '$BIN/pingpong' ping --rounds 5000 || exit; wait \$pong" \
  >"$OUT/pingpong.json" 2>"$OUT/pingpong.log"
RTT="$(json "$OUT/pingpong.json" median_us)" RTT99="$(json "$OUT/pingpong.json" p99_us)"

# 2. Example 2 lockstep (start-up from the launch on).
t0="$(date +%s.%N)"
launch "$OUT/ex2" --scenario "$ROOT/scenarios/example2.toml" --t-final 10 >/dev/null
EX2="$(json "$OUT/ex2/world_run.json" startup steady_steps_per_second)"
EX2_START="$(awk -v a="$(json "$OUT/ex2/world_run.json" startup first_step_unix)" -v b="$t0" 'BEGIN { printf "%.2f", a - b }')"
EX2_RATIO="$(awk -v r="$EX2" -v p="$RTT" 'BEGIN { printf "%.1f", 1e6 / r / p }')"

# 2b. The Python peer: the same run with rclpy agents (when the venv is there).
EX2_PY="-" EX2_PY_RATIO="-"
if [[ -x "$ROOT/.venv/bin/python" ]]; then
  launch "$OUT/ex2_rclpy" --scenario "$ROOT/scenarios/example2.toml" --t-final 5 --rclpy-agents >/dev/null
fi
if [[ -f "$OUT/ex2_rclpy/world_run.json" ]]; then  # (binaries older than --rclpy-agents: none)
  EX2_PY="$(json "$OUT/ex2_rclpy/world_run.json" startup steady_steps_per_second)"
  EX2_PY_RATIO="$(awk -v r="$EX2" -v p="$EX2_PY" 'BEGIN { printf "%.1fx", r / p }')"
  EX2_PY="$(printf '%.0f' "$EX2_PY")"
fi

# 3. Example 3 lockstep, 52 processes: t = 1 and t = 5, CPU of the difference.
cpu1="$(launch "$OUT/ex3_1" --scenario "$ROOT/scenarios/example3.toml" --t-final 1 --startup-timeout 300)"
t0="$(date +%s.%N)"
cpu5="$(launch "$OUT/ex3_5" --scenario "$ROOT/scenarios/example3.toml" --t-final 5 --startup-timeout 300)"
EX3="$(json "$OUT/ex3_5/world_run.json" startup steady_steps_per_second)"
EX3_START="$(awk -v a="$(json "$OUT/ex3_5/world_run.json" startup first_step_unix)" -v b="$t0" 'BEGIN { printf "%.2f", a - b }')"
EX3_CPU="$(awk -v a="$cpu5" -v b="$cpu1" 'BEGIN { printf "%.0f", (a - b) * 1e6 / (50 * 400) }')"

# 4. Real time.
launch "$OUT/rt2_4" --scenario "$ROOT/scenarios/example2.toml" --mode realtime --realtime-factor 4 >/dev/null
launch "$OUT/rt2_10" --scenario "$ROOT/scenarios/example2.toml" --mode realtime --realtime-factor 10 >/dev/null
launch "$OUT/rt3_1" --scenario "$ROOT/scenarios/example3.toml" --mode realtime --realtime-factor 1 \
  --t-final "$EX3_RT" --startup-timeout 300 >/dev/null

# 5. Idle CPU: Example 2 without a certifier waits; CPU of its processes over 5 s, 3 s after
# the launch (start-up done).
idle_dir="$OUT/idle"
"$ROOT/launch_scripts/launch.sh" --no-build --isolated --quiet --no-certifier --out "$idle_dir" \
  --scenario "$ROOT/scenarios/example2.toml" --timeout 12 >"$idle_dir.log" 2>&1 &
launcher=$!
ticks() { # "T P": user + system clock ticks and count of the node processes in the launch's namespace
  local t=0 n=0 p ns
  ns="$(readlink "/proc/$(cat "$idle_dir/netns.pid")/ns/net")"
  for p in $(pgrep -x 'world_node|agent_node' || true); do
    [[ "$(readlink "/proc/$p/ns/net" 2>/dev/null)" == "$ns" ]] || continue
    t=$((t + $(awk '{ print $14 + $15 }' "/proc/$p/stat" 2>/dev/null || echo 0)))
    n=$((n + 1))
  done
  echo "$t $n"
}
sleep 3
read -r a _ <<<"$(ticks)"
sleep 5
read -r b IDLE_PROCS <<<"$(ticks)"
wait "$launcher" || true
IDLE="$(awk -v a="$a" -v b="$b" -v hz="$(getconf CLK_TCK)" 'BEGIN { printf "%.1f", 100 * (b - a) / hz / 5 }')"

echo "| $LABEL ($(nproc) cores) | figure |"
echo "|---|---|"
echo "| pingpong round trip, median / p99 | $(printf '%.0f' "$RTT") us / $(printf '%.0f' "$RTT99") us |"
echo "| Example 2 lockstep, steps/s after start-up | $(printf '%.0f' "$EX2") |"
echo "| Example 2 lockstep, time per step / round trip | $EX2_RATIO |"
echo "| Example 2 lockstep, 6 rclpy agents (rclpy_agent.py), steps/s; Rust agents faster by | $EX2_PY; $EX2_PY_RATIO |"
echo "| Example 3 lockstep (52 processes), steps/s after start-up | $(printf '%.0f' "$EX3") |"
echo "| Example 3 lockstep, CPU per agent-step (user + system) | $EX3_CPU us |"
echo "| start-up to the first step, 8 / 52 processes | $EX2_START s / $EX3_START s |"
echo "| Example 2 real time 4x, stale agent-steps | $(stale "$OUT/rt2_4") |"
echo "| Example 2 real time 10x, stale agent-steps | $(stale "$OUT/rt2_10") |"
echo "| Example 3 real time 1x to t = $EX3_RT, stale agent-steps | $(stale "$OUT/rt3_1") |"
echo "| idle CPU of a waiting Example 2 ($IDLE_PROCS node processes) | $IDLE% of a core |"
