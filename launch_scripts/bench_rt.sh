#!/usr/bin/env bash
# Real time under load: Example 3 (or --scenario) at 1x beside two CPU hogs per core, with
# the normal policy and with --rt-priority (and --pin), then alone for reference. Prints one
# markdown row per run: stale agent-steps (a command older than the world's step was held),
# late steps and the world's stalls, from world_run.json and world.log.
#
# Usage: launch_scripts/bench_rt.sh [--scenario FILE] [--t-final T] [--priority P]
#            [--hogs-per-core K] [--out DIR]
#   defaults: scenarios/example3.toml, T = 60, P = 50, K = 2, DIR = target/bench_rt.
# Run it alone on the machine (needs root: --isolated and SCHED_FIFO); the hogs are busy
# loops at the normal policy and nice 0, K pinned to every CPU.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SCENARIO="$ROOT/scenarios/example3.toml" T_FINAL=60 PRIORITY=50 HOGS=2 OUT="$ROOT/target/bench_rt"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenario) SCENARIO="$2"; shift 2 ;;
    --t-final) T_FINAL="$2"; shift 2 ;;
    --priority) PRIORITY="$2"; shift 2 ;;
    --hogs-per-core) HOGS="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) echo "bench_rt.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
rm -rf "$OUT" && mkdir -p "$OUT"

HOG_PIDS=()
hogs_start() {
  local cpu k
  for ((cpu = 0; cpu < $(nproc); cpu++)); do
    for ((k = 0; k < HOGS; k++)); do
      taskset -c "$cpu" bash -c 'while :; do :; done' &
      HOG_PIDS+=($!)
    done
  done
}
hogs_stop() { [[ ${#HOG_PIDS[@]} -eq 0 ]] || kill "${HOG_PIDS[@]}" 2>/dev/null; wait "${HOG_PIDS[@]}" 2>/dev/null || true; HOG_PIDS=(); }
trap hogs_stop EXIT

row() { # label dir: a markdown row of a finished run
  python3 - "$1" "$2" <<'PY'
import json, re, sys
label, d = sys.argv[1:]
run = json.load(open(d + "/world_run.json"))
rt = run.get("realtime") or {}
log = open(d + "/logs/world.log", errors="replace").read()
m = re.search(r"(\d+) of (\d+) agent-steps held a command older", log)
stale, total = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
share = 100 * stale / total if total else 0
code = json.load(open(d + "/processes.json"))["exit_code"]
print(f"| {label} | {share:.2f}% ({stale} of {total}) | {rt.get('late_steps', '-')} | "
      f"{rt.get('braked_agent_steps', '-')} | {rt.get('stalls', '-')} | {code} |")
PY
}

run() { # label dir, launch.sh flags...
  local label="$1" dir="$OUT/$2"; shift 2
  "$ROOT/launch_scripts/launch.sh" --isolated --quiet --mode realtime --scenario "$SCENARIO" \
    --t-final "$T_FINAL" --out "$dir" "$@" >"$dir.log" 2>&1 || true
  row "$label" "$dir"
}

echo "bench_rt.sh: $(basename "$SCENARIO") at 1x to t = $T_FINAL, $HOGS hogs per CPU ($(nproc) CPUs), load before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "| run | stale agent-steps | late steps | braked agent-steps | stalls | exit |"
echo "|---|---|---|---|---|---|"
hogs_start
run "hogs, normal policy" hogs_plain
run "hogs, --rt-priority $PRIORITY" hogs_rt --rt-priority "$PRIORITY"
run "hogs, --rt-priority $PRIORITY --pin" hogs_rt_pin --rt-priority "$PRIORITY" --pin
hogs_stop
run "alone, normal policy" alone_plain
run "alone, --rt-priority $PRIORITY" alone_rt --rt-priority "$PRIORITY"
