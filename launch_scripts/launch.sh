#!/usr/bin/env bash
# Launches the distributed formation system: the certifier, the world and one agent_node
# process per agent; waits for the world to finish; restarts an agent, the world (from its
# checkpoint) or a certifier (before its verdict) that crashed or froze; shuts everything down
# (also on Ctrl-C, SIGTERM, or when a process is lost for good); leaves DIR/summary.json,
# DIR/trajectory.csv, DIR/logs/*.log and a one-screen DIR/report.txt (also printed).
# The supervision itself is formation_launch's (launch/), which this script execs into with
# DIR/plan.json once it has set up the namespaces, hosts and keystore.
#
# Usage:
#   launch_scripts/launch.sh --scenario FILE --out DIR [--mode lockstep|realtime] [--isolated]
#       [--allow-uncertified] [--t-final T] [--step-timeout S] [--realtime-factor F]
#       [--record-every K] [--clock-every K] [--graph-every K] [--prefetch-margin M]
#       [--markers-every K] [--markers-sensing]
#       [--timeout S] [--build] [--no-certifier] [--without-agent I]
#       [--no-respawn] [--max-restarts K] [--restart-window S] [--watchdog S]
#       [--force] [--hosts] [--impair TEXT]
#       [--secure [--keystore DIR]] [--record] [--quiet] [--rclpy-agents]
#       [--rt-priority P [--pin]] [--namespace NS] [--parameter-services] [--margin]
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
#   --namespace NS  run the team under the ROS namespace NS (e.g. /team2) instead of
#                /formation: every node gets `--ros-args -r __ns:=NS -r /tf:=tf
#                -r /tf_static:=tf_static -r /clock:=clock`, so two teams share a domain
#                without hearing each other (their nodes, topics, frames and clocks apart).
#   --margin     the robust margin of the current uncertain graph, live: the world publishes
#                every edge event on /formation/edge_events, the certifier (after a certified
#                verdict) re-certifies the graph at each one beside the team and publishes
#                /formation/margin, and writes DIR/margin.csv and DIR/critical_links.csv (the
#                columns of `world_node simulate --margin`).
#   --parameter-services  the world and the certifier serve their settings read-only as ROS 2
#                parameters (`ros2 param list`, `inspect.py params /formation/world`).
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
#   --max-restarts K    restarts per process within any --restart-window (default 3). A crash
#                       is an exit by a signal or with 1 while the world runs; an agent
#                       (re)joins from the latched state, neighbour set and certificate; the
#                       world resumes from DIR/checkpoint.0/.1 (world_node run --resume) as its
#                       next incarnation.
#   --restart-window S  the window of --max-restarts, seconds (default 600; 0: the whole run):
#                       a crash loop still gives up within seconds, while a long run under rare
#                       crashes (fewer than K in any S seconds) goes on.
#   --watchdog S        a node that makes no progress for S seconds is frozen (default 5; 0:
#                       off): the world or, before its verdict, the certifier whose heartbeat
#                       stops, or in real time an agent whose commands stopped. It is killed and
#                       restarted as a crashed one; with --no-respawn the run ends (exit 5)
#                       naming it. Shorter stalls (a paused host) the world rides out itself.
#
# Exit status: the world's, or 2 for a bad launch.sh argument, 5 when the certifier died
# without a verdict or a node froze for good, 124 when --timeout expired, 130/143 on
# SIGINT/SIGTERM: the system's one table, printed by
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
RESPAWN=1 MAX_RESTARTS=3 RESTART_WINDOW=600 WATCHDOG=5 HOSTS=0 IMPAIR="" SECURE=0 KEYSTORE="" RECORD=0 QUIET=0 RCLPY_AGENTS=0
RT_PRIORITY="" PIN=0 NAMESPACE=""
WORLD_EXTRA=() CERTIFIER_EXTRA=() MARGIN=0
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
    --margin) MARGIN=1; shift ;;
    --parameter-services) WORLD_EXTRA+=(--parameter-services); CERTIFIER_EXTRA+=(--parameter-services); shift ;;
    --namespace) [[ $# -ge 2 ]] || die "--namespace needs a ROS namespace such as /team2"; NAMESPACE="$2"; shift 2 ;;
    --keystore) [[ $# -ge 2 ]] || die "--keystore needs a directory"; KEYSTORE="$2"; shift 2 ;;
    --build) BUILD=1; shift ;;
    --no-build) shift ;;
    --no-certifier) CERTIFIER=0; shift ;;
    --without-agent) [[ $# -ge 2 ]] || die "--without-agent needs an agent id"; WITHOUT="$2"; shift 2 ;;
    --timeout) [[ $# -ge 2 ]] || die "--timeout needs seconds"; TIMEOUT="$2"; shift 2 ;;
    --no-respawn) RESPAWN=0; shift ;;
    --force) WORLD_EXTRA+=(--force); shift ;;
    --max-restarts) [[ $# -ge 2 ]] || die "--max-restarts needs a count"; MAX_RESTARTS="$2"; shift 2 ;;
    --restart-window) [[ $# -ge 2 ]] || die "--restart-window needs seconds"; RESTART_WINDOW="$2"; shift 2 ;;
    --watchdog) [[ $# -ge 2 ]] || die "--watchdog needs seconds"; WATCHDOG="$2"; shift 2 ;;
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
[[ "$RESTART_WINDOW" =~ ^[0-9]+(\.[0-9]+)?$ ]] \
  || die "--restart-window: expected seconds >= 0 (0: the whole run), got '$RESTART_WINDOW'"
[[ "$WATCHDOG" =~ ^[0-9]+(\.[0-9]+)?$ ]] || die "--watchdog: expected seconds >= 0 (0: off), got '$WATCHDOG'"
# As JSON numbers for the plan (no leading zeros).
MAX_RESTARTS=$((10#$MAX_RESTARTS)) TIMEOUT=$((10#$TIMEOUT))
RESTART_WINDOW="$(awk -v x="$RESTART_WINDOW" 'BEGIN { print x + 0 }')"
WATCHDOG="$(awk -v x="$WATCHDOG" 'BEGIN { print x + 0 }')"
[[ -z "$IMPAIR" ]] || impair_parse "$IMPAIR"
if [[ -n "$RT_PRIORITY" ]]; then
  [[ "$RT_PRIORITY" =~ ^[0-9]+$ && "$RT_PRIORITY" -ge 1 && "$RT_PRIORITY" -le 99 ]] \
    || die "--rt-priority: must be a SCHED_FIFO priority from 1 to 99, got '$RT_PRIORITY'"
  [[ "$MODE" == realtime ]] || die "--rt-priority: is for --mode realtime: a lockstep team runs flat out and under SCHED_FIFO would starve every other process of the machine"
  [[ $RCLPY_AGENTS -eq 0 ]] || die "--rt-priority: not for --rclpy-agents (the Python agents have no --rt-priority)"
fi
[[ $PIN -eq 0 || -n "$RT_PRIORITY" ]] || die "--pin needs --rt-priority"
if [[ -n "$NAMESPACE" ]]; then
  # rcl's rule for a namespace: absolute, tokens of letters, digits and underscores, none
  # starting with a digit.
  [[ "$NAMESPACE" =~ ^(/[A-Za-z_][A-Za-z0-9_]*)+$ && "$NAMESPACE" != *__* ]] \
    || die "--namespace: expected an absolute ROS namespace such as /team2 (letters, digits, _; no token starting with a digit), got '$NAMESPACE'"
  # The keystore's permissions grant the topics of /formation (keystore.sh).
  [[ $SECURE -eq 0 ]] || die "--namespace: not available with --secure (the keystore's permissions grant the topics of /formation)"
  [[ $RCLPY_AGENTS -eq 0 ]] || die "--namespace: not available with --rclpy-agents (rclpy_agent.py uses the /formation topics)"
fi
[[ -z "$KEYSTORE" || $SECURE -eq 1 ]] || die "--keystore needs --secure"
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
rm -f "$OUT"/{summary.json,trajectory.csv,metrics.csv,edges.csv,world_run.json,commands.txt,checkpoint.0,checkpoint.1,certificate.json,certificate_report.json,processes.json,report.txt,report.html,stalled.json,run.mcap,design.json,plan.json,heartbeat.json,certifier_heartbeat.json} \
  "$OUT"/*.svg "$OUT"/*.png "$OUT"/logs/*.log
BIN="${FORMATION_BIN_DIR:-$ROOT/target/release}"
if [[ -n "${FORMATION_NETNS:-}" ]]; then
  if [[ $HOSTS -eq 1 ]]; then
    hosts_lan_up || die "--hosts: cannot set up the bridge"
  elif [[ -n "$IMPAIR" ]]; then
    impair_apply lo 127.0.0.1 || die "--impair: iptables failed (is it installed? setup.sh)"
  fi
  # For `netns.sh --join OUT_DIR ...` (e.g. inspect.py against this run); removed on every
  # way out (a refused launch here, formation_launch at the end of the run), so --join never
  # finds a stale one (but after a SIGKILL of the supervisor).
  trap netns_files_rm EXIT
  echo $$ >"$OUT/netns.pid"
  echo "$ROS_DOMAIN_ID" >"$OUT/netns.domain"
fi

if [[ $BUILD -eq 1 ]]; then
  command -v cargo >/dev/null || die "--build: cargo is not on PATH (install Rust, or drop --build to use the binaries in $BIN)"
  echo "launch.sh: cargo build --release (no-op when up to date)" >&2
  (cd "$ROOT" && cargo build --release -q -p formation_nodes -p formation_netem -p formation_launch) \
    || { echo "launch.sh: error: build failed" >&2; exit 1; }
fi
NEEDED=(world_node agent_node certifier_node formation_launch)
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
# --namespace: every node's ROS arguments (formation_ros::ros_args), last on its command line.
ROS_ARGS=()
[[ -n "$NAMESPACE" ]] && ROS_ARGS=(--ros-args -r "__ns:=$NAMESPACE" -r /tf:=tf -r /tf_static:=tf_static -r /clock:=clock)

# The plan formation_launch runs: every process's command line (wrapped for --hosts), its
# log and heartbeat, and the supervision policy (launch/src/plan.rs reads and checks it).
json_str() { # text: as a JSON string
  local s="$1"
  s="${s//\\/\\\\}"; s="${s//\"/\\\"}"
  s="${s//$'\n'/\\n}"; s="${s//$'\t'/\\t}"; s="${s//$'\r'/\\r}"
  printf '"%s"' "$s"
}
json_array() { # texts...: as a JSON array of strings
  local sep="" a
  printf '['
  for a in "$@"; do printf '%s' "$sep"; json_str "$a"; sep=", "; done
  printf ']'
}
json_bool() { [[ "$1" -eq 1 ]] && printf true || printf false; }

NAMES=()
PLAN_PROCESSES=()
start() { # name, command...: one process of the plan
  local name="$1"; shift
  echo "$name: $(printf '%q ' "$@")" >>"$OUT/commands.txt"
  NAMES+=("$name")
  local argv=("$@") beat=""
  if [[ $HOSTS -eq 1 ]]; then
    host_command "${#NAMES[@]}" "${argv[@]}"
    argv=("${HOST_CMD[@]}")
  fi
  case "$name" in
    world) beat="$OUT/heartbeat.json" ;;
    certifier) beat="$OUT/certifier_heartbeat.json" ;;
  esac
  PLAN_PROCESSES+=("{\"name\": $(json_str "$name"), \"argv\": $(json_array "${argv[@]}"), \"log\": $(json_str "$OUT/logs/$name.log")${beat:+, \"heartbeat\": $(json_str "$beat")}}")
}

WHERE=""
[[ -n "${FORMATION_NETNS:-}" ]] && WHERE=", isolated network namespace"
[[ $HOSTS -eq 1 ]] && WHERE+=", one host per process on bridge $HOSTS_BRIDGE"
[[ -n "$IMPAIR" ]] && WHERE+=", links impaired: $IMPAIR"
[[ -n "$NAMESPACE" ]] && WHERE+=", namespace $NAMESPACE"
echo "launch.sh: $N agents, mode $MODE, ROS_DOMAIN_ID=$ROS_DOMAIN_ID$WHERE, logs in $OUT/logs" >&2
# The recorder first: its readers exist before the first samples (the world's gate makes
# the recording complete in lockstep anyway).
if [[ $RECORD -eq 1 ]]; then
  enclave recorder
  start recorder "$BIN/recorder_node" --scenario "$SCENARIO" --out "$OUT/run.mcap" "${ENCLAVE[@]}" "${ROS_ARGS[@]}"
  WORLD_EXTRA+=(--record)
fi
if [[ $MARGIN -eq 1 ]]; then
  WORLD_EXTRA+=(--edge-events)
  CERTIFIER_EXTRA+=(--margin --margin-out "$OUT")
fi
if [[ $CERTIFIER -eq 1 ]]; then
  enclave certifier
  start certifier "$BIN/certifier_node" run --scenario "$SCENARIO" --json-out "$OUT/certificate_report.json" \
    --heartbeat "$OUT/certifier_heartbeat.json" "${CERTIFIER_EXTRA[@]}" "${ENCLAVE[@]}" "${ROS_ARGS[@]}"
fi
GRACE=()
[[ $RESPAWN -eq 1 ]] && GRACE=(--stall-grace "$MAX_RESTARTS")
enclave world
start world "$BIN/world_node" run --scenario "$SCENARIO" --out "$OUT" "${COMMON[@]}" "${ALLOW_FLAG[@]}" \
  "${GRACE[@]}" --heartbeat "$OUT/heartbeat.json" "${WORLD_EXTRA[@]}" "${WORLD_SCHED[@]}" "${ENCLAVE[@]}" \
  "${ROS_ARGS[@]}"
for ((i = 1; i <= N; i++)); do
  [[ $i -eq $WITHOUT ]] && continue
  enclave "agent_$i"
  start "agent_$i" "${AGENT[@]}" --id "$i" "${COMMON[@]}" "${ALLOW_FLAG[@]}" "${AGENT_SCHED[@]}" "${ENCLAVE[@]}" \
    "${ROS_ARGS[@]}"
done

REMOVE_AT_END=("$OUT/heartbeat.json" "$OUT/certifier_heartbeat.json")
[[ -n "${FORMATION_NETNS:-}" ]] && REMOVE_AT_END+=("$OUT/netns.pid" "$OUT/netns.domain")
PROCESSES_JSON="$(IFS=,; echo "${PLAN_PROCESSES[*]}")"
cat >"$OUT/plan.json" <<PLAN || die "--out: cannot write $OUT/plan.json"
{
  "out": $(json_str "$OUT"),
  "world_node": $(json_str "$BIN/world_node"),
  "processes": [$PROCESSES_JSON],
  "policy": {
    "respawn": $(json_bool $RESPAWN),
    "max_restarts": $MAX_RESTARTS,
    "restart_window_seconds": $RESTART_WINDOW,
    "timeout_seconds": $TIMEOUT,
    "watchdog_seconds": $WATCHDOG,
    "record": $(json_bool $RECORD)
  },
  "run": {
    "agents": $N,
    "mode": $(json_str "$MODE"),
    "isolated": $([[ -n "${FORMATION_NETNS:-}" ]] && echo true || echo false),
    "hosts": $(json_bool $HOSTS),
    "impair": $(json_str "$IMPAIR"),
    "secure": $(json_bool $SECURE)
  },
  "remove_at_end": $(json_array "${REMOVE_AT_END[@]}"),
  "quiet": $(json_bool $QUIET)
}
PLAN
# formation_launch takes this pid over (exec): signals, SIGKILL and the nodes' parent stay
# what the user started. It supervises (restarts, stalls, watchdogs, --timeout, signals) and
# leaves processes.json, report.txt and the figures (launch/src/main.rs).
exec "$BIN/formation_launch" "$OUT/plan.json"
