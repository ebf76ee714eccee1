#!/usr/bin/env bash
# Soak and chaos: one launch of a scenario under a fault schedule drawn from a seed, then the
# checks a long run must pass. Usage:
#
#   launch_scripts/chaos.sh --scenario FILE --out DIR --seed S --faults N
#       [--every SECONDS] [--mode lockstep|realtime] [LAUNCH.SH FLAGS...]
#
# launch.sh runs in a network namespace of its own (--isolated) with --out DIR, so DIR holds
# the usual run files (trajectory.csv, summary.json, processes.json, logs/). Beside it the
# schedule runs: N faults, the first about --every seconds (default 3) after the run is under
# way and the next ones about --every apart (uniform in [every/2, 3 every/2]), each drawn
# from S:
#   kill_agent      SIGKILL of an agent (launch.sh restarts it)
#   kill_world      SIGKILL of the world (restarted with --resume from its checkpoint)
#   stop_agent      SIGSTOP of an agent for 0.5-5 s
#   stop_world      SIGSTOP of the world for 0.5-5 s
#   kill_certifier  SIGKILL of the certifier before its verdict (only as the first fault)
#   partition       with --hosts: all input of one host dropped for 1-3 s
#   loss_burst      30% of the input of one host (the whole namespace without --hosts)
#                   dropped for 1-3 s
# Every few seconds it samples the resident memory (VmRSS, kB) and the open file descriptors
# of every node process. At the end it writes DIR/chaos.json:
#   faults              [{t, step, kind, target}] (t: seconds since the launch; step: rows of
#                       trajectory.csv by then, the world's step when it records every step)
#   exit_code           launch.sh's
#   equal_to_simulate   lockstep: trajectory.csv byte for byte equal to `world_node simulate`
#                       with the same --t-final (null in real time)
#   orphans             node processes of the run left after launch.sh ended
#   samples             [{t, name, pid, rss_kb, fds}]
#   growth              per long-lived process (alive for more than 90 s): rss and fds growth
#                       after its first minute, as fractions
#   interrupted         stopped from outside (SIGINT or SIGTERM): the run was shut down early
#   passed              not interrupted, exit 0, equal (lockstep), no orphans, every growth
#                       under 10%
# and exits 0 when `passed`, 1 otherwise.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="$ROOT/target/release"
die() { echo "chaos.sh: $*" >&2; exit 2; }

SCENARIO="" OUT="" SEED="" FAULTS="" EVERY=3 MODE=lockstep HOSTS=0 T_FINAL="" PASS=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenario) SCENARIO="${2:-}"; shift 2 ;;
    --out) OUT="${2:-}"; shift 2 ;;
    --seed) SEED="${2:-}"; shift 2 ;;
    --faults) FAULTS="${2:-}"; shift 2 ;;
    --every) EVERY="${2:-}"; shift 2 ;;
    --mode) MODE="${2:-}"; PASS+=(--mode "$MODE"); shift 2 ;;
    --hosts) HOSTS=1; PASS+=(--hosts); shift ;;
    --t-final) T_FINAL="${2:-}"; PASS+=(--t-final "$T_FINAL"); shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) PASS+=("$1"); shift ;;
  esac
done
[[ -f "$SCENARIO" ]] || die "--scenario: no such file '$SCENARIO'"
[[ -n "$OUT" ]] || die "--out: required"
[[ "$SEED" =~ ^[0-9]+$ ]] || die "--seed: expected a non-negative integer, got '$SEED'"
[[ "$FAULTS" =~ ^[0-9]+$ ]] || die "--faults: expected a non-negative integer, got '$FAULTS'"
[[ "$EVERY" =~ ^[0-9]+(\.[0-9]+)?$ ]] && awk -v e="$EVERY" 'BEGIN { exit !(e > 0) }' \
  || die "--every: expected a positive number of seconds, got '$EVERY'"
[[ "$MODE" == lockstep || "$MODE" == realtime ]] || die "--mode: expected lockstep or realtime, got '$MODE'"
[[ $(id -u) -eq 0 ]] || die "needs root (the run is --isolated, faults use nsenter)"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
RANDOM=$SEED
LOG="$OUT/chaos"
: >"$LOG.faults"; : >"$LOG.samples"

START=$(date +%s%N)
now() { awk -v a="$START" -v b="$(date +%s%N)" 'BEGIN { printf "%.3f", (b - a) / 1e9 }'; }
rows() { # rows of trajectory.csv after the header (0 before the world wrote it)
  local r=0; [[ -f "$OUT/trajectory.csv" ]] && r=$( { wc -l <"$OUT/trajectory.csv"; } 2>/dev/null || echo 0)
  echo $(( r > 1 ? r - 2 : 0 ))
}
# A uniform draw in [lo, hi) seconds, from the seeded $RANDOM.
draw() { awk -v lo="$1" -v hi="$2" -v r="$RANDOM" 'BEGIN { printf "%.2f", lo + (hi - lo) * r / 32768 }'; }

# SIGINT back to its default: started in the background of a non-interactive shell, this
# script inherited it ignored, and so would launch.sh.
env --default-signal=INT "$ROOT/launch_scripts/launch.sh" --isolated --scenario "$SCENARIO" \
  --out "$OUT" "${PASS[@]}" >"$LOG.launch.log" 2>&1 &
L=$!
running() { kill -0 "$L" 2>/dev/null; }
# Stopped from outside (Ctrl-C, SIGTERM, a timeout): no more faults, the run is shut down as
# launch.sh does on that signal, and chaos.json is still written (interrupted, not passed).
# The same signal goes on to launch.sh (which a Ctrl-C also reaches directly): its first
# signal names its exit code, 130 or 143.
INTERRUPTED=0
trap 'INTERRUPTED=1; kill -INT "$L" 2>/dev/null || true' INT
trap 'INTERRUPTED=1; kill -TERM "$L" 2>/dev/null || true' TERM

# The run's namespace (launch.sh --isolated writes netns.pid), and its node processes.
for _ in $(seq 1 600); do [[ -s "$OUT/netns.pid" ]] && break; running || break; sleep 0.05; done
NS_PID="$(cat "$OUT/netns.pid" 2>/dev/null || echo)"
NS="$(readlink "/proc/$NS_PID/ns/net" 2>/dev/null || echo none)"
# Every process started under launch.sh, at any depth (the namespace wrappers of --isolated
# and --hosts in between).
descendants() { local c; for c in $(pgrep -P "$1"); do echo "$c"; descendants "$c"; done; }
nodes() { # name pid, one a line, of the run's node processes
  local p name args
  for p in $(descendants "$L"); do
    name="$(cat "/proc/$p/comm" 2>/dev/null)" || continue
    case "$name" in
      agent_node) args="$( { tr '\0' ' ' <"/proc/$p/cmdline"; } 2>/dev/null)" || continue
                  name="agent_$(grep -o -- '--id [0-9]*' <<<"$args" | cut -d' ' -f2)" ;;
      world_node) name=world ;;
      certifier_node) name=certifier ;;
      *) continue ;;
    esac
    echo "$name $p"
  done
}
pid_of() { nodes | awk -v n="$1" '$1 == n { print $2; exit }'; }
N="$("$BIN/world_node" info --scenario "$SCENARIO" --json | python3 -c 'import json, sys; print(json.load(sys.stdin)["n_agents"])')"

sample() {
  local t; t="$(now)"
  nodes | while read -r name p; do
    local rss fds
    rss="$(awk '/^VmRSS:/ { print $2 }' "/proc/$p/status" 2>/dev/null)" || continue
    fds="$(ls "/proc/$p/fd" 2>/dev/null | wc -l)"
    [[ -n "$rss" ]] && echo "$t $name $p $rss $fds" >>"$LOG.samples"
  done
}
note() { echo "$(now) $(rows) $1 $2" >>"$LOG.faults"; echo "chaos.sh: t = $(now) s: $1 $2" >&2; }
# Drops a share of one process's input (all of the namespace's without --hosts) for a while,
# in the background so the schedule goes on.
drop_input() { # pid probability seconds
  local rule=(INPUT -j DROP)
  [[ "$2" != 1 ]] && rule=(INPUT -m statistic --mode random --probability "$2" -j DROP)
  ( nsenter -t "$1" -n iptables -I "${rule[@]}" && sleep "$3"; nsenter -t "$1" -n iptables -D "${rule[@]}" 2>/dev/null || true ) &
}

inject() { # index
  local kinds=(kill_agent kill_agent stop_agent stop_world kill_world loss_burst)
  [[ $HOSTS -eq 1 ]] && kinds+=(partition)
  local kind="${kinds[$((RANDOM % ${#kinds[@]}))]}" agent="agent_$((1 + RANDOM % N))" p d
  case "$kind" in
    kill_agent) p="$(pid_of "$agent")"; [[ -n "$p" ]] && kill -KILL "$p" && note "$kind" "$agent" ;;
    kill_world) p="$(pid_of world)"; [[ -n "$p" ]] && kill -KILL "$p" && note "$kind" world ;;
    stop_agent|stop_world)
      local target=world; [[ "$kind" == stop_agent ]] && target="$agent"
      p="$(pid_of "$target")"; d="$(draw 0.5 5)"
      if [[ -n "$p" ]] && kill -STOP "$p"; then
        note "$kind" "$target:${d}s"; ( sleep "$d"; kill -CONT "$p" 2>/dev/null || true ) &
      fi ;;
    partition|loss_burst)
      local target="$agent" share=1; [[ "$kind" == loss_burst ]] && share=0.3
      [[ $((RANDOM % 3)) -eq 0 ]] && target=world
      d="$(draw 1 3)"
      if [[ $HOSTS -eq 1 ]]; then p="$(pid_of "$target")"; else p="$NS_PID"; target=namespace; fi
      [[ -n "$p" ]] && drop_input "$p" "$share" "$d" && note "$kind" "$target:${d}s" ;;
  esac
}

done_faults=0
# One seed in four kills the certifier before its verdict, as soon as it runs (the first fault).
if [[ $FAULTS -gt 0 && $((RANDOM % 4)) -eq 0 ]]; then
  for _ in $(seq 1 400); do p="$(pid_of certifier)"; [[ -n "$p" ]] && break; running || break; sleep 0.025; done
  if [[ -n "${p:-}" && ! -e "$OUT/certificate.json" ]] && kill -KILL "$p" 2>/dev/null; then
    note kill_certifier certifier
    done_faults=1
  fi
fi
# The schedule: wait until the run is under way, then the faults about --every apart.
for _ in $(seq 1 1200); do [[ $(rows) -gt 10 || -e "$OUT/certificate.json" ]] && break; running || break; sleep 0.05; done
# The time of the next fault: `every` (uniform in [every/2, 3 every/2]) after $1.
next_after() { awk -v n="$1" -v d="$(draw "$(awk -v e="$EVERY" 'BEGIN { print e / 2 }')" "$(awk -v e="$EVERY" 'BEGIN { print 1.5 * e }')")" 'BEGIN { print n + d }'; }
next="$(next_after "$(now)")"
last_sample=0
# Without -e while the run goes on: a Ctrl-C reaches the whole process group, so a command
# substitution of this script's (a subshell, without the trap) may die of it, and its
# failure must not end the script before chaos.json is written.
set +e
while running; do
  t="$(now)"
  if awk -v t="$t" -v s="$last_sample" 'BEGIN { exit !(t - s >= 3) }'; then sample; last_sample="$t"; fi
  if [[ $INTERRUPTED -eq 0 && $done_faults -lt $FAULTS ]] && awk -v t="$t" -v n="$next" 'BEGIN { exit !(t >= n) }'; then
    inject "$done_faults" || true
    done_faults=$((done_faults + 1))
    next="$(next_after "$t")"
  fi
  sleep 0.2
done
# launch.sh's exit code (a wait cut short by a trapped signal returns above 128 while it runs).
code=0
while :; do wait "$L" && code=0 || code=$?; running || break; done
wait  # the CONT and iptables helpers
set -e
# Orphans: node processes seen during the run (in the samples) still alive after launch.sh
# ended (a left node is no longer under launch.sh, so descendants cannot find it).
orphans=""
for p in $(awk '{ print $3 }' "$LOG.samples" | sort -u); do
  case "$(cat "/proc/$p/comm" 2>/dev/null)" in agent_node|world_node|certifier_node) orphans+="$p " ;; esac
done

equal=null
if [[ "$MODE" == lockstep ]]; then
  sim="$OUT/simulate"; rm -rf "$sim"
  sim_args=(); [[ -n "$T_FINAL" ]] && sim_args=(--t-final "$T_FINAL")
  "$BIN/world_node" simulate --scenario "$SCENARIO" --out "$sim" --quiet "${sim_args[@]}" >"$LOG.simulate.log" 2>&1 || true
  equal=false; cmp -s "$OUT/trajectory.csv" "$sim/trajectory.csv" && equal=true
fi

python3 - "$OUT" "$code" "$equal" "$orphans" "$SEED" "$MODE" "$INTERRUPTED" <<'PY'
import json, sys
out, code, equal, orphans, seed, mode, interrupted = sys.argv[1:]
faults = []
for line in open(out + "/chaos.faults"):
    t, step, kind, target = line.split()
    faults.append({"t": float(t), "step": int(step), "kind": kind, "target": target})
samples, by_process = [], {}
for line in open(out + "/chaos.samples"):
    t, name, pid, rss, fds = line.split()
    s = {"t": float(t), "name": name, "pid": int(pid), "rss_kb": int(rss), "fds": int(fds)}
    samples.append(s)
    by_process.setdefault((name, pid), []).append(s)
growth = []
for (name, pid), ss in by_process.items():
    if ss[-1]["t"] - ss[0]["t"] < 90:
        continue  # not long-lived enough to judge growth after its first minute
    base = [s for s in ss if s["t"] >= ss[0]["t"] + 60][0]
    last = ss[-1]
    growth.append({"name": name, "pid": int(pid),
                   "rss": last["rss_kb"] / base["rss_kb"] - 1, "fds": last["fds"] / base["fds"] - 1})
eq = None if equal == "null" else equal == "true"
report = {
    "seed": int(seed), "mode": mode, "faults": faults, "exit_code": int(code),
    "equal_to_simulate": eq, "orphans": [int(p) for p in orphans.split()],
    "samples": samples, "growth": growth, "interrupted": interrupted == "1",
}
report["passed"] = (not report["interrupted"] and report["exit_code"] == 0 and eq is not False and not report["orphans"]
                    and all(g["rss"] < 0.1 and g["fds"] < 0.1 for g in growth))
with open(out + "/chaos.json.tmp", "w") as f:
    json.dump(report, f, indent=1)
import os
os.replace(out + "/chaos.json.tmp", out + "/chaos.json")
print(f"chaos.sh: {len(faults)} faults, exit {code}, equal to simulate {eq}, "
      f"orphans {report['orphans']}, passed {report['passed']}", file=sys.stderr)
sys.exit(0 if report["passed"] else 1)
PY
