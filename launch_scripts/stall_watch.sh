#!/usr/bin/env bash
# Stall hunting: runs a launch again and again and dumps the stacks (gdb, every thread) of any
# node that stops making progress. Found RustDDS patch 3 (third_party/rustdds/PATCHES.md).
# Needs gdb (apt-get install gdb) and root; runs are --isolated.
#
# usage: stall_watch.sh TAG RUNS SCENARIO [LOAD] [extra launch.sh args...]
#   TAG       name prefix of the out dirs: /tmp/stall/TAG_runN (never overwritten)
#   RUNS      number of runs
#   SCENARIO  scenarios/example3.toml | scenarios/example2.toml | scenarios/example2_printed.toml
#   LOAD      number of busy loops beside the run (default 0)
#
# Watchdog while a run goes:
#  - every second, the main thread (tid == pid) of every agent_node is sampled
#    (/proc/PID/task/PID/wchan, stat); a main thread that is in a futex wait for
#    FUTEX_SECS consecutive seconds is dumped with gdb (all threads) once;
#  - when the run is older than STUCK_SECS, every agent whose log has <= 1 line or whose
#    main thread is not in epoll is dumped; if none is, all agents are dumped;
#    then the run is stopped (SIGTERM to the launch).
# Summary lines go to /tmp/stall/summary.txt.
set -u
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TAG="$1"; RUNS="$2"; SCEN="$3"; LOAD="${4:-0}"; shift 3; [[ $# -gt 0 ]] && shift
EXTRA=("$@")
FUTEX_SECS="${FUTEX_SECS:-8}"
STUCK_SECS="${STUCK_SECS:-60}"
BASE=/tmp/stall
mkdir -p "$BASE"
SUM="$BASE/summary.txt"
BIN="${FORMATION_BIN_DIR:-$ROOT/target/release}"  # launch.sh honours FORMATION_BIN_DIR too
export FORMATION_BIN_DIR="$BIN"

LOADPIDS=()
for ((l = 0; l < LOAD; l++)); do (while :; do :; done) & LOADPIDS+=($!); done
# TASKSET=0 runs the whole launch on CPU 0 only
cleanup() { for p in "${LOADPIDS[@]}"; do kill "$p" 2>/dev/null; done; }
trap cleanup EXIT

dump() { # pid file why
  local p=$1 f=$2 why=$3
  {
    echo "### pid $p: $why"
    echo "### cmdline: $(tr '\0' ' ' < /proc/$p/cmdline 2>/dev/null)"
    for t in /proc/$p/task/*; do
      echo "### task $(basename $t) $(cat $t/comm 2>/dev/null) wchan=$(cat $t/wchan 2>/dev/null) state=$(awk '{print $3}' $t/stat 2>/dev/null)"
    done
    timeout 60 gdb -p "$p" -batch -ex "set pagination off" -ex "thread apply all bt" 2>&1
  } > "$f"
}

main_state() { # pid -> "wchan state"
  local p=$1
  local sc; sc=$(cut -d' ' -f1 /proc/$p/task/$p/syscall 2>/dev/null)
  case "$sc" in 202) sc=futex ;; 232|281|441) sc=ep_poll ;; esac
  echo "$sc $(cat /proc/$p/task/$p/wchan 2>/dev/null) $(awk '{print $3}' /proc/$p/task/$p/stat 2>/dev/null)"
}

for ((i = 1; i <= RUNS; i++)); do
  OUT="$BASE/${TAG}_run$i"
  k=0; while [[ -e "$OUT" ]]; do k=$((k + 1)); OUT="$BASE/${TAG}_run${i}_$k"; done
  mkdir -p "$OUT"
  T0=$(date +%s)
  ${TASKSET:+taskset -c $TASKSET} "$ROOT/launch_scripts/launch.sh" --no-build --isolated --scenario "$ROOT/$SCEN" --mode lockstep \
    --t-final 1 --startup-timeout 120 --out "$OUT" "${EXTRA[@]}" > "$OUT/launch.out" 2>&1 &
  L=$!
  declare -A FUT=() DUMPED=()
  stuck=0
  while kill -0 $L 2>/dev/null; do
    sleep 1
    now=$(date +%s)
    for p in $(pgrep -f "^$BIN/agent_node --scenario $ROOT/$SCEN") $(pgrep -f "^$BIN/world_node run"); do
      st=$(main_state $p)
      if [[ "$st" == futex* ]]; then
        FUT[$p]=$(( ${FUT[$p]:-0} + 1 ))
      else
        FUT[$p]=0
      fi
      if [[ ${FUT[$p]} -ge $FUTEX_SECS && -z "${DUMPED[$p]:-}" ]]; then
        id=$(tr '\0' ' ' < /proc/$p/cmdline | grep -o -- "--id [0-9]*" | cut -d' ' -f2)
        id=${id:-world}
        echo "$(date +%T) $OUT: agent $id (pid $p) main thread in futex ${FUT[$p]} s; dumping" | tee -a "$SUM"
        dump $p "$OUT/stacks_agent_${id}_futex.txt" "main thread futex for ${FUT[$p]} s ($st)"
        DUMPED[$p]=1
        stuck=1
      fi
    done
    # a futex stall was dumped: give other agents QUICK_SECS to show theirs, then stop the run
    if [[ $stuck -eq 1 && -z "${FIRST_STUCK:-}" ]]; then FIRST_STUCK=$now; fi
    if [[ -n "${FIRST_STUCK:-}" && $((now - FIRST_STUCK)) -ge ${QUICK_SECS:-10} ]]; then
      for p in $(pgrep -f "^$BIN/world_node run"); do
        dump $p "$OUT/stacks_world.txt" "stalled run: world"
      done
      echo "$(date +%T) $OUT: stopping the stalled run" | tee -a "$SUM"
      # $L is unshare, which ignores SIGTERM while it waits: signal launch.sh, its child
      for c in $(pgrep -P $L); do kill -TERM $c 2>/dev/null; done
      break
    fi
    if [[ $((now - T0)) -ge $STUCK_SECS ]]; then
      echo "$(date +%T) $OUT: run older than $STUCK_SECS s; dumping suspects" | tee -a "$SUM"
      n=0
      for p in $(pgrep -f "^$BIN/agent_node --scenario $ROOT/$SCEN"); do
        id=$(tr '\0' ' ' < /proc/$p/cmdline | grep -o -- "--id [0-9]*" | cut -d' ' -f2)
        lines=$(wc -l < "$OUT/logs/agent_$id.log" 2>/dev/null || echo 0)
        st=$(main_state $p)
        if [[ $lines -le 1 || "$st" != ep_poll* ]]; then
          [[ -n "${DUMPED[$p]:-}" ]] && continue
          dump $p "$OUT/stacks_agent_${id}_late.txt" "late: $lines log lines, main $st"
          n=$((n + 1))
        fi
      done
      if [[ $n -eq 0 && $stuck -eq 0 ]]; then
        for p in $(pgrep -f "^$BIN/(agent|world)_node"); do
          nm=$(tr '\0' ' ' < /proc/$p/cmdline | grep -o -- "--id [0-9]*" | cut -d' ' -f2)
          dump $p "$OUT/stacks_all_${nm:-world}_$p.txt" "late, all"
        done
      fi
      stuck=1
      for p in $(pgrep -f "^$BIN/world_node run"); do
        dump $p "$OUT/stacks_world.txt" "late: world"
      done
      for c in $(pgrep -P $L); do kill -TERM $c 2>/dev/null; done
      break
    fi
  done
  wait $L; rc=$?
  unset FUT DUMPED FIRST_STUCK
  T1=$(date +%s)
  kill_lines=$(grep -c "ignored SIGTERM" "$OUT/launch.out" 2>/dev/null)
  echo "$(date +%T) $TAG run $i: rc=$rc wall=$((T1 - T0))s stuck=$stuck load=$LOAD cap=${AMP_NOTIFY_CAP:-} bin=$BIN taskset=${TASKSET:-} sigkill=$kill_lines out=$OUT" | tee -a "$SUM"
  if [[ $rc -eq 0 && $stuck -eq 0 ]]; then
    # keep only the small files of passing runs
    rm -f "$OUT/trajectory.csv" "$OUT"/*.svg
  fi
done
