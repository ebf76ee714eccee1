#!/usr/bin/env bash
# Launches the distributed formation system: the certifier, the world and one agent_node
# process per agent; waits for the world to finish; restarts an agent, the world (from its
# checkpoint) or a certifier (before its verdict) that crashed; shuts everything down (also on Ctrl-C, SIGTERM, or when a
# process is lost for good); leaves DIR/summary.json, DIR/trajectory.csv,
# DIR/logs/*.log and a one-screen DIR/report.txt (also printed).
#
# Usage:
#   launch_scripts/launch.sh --scenario FILE --out DIR [--mode lockstep|realtime] [--isolated]
#       [--allow-uncertified] [--t-final T] [--step-timeout S] [--realtime-factor F]
#       [--record-every K] [--clock-every K] [--graph-every K] [--prefetch-margin M]
#       [--markers-every K] [--markers-sensing]
#       [--timeout S] [--build] [--no-certifier] [--without-agent I]
#       [--no-respawn] [--max-restarts K] [--force] [--hosts] [--impair TEXT]
#       [--secure [--keystore DIR]] [--record] [--quiet] [--rclpy-agents]
#       [--rt-priority P [--pin]]
#
#   --isolated   run everything in a network namespace of its own with loopback multicast
#                (needs root): nothing leaves the machine, parallel runs cannot hear each other.
#   --hosts      (implies --isolated) every process in a network namespace of its own with its
#                own address on a bridge: separate machines on one LAN (launch_scripts/hosts.sh).
#   --impair T   (implies --isolated) impair every link, netem's words: "loss 5% delay 2ms 1ms
#                duplicate 1% reorder 5%" (iptables, and link_impair on an NFQUEUE for the
#                delay: launch_scripts/hosts.sh).
#   --secure     DDS Security: every node runs with its own enclave of an SROS2-layout keystore
#                (authenticated, access-controlled per topic, encrypted); the keystore is
#                created by launch_scripts/keystore.sh when absent, reused when present.
#   --keystore DIR   the keystore of --secure (default OUT/keystore).
#   --record     record every topic of the run into DIR/run.mcap (recorder_node: ros2msg
#                schemas, CDR messages, as `ros2 bag record -s mcap`); in lockstep the world
#                waits for the recorder before each step, so the recording misses nothing.
#   --rclpy-agents  run launch_scripts/rclpy_agent.py (a plain rclpy node, the venv's Python)
#                for every agent instead of agent_node: the Python peer of the benchmark.
#   --rt-priority P  real time on a loaded machine: the world and the agents run every
#                thread under SCHED_FIFO at priority P (1-99, needs root), before every
#                normal process (a build, a logger); --mode realtime only (a lockstep team
#                runs flat out and would starve the machine). The certifier and the
#                recorder keep the normal policy.
#   --pin        with --rt-priority: the world on the last CPU, the agents on the others
#                (every node's `--cpus`).
#   --timeout S  wall-clock limit of the whole run (default 3600); then everything is stopped.
#   --quiet      no progress on stderr (default: the world's latest progress line, steps, rate
#                and ETA, redrawn in place on a terminal, else printed every 5 s).
#   --build      run `cargo build --release` first (no-op when up to date). Without it the
#                binaries in target/release are used as they are (setup.sh builds them):
#                no cargo needed; a missing one is an error that says how to build it.
#   --no-build   accepted and ignored (the default since --build exists; kept for old scripts).
#   --no-certifier      start no certifier (the certificate comes from elsewhere, e.g. an
#                       rclpy publisher in the interoperability test).
#   --without-agent I   do not start agent I (to exercise the lost-agent report).
#   --no-respawn        do not restart crashed processes (fail fast: the world names the
#                       lost agent at its step timeout). With respawn, an agent the lockstep
#                       world waited for past --step-timeout (frozen, stuck) is killed and
#                       restarted (world_node run --stall-grace).
#   --force             let the world write a trajectory.csv above 10 GB.
#   --markers-every K   the world's live view /formation/markers every K steps (default 10, 0: off);
#   --markers-sensing   with the sensing circles r_s (README, "Watching a run live").
#   --max-restarts K    restarts per process (default 3). A crash is an exit by a signal or
#                       with 1 while the world runs; an agent (re)joins from the latched state,
#                       neighbour set and certificate; the world resumes from DIR/checkpoint.0/.1
#                       (world_node run --resume) as its next incarnation.
#
# Exit status: the world's, or 2 for a bad launch.sh argument, 5 when the certifier died
# without a verdict, 124 when --timeout expired: the system's one table, printed by
# `world_node exit-codes` (formation_core::exit) and shown in the README.
set -uo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SELF="$ROOT/launch_scripts/launch.sh"
ORIG_ARGS=("$@")

usage() { awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$SELF"; }
# Before the binaries exist: 2 is formation_core::Exit::BadInput, 1 Exit::Failure.
die() { echo "launch.sh: error: $*" >&2; exit 2; }
# OUT/netns.pid and netns.domain (--isolated) exist only while the launch runs.
netns_files_rm() { [[ -z "${OUT:-}" ]] || rm -f "$OUT/netns.pid" "$OUT/netns.domain"; }

SCENARIO="" OUT="" MODE="lockstep" ISOLATED=0 ALLOW=0 BUILD=0 TIMEOUT=3600 CERTIFIER=1 WITHOUT=0
RESPAWN=1 MAX_RESTARTS=3 HOSTS=0 IMPAIR="" SECURE=0 KEYSTORE="" RECORD=0 QUIET=0 RCLPY_AGENTS=0
RT_PRIORITY="" PIN=0
WORLD_EXTRA=()
source "$ROOT/launch_scripts/hosts.sh"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenario) [[ $# -ge 2 ]] || die "--scenario needs a file"; SCENARIO="$2"; shift 2 ;;
    --out) [[ $# -ge 2 ]] || die "--out needs a directory"; OUT="$2"; shift 2 ;;
    --mode) [[ $# -ge 2 ]] || die "--mode needs lockstep or realtime"; MODE="$2"; shift 2 ;;
    --isolated) ISOLATED=1; shift ;;
    --hosts) HOSTS=1; ISOLATED=1; shift ;;
    --impair) [[ $# -ge 2 ]] || die "--impair needs a text like 'loss 5%'"; IMPAIR="$2"; ISOLATED=1; shift 2 ;;
    --allow-uncertified) ALLOW=1; shift ;;
    --secure) SECURE=1; shift ;;
    --record) RECORD=1; shift ;;
    --quiet) QUIET=1; shift ;;
    --rclpy-agents) RCLPY_AGENTS=1; shift ;;
    --rt-priority) [[ $# -ge 2 ]] || die "--rt-priority needs a priority (1-99)"; RT_PRIORITY="$2"; shift 2 ;;
    --pin) PIN=1; shift ;;
    --keystore) [[ $# -ge 2 ]] || die "--keystore needs a directory"; KEYSTORE="$2"; shift 2 ;;
    --build) BUILD=1; shift ;;
    --no-build) shift ;;
    --no-certifier) CERTIFIER=0; shift ;;
    --without-agent) [[ $# -ge 2 ]] || die "--without-agent needs an agent id"; WITHOUT="$2"; shift 2 ;;
    --timeout) [[ $# -ge 2 ]] || die "--timeout needs seconds"; TIMEOUT="$2"; shift 2 ;;
    --no-respawn) RESPAWN=0; shift ;;
    --force) WORLD_EXTRA+=(--force); shift ;;
    --max-restarts) [[ $# -ge 2 ]] || die "--max-restarts needs a count"; MAX_RESTARTS="$2"; shift 2 ;;
    --markers-sensing) WORLD_EXTRA+=(--markers-sensing); shift ;;
    --markers-every)
      [[ $# -ge 2 && "$2" =~ ^[0-9]+$ ]] || die "--markers-every: expected an integer >= 0 (0: no markers), got '${2:-}'"
      WORLD_EXTRA+=("$1" "$2"); shift 2 ;;
    --t-final|--step-timeout|--realtime-factor|--record-every|--startup-timeout|--theta|--dt|--clock-every|--graph-every|--prefetch-margin)
      [[ $# -ge 2 ]] || die "$1 needs a value"; WORLD_EXTRA+=("$1" "$2"); shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ -n "$SCENARIO" ]] || die "--scenario FILE is required"
[[ -f "$SCENARIO" ]] || die "--scenario: no such file: $SCENARIO"
[[ -n "$OUT" ]] || die "--out DIR is required"
[[ "$MODE" == lockstep || "$MODE" == realtime ]] || die "--mode: expected lockstep or realtime, got '$MODE'"
[[ "$TIMEOUT" =~ ^[0-9]+$ && "$TIMEOUT" -gt 0 ]] || die "--timeout: expected a positive integer, got '$TIMEOUT'"
[[ "$WITHOUT" =~ ^[0-9]+$ ]] || die "--without-agent: expected an agent id, got '$WITHOUT'"
[[ "$MAX_RESTARTS" =~ ^[0-9]+$ ]] || die "--max-restarts: expected a count >= 0, got '$MAX_RESTARTS'"
[[ -z "$IMPAIR" ]] || impair_parse "$IMPAIR"
if [[ -n "$RT_PRIORITY" ]]; then
  [[ "$RT_PRIORITY" =~ ^[0-9]+$ && "$RT_PRIORITY" -ge 1 && "$RT_PRIORITY" -le 99 ]] \
    || die "--rt-priority: must be a SCHED_FIFO priority from 1 to 99, got '$RT_PRIORITY'"
  [[ "$MODE" == realtime ]] || die "--rt-priority: is for --mode realtime: a lockstep team runs flat out and under SCHED_FIFO would starve every other process of the machine"
  [[ $RCLPY_AGENTS -eq 0 ]] || die "--rt-priority: not for --rclpy-agents (the Python agents have no --rt-priority)"
fi
[[ $PIN -eq 0 || -n "$RT_PRIORITY" ]] || die "--pin needs --rt-priority"
[[ -z "$KEYSTORE" || $SECURE -eq 1 ]] || die "--keystore needs --secure"
# The keystore has no enclave for the recorder yet (launch_scripts/keystore.sh).
[[ $RECORD -eq 0 || $SECURE -eq 0 ]] || die "--record: not available with --secure yet (no recorder enclave)"
# The Jazzy wheels' Fast DDS has no DDS Security plugins (README, Security).
[[ $RCLPY_AGENTS -eq 0 || $SECURE -eq 0 ]] || die "--rclpy-agents: not available with --secure (rclpy's Fast DDS has no security plugins)"
PYTHON="${FORMATION_VENV:-$ROOT/.venv}/bin/python"
[[ $RCLPY_AGENTS -eq 0 || -x "$PYTHON" ]] || die "--rclpy-agents: no venv Python at $PYTHON (launch_scripts/setup_venv.sh)"

if [[ $ISOLATED -eq 1 && -z "${FORMATION_NETNS:-}" ]]; then
  [[ $(id -u) -eq 0 ]] || die "--isolated needs root (unshare -n)"
  FORMATION_NETNS=1 exec "$ROOT/launch_scripts/netns.sh" env FORMATION_NETNS=1 "$SELF" "${ORIG_ARGS[@]}"
fi

export ROS_DISTRO=jazzy
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
SCENARIO="$(cd "$(dirname "$SCENARIO")" && pwd)/$(basename "$SCENARIO")"
mkdir -p "$OUT/logs" || die "--out: cannot create $OUT"
OUT="$(cd "$OUT" && pwd)"
# No stale results from an earlier run in the same folder.
rm -f "$OUT"/{summary.json,trajectory.csv,metrics.csv,edges.csv,world_run.json,commands.txt,checkpoint.0,checkpoint.1,certificate.json,certificate_report.json,processes.json,report.txt,report.html,stalled.json,run.mcap,design.json} \
  "$OUT"/*.svg "$OUT"/*.png "$OUT"/logs/*.log
BIN="${FORMATION_BIN_DIR:-$ROOT/target/release}"
if [[ -n "${FORMATION_NETNS:-}" ]]; then
  if [[ $HOSTS -eq 1 ]]; then
    hosts_lan_up || die "--hosts: cannot set up the bridge"
  elif [[ -n "$IMPAIR" ]]; then
    impair_apply lo 127.0.0.1 || die "--impair: iptables failed (is it installed? setup.sh)"
  fi
  # For `netns.sh --join OUT_DIR ...` (e.g. inspect.py against this run); removed on every
  # way out (a refused launch included), so --join never finds a stale one.
  trap netns_files_rm EXIT
  echo $$ >"$OUT/netns.pid"
  echo "$ROS_DOMAIN_ID" >"$OUT/netns.domain"
fi

if [[ $BUILD -eq 1 ]]; then
  command -v cargo >/dev/null || die "--build: cargo is not on PATH (install Rust, or drop --build to use the binaries in $BIN)"
  echo "launch.sh: cargo build --release (no-op when up to date)" >&2
  (cd "$ROOT" && cargo build --release -q -p formation_nodes -p formation_netem) \
    || { echo "launch.sh: error: build failed" >&2; exit 1; }
fi
NEEDED=(world_node agent_node certifier_node)
[[ -n "$IMPAIR_DELAY_US" ]] && NEEDED+=(link_impair)
[[ $RECORD -eq 1 ]] && NEEDED+=(recorder_node)
for b in "${NEEDED[@]}"; do
  [[ -x "$BIN/$b" ]] || die "missing binary $BIN/$b: run \`cargo build --release\` (or launch_scripts/setup.sh) first, or pass --build"
done
if [[ -n "$IMPAIR" && $HOSTS -eq 0 ]]; then
  impair_delay_start lo "$BIN/link_impair" || die "--impair: link_impair did not start (see above)"
fi
# EXIT_OK=0, EXIT_REFUTED=4, ...: the codes of formation_core::exit, from the binary itself.
eval "$("$BIN/world_node" exit-codes --shell)"

# The scenario is validated here, before anything starts; the message names the field.
INFO="$("$BIN/world_node" info --scenario "$SCENARIO" 2>&1)" || { echo "launch.sh: $INFO" >&2; exit "$EXIT_BAD_INPUT"; }
N="$(awk '$1 == "n_agents" { print $2 }' <<<"$INFO")"
[[ "$N" =~ ^[0-9]+$ && "$N" -ge 1 ]] || die "--scenario: no agents in $SCENARIO"

# --secure: one enclave per node (keystore.sh, idempotent); each node checks its own files
# before it starts and refuses a bad one (exit 2, naming the file).
if [[ $SECURE -eq 1 ]]; then
  KEYSTORE="${KEYSTORE:-$OUT/keystore}"
  WORLD_NODE="$BIN/world_node" "$ROOT/launch_scripts/keystore.sh" "$KEYSTORE" "$SCENARIO" >&2 \
    || die "--secure: could not create or check the keystore $KEYSTORE (see above)"
  KEYSTORE="$(cd "$KEYSTORE" && pwd)"
fi
ENCLAVE=()
enclave() { # name: ENCLAVE=(--enclave DIR) of that node under --secure, else empty
  ENCLAVE=()
  [[ $SECURE -eq 1 ]] && ENCLAVE=(--enclave "$KEYSTORE/enclaves/formation/$1")
  return 0
}

AGENT=("$BIN/agent_node" --scenario "$SCENARIO")
if [[ $RCLPY_AGENTS -eq 1 ]]; then
  # The controller's design data, from the binary (Remark 2 resolved), for the Python agents.
  "$BIN/world_node" info --scenario "$SCENARIO" --design >"$OUT/design.json" \
    || die "--rclpy-agents: world_node info --design failed"
  AGENT=("$PYTHON" "$ROOT/launch_scripts/rclpy_agent.py" --design "$OUT/design.json")
fi
COMMON=(--mode "$MODE")
# --rt-priority and --pin: each node's scheduling flags (formation_ros::sched).
WORLD_SCHED=() AGENT_SCHED=()
if [[ -n "$RT_PRIORITY" ]]; then
  WORLD_SCHED=(--rt-priority "$RT_PRIORITY") AGENT_SCHED=(--rt-priority "$RT_PRIORITY")
  CPUS=$(nproc)
  if [[ $PIN -eq 1 && $CPUS -ge 2 ]]; then
    WORLD_SCHED+=(--cpus "$((CPUS - 1))") AGENT_SCHED+=(--cpus "0-$((CPUS - 2))")
  fi
fi
ALLOW_FLAG=()
[[ $ALLOW -eq 1 ]] && ALLOW_FLAG=(--allow-uncertified)

declare -A PID_OF=()   # name -> pid
declare -A CODE_OF=()  # name -> exit code
declare -A CMD_OF=()   # name -> its command line, quoted (to restart it)
declare -A RESTARTS_OF=()  # name -> restarts so far
RESTARTS=()            # one JSON object per restart, for processes.json and the report
NAMES=()
STOPPING=0

declare -A HOST_OF=()  # name -> host number (--hosts)
spawn() { # name append: runs CMD_OF[name], its log truncated first unless append is 1
  local name="$1" append="$2" log="$OUT/logs/$1.log"
  [[ $append -eq 1 ]] || : >"$log"
  if [[ $HOSTS -eq 1 ]]; then
    eval "host_spawn ${HOST_OF[$name]} \"\$log\" ${CMD_OF[$name]}"
    PID_OF[$name]=$HOST_PID
  else
    # exec: the node replaces the background subshell, so $! is the node's pid and its
    # parent is this shell (the tests find nodes with pgrep -P).
    eval "exec ${CMD_OF[$name]}" >>"$log" 2>&1 &
    PID_OF[$name]=$!
  fi
}

start() { # name, command...
  local name="$1"; shift
  CMD_OF[$name]="$(printf '%q ' "$@")"
  echo "$name: ${CMD_OF[$name]}" >>"$OUT/commands.txt"
  NAMES+=("$name")
  HOST_OF[$name]=${#NAMES[@]}
  spawn "$name" 0
}

# A crash: ended by a signal, or with 1 (any other failure), while the run goes on. An
# agent's own ends (0 finished, 2 bad input, 4/6 refused, 5 lost the world) are not crashes.
crashed() { [[ "$1" == "$EXIT_FAILURE" || "$1" -ge 128 ]]; }

restart() { # name code: start the same command again, its log appended (the world resumes)
  local name="$1" code="$2" now
  now=$(( ($(date +%s%N) - START_NS) / 1000000 ))
  RESTARTS_OF[$name]=$(( ${RESTARTS_OF[$name]:-0} + 1 ))
  printf -v entry '{"name": "%s", "exit_code": %s, "at_seconds": %d.%03d}' \
    "$name" "$code" $((now / 1000)) $((now % 1000))
  RESTARTS+=("$entry")
  echo "launch.sh: $name crashed (exit $code); restart ${RESTARTS_OF[$name]} of $MAX_RESTARTS" >&2
  echo "=== launch.sh: restarted after exit $code ===" >>"$OUT/logs/$name.log"
  [[ "$name" == world && "${CMD_OF[$name]}" != *" --resume "* ]] && CMD_OF[$name]+=" --resume "
  spawn "$name" 1
  unset "CODE_OF[$name]"
}

# A lockstep world that timed out waiting for agents names them in OUT/stalled.json (it was
# given --stall-grace): they are frozen or stuck, so kill them; respawn restarts them.
declare -A KILLED_FOR=()  # "step:agent" -> 1
kill_stalled() {
  [[ $RESPAWN -eq 1 && $STOPPING -eq 0 && -e "$OUT/stalled.json" ]] || return 0
  local notice step ids id pid
  notice="$(cat "$OUT/stalled.json" 2>/dev/null)" || return 0
  step="$(grep -o '"step":[0-9]*' <<<"$notice" | cut -d: -f2)"
  ids="$(grep -o '"agents":\[[0-9,]*\]' <<<"$notice" | tr -dc '0-9,' | tr ',' ' ')"
  for id in $ids; do
    [[ -n "${KILLED_FOR[$step:$id]:-}" ]] && continue
    KILLED_FOR[$step:$id]=1
    pid="${PID_OF[agent_$id]:-}"
    [[ -n "$pid" && -z "${CODE_OF[agent_$id]:-}" ]] || continue
    echo "launch.sh: the world waits for agent_$id at step $step; SIGKILL to restart it" >&2
    kill -KILL "$pid" 2>/dev/null
  done
}

# Restarts every crashed agent, the world, and a certifier that crashed before the world had
# its certificate, within --max-restarts.
respawn() {
  [[ $RESPAWN -eq 1 && $STOPPING -eq 0 ]] || return 0
  local name c
  for name in "${NAMES[@]}"; do
    c="${CODE_OF[$name]:-}"
    [[ -n "$c" ]] && crashed "$c" || continue
    [[ "$name" == certifier && -e "$OUT/certificate.json" ]] && continue
    # A restarted recorder would start a new file; the lockstep world names its loss.
    [[ "$name" == recorder ]] && continue
    (( ${RESTARTS_OF[$name]:-0} < MAX_RESTARTS )) && restart "$name" "$c"
  done
}

alive() { kill -0 "$1" 2>/dev/null; }

# After its final status the world waits until it has met every agent (at most 30 s) and then
# (up to 3 s) until no agent subscribes any more; an agent that crashed and was restarted
# leaves its old subscriptions matched until their lease runs out, and an agent that is not
# there (--without-agent, or gone before the world met it) is never met, so once the world has
# written its files (world_run.json) and every agent started has exited (they leave on the
# final status), SIGTERM ends the wait (the world keeps the run's exit status).
end_linger() {
  [[ $LINGER_CUT -eq 0 && -e "$OUT/world_run.json" ]] || return 0
  # With --record the recorder may still be taking the world's last samples: cut the wait
  # only for the leases of restarted agents.
  [[ $RECORD -eq 0 || ${#RESTARTS[@]} -gt 0 ]] || return 0
  local name
  for name in "${NAMES[@]}"; do
    [[ "$name" == agent_* && -z "${CODE_OF[$name]:-}" ]] && return 0
  done
  LINGER_CUT=1
  kill -TERM "${PID_OF[world]}" 2>/dev/null
}

reap() { # collect exit codes of finished processes
  local name pid
  for name in "${NAMES[@]}"; do
    [[ -n "${CODE_OF[$name]:-}" ]] && continue
    pid=${PID_OF[$name]}
    if ! alive "$pid"; then
      wait "$pid" 2>/dev/null
      CODE_OF[$name]=$?
    fi
  done
}

stop_all() { # TERM everything still running, then KILL after a grace period
  local grace="${1:-5}" name pid t
  for name in "${NAMES[@]}"; do
    pid=${PID_OF[$name]}
    [[ -z "${CODE_OF[$name]:-}" ]] && alive "$pid" && kill -TERM "$pid" 2>/dev/null
  done
  for ((t = 0; t < grace * 10; t++)); do
    reap
    local left=0
    for name in "${NAMES[@]}"; do [[ -z "${CODE_OF[$name]:-}" ]] && left=1; done
    [[ $left -eq 0 ]] && return
    sleep 0.1
  done
  for name in "${NAMES[@]}"; do
    pid=${PID_OF[$name]}
    if [[ -z "${CODE_OF[$name]:-}" ]] && alive "$pid"; then
      echo "launch.sh: $name (pid $pid) ignored SIGTERM; SIGKILL" >&2
      kill -KILL "$pid" 2>/dev/null
    fi
  done
  reap
}

on_signal() { # the exit code of the signal (130, 143): launch.sh ends with it
  [[ $STOPPING -eq 1 ]] && return
  STOPPING=1
  SIGNAL_CODE=$1
  echo "launch.sh: interrupted; stopping all processes" >&2
  stop_all 5
  INTERRUPTED=1
}
INTERRUPTED=0
SIGNAL_CODE=""
trap 'on_signal $EXIT_SIGINT' INT
trap 'on_signal $EXIT_SIGTERM' TERM
trap 'stop_all 2; netns_files_rm' EXIT

START_NS=$(date +%s%N)
WHERE=""
[[ -n "${FORMATION_NETNS:-}" ]] && WHERE=", isolated network namespace"
[[ $HOSTS -eq 1 ]] && WHERE+=", one host per process on bridge $HOSTS_BRIDGE"
[[ -n "$IMPAIR" ]] && WHERE+=", links impaired: $IMPAIR"
echo "launch.sh: $N agents, mode $MODE, ROS_DOMAIN_ID=$ROS_DOMAIN_ID$WHERE, logs in $OUT/logs" >&2
# The recorder first: its readers exist before the first samples (the world's gate makes
# the recording complete in lockstep anyway).
if [[ $RECORD -eq 1 ]]; then
  start recorder "$BIN/recorder_node" --scenario "$SCENARIO" --out "$OUT/run.mcap"
  WORLD_EXTRA+=(--record)
fi
if [[ $CERTIFIER -eq 1 ]]; then
  enclave certifier
  start certifier "$BIN/certifier_node" run --scenario "$SCENARIO" --json-out "$OUT/certificate_report.json" \
    "${ENCLAVE[@]}"
fi
GRACE=()
[[ $RESPAWN -eq 1 ]] && GRACE=(--stall-grace "$MAX_RESTARTS")
enclave world
start world "$BIN/world_node" run --scenario "$SCENARIO" --out "$OUT" "${COMMON[@]}" "${ALLOW_FLAG[@]}" \
  "${GRACE[@]}" "${WORLD_EXTRA[@]}" "${WORLD_SCHED[@]}" "${ENCLAVE[@]}"
for ((i = 1; i <= N; i++)); do
  [[ $i -eq $WITHOUT ]] && continue
  enclave "agent_$i"
  start "agent_$i" "${AGENT[@]}" --id "$i" "${COMMON[@]}" "${ALLOW_FLAG[@]}" "${AGENT_SCHED[@]}" "${ENCLAVE[@]}"
done
PROCS=${#NAMES[@]}

# Progress: the world logs a line "world: k/K steps (p%), rate, ETA" every 5 s; show the
# latest one (looked up every second), in place on a terminal, else when it changes.
SHOWN_PROGRESS=""
show_progress() {
  [[ $QUIET -eq 0 ]] || return 0
  local line
  line="$(grep -ao 'world: [0-9]*/[0-9]* steps.*' "$OUT/logs/world.log" 2>/dev/null | tail -n 1)"
  [[ -n "$line" && "$line" != "$SHOWN_PROGRESS" ]] || return 0
  SHOWN_PROGRESS="$line"
  if [[ -t 2 ]]; then printf '\r\033[Klaunch.sh: %s' "$line" >&2; else echo "launch.sh: $line" >&2; fi
}
end_progress() { [[ -n "$SHOWN_PROGRESS" && -t 2 ]] && printf '\n' >&2; return 0; }

# Wait for the world (it ends the run and names a lost agent and step itself).
DEADLINE=$(( $(date +%s) + TIMEOUT ))
TIMED_OUT=0
CERT_DIED=0
POLLS=0
LINGER_CUT=0
while [[ $INTERRUPTED -eq 0 ]]; do
  reap
  respawn
  [[ -n "${CODE_OF[world]:-}" ]] && break
  end_linger
  kill_stalled
  # A certifier that died without a verdict (crash, bad input) leaves the world waiting for
  # a certificate that never comes: stop the run. Once the world has the certificate
  # (certificate.json, written after the world relays it, latched, to later joiners) the
  # certifier's end changes nothing. (A lost agent is the world's to report: it names the
  # agent and the step.)
  c="${CODE_OF[certifier]:-}"
  if [[ -n "$c" && "$c" != "$EXIT_OK" && "$c" != "$EXIT_REFUTED" && "$c" != "$EXIT_INCONCLUSIVE" \
        && ! -e "$OUT/certificate.json" ]]; then
    echo "launch.sh: the certifier died (exit $c) before the run finished; stopping all processes (see $OUT/logs/certifier.log)" >&2
    CERT_DIED=1
    stop_all 5
    break
  fi
  (( ++POLLS % 5 == 0 )) && show_progress
  if [[ $(date +%s) -ge $DEADLINE ]]; then
    echo "launch.sh: --timeout $TIMEOUT s expired; stopping all processes" >&2
    TIMED_OUT=1
    stop_all 5
    break
  fi
  sleep 0.2
done
end_progress
# The others leave on the world's final status; give them a moment, then stop them.
for ((t = 0; t < 100; t++)); do
  reap
  left=0
  for name in "${NAMES[@]}"; do [[ -z "${CODE_OF[$name]:-}" ]] && left=1; done
  [[ $left -eq 0 ]] && break
  sleep 0.1
done
stop_all 5
trap - EXIT
netns_files_rm
END_NS=$(date +%s%N)

WORLD_CODE=${CODE_OF[world]:-$EXIT_FAILURE}
[[ $TIMED_OUT -eq 1 ]] && WORLD_CODE=$EXIT_TIMEOUT
[[ $CERT_DIED -eq 1 ]] && WORLD_CODE=$EXIT_LOST
[[ -n "$SIGNAL_CODE" ]] && WORLD_CODE=$SIGNAL_CODE
# Per-process exit codes, as JSON for the report and the tests.
{
  echo "{"
  echo "  \"processes\": $PROCS,"
  echo "  \"agents\": $N,"
  echo "  \"mode\": \"$MODE\","
  echo "  \"isolated\": $([[ -n "${FORMATION_NETNS:-}" ]] && echo true || echo false),"
  echo "  \"hosts\": $([[ $HOSTS -eq 1 ]] && echo true || echo false),"
  echo "  \"impair\": \"$IMPAIR\","
  echo "  \"secure\": $([[ $SECURE -eq 1 ]] && echo true || echo false),"
  WALL_MS=$(( (END_NS - START_NS) / 1000000 ))
  printf '  "wall_seconds": %d.%03d,\n' $((WALL_MS / 1000)) $((WALL_MS % 1000))
  echo "  \"exit_code\": $WORLD_CODE,"
  echo "  \"restarts\": [$(IFS=,; echo "${RESTARTS[*]}")],"
  echo "  \"exit_codes\": {"
  sep=""
  for name in "${NAMES[@]}"; do printf '%s    "%s": %s' "$sep" "$name" "${CODE_OF[$name]:-null}"; sep=$',\n'; done
  echo
  echo "  }"
  echo "}"
} >"$OUT/processes.json"

"$BIN/world_node" report --run "$OUT" | tee "$OUT/report.txt"
# Figures of the run (world_node plot: the paper's snapshots, paths, distances, ... as SVG
# and PNG, and report.html) when it integrated.
if [[ -s "$OUT/trajectory.csv" && -s "$OUT/summary.json" ]] \
   && "$BIN/world_node" plot --run "$OUT" >"$OUT/logs/plot.log" 2>&1; then
  echo "  figures         $OUT/report.html (snapshots, paths, distances, lambda_2, |u_i|, W: SVG and PNG)" | tee -a "$OUT/report.txt"
fi
[[ -s "$OUT/run.mcap" ]] && echo "  recording       $OUT/run.mcap (MCAP: Foxglove, ros2 bag, launch_scripts/read_mcap.py)" | tee -a "$OUT/report.txt"
exit "$WORLD_CODE"
