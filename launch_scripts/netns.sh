#!/usr/bin/env bash
# Runs a command in a fresh network namespace that holds only loopback, with multicast
# routed on it, so DDS discovery works and nothing leaves (or enters) the namespace.
# Parallel runs in separate namespaces cannot hear each other. Needs root (or
# CAP_SYS_ADMIN) for `unshare -n`.
#
# Usage: launch_scripts/netns.sh COMMAND [ARGS...]
#        launch_scripts/netns.sh --join OUT_DIR COMMAND [ARGS...]
#
# Also sets ROS_DISTRO=jazzy and, unless already set, a ROS_DOMAIN_ID for this run.
# --join runs COMMAND inside the namespace (and with the ROS_DOMAIN_ID) of a running
# `launch.sh --isolated --out OUT_DIR`, e.g. to inspect it:
#   launch_scripts/netns.sh --join out/example2 .venv/bin/python launch_scripts/inspect.py list
set -euo pipefail
if [[ $# -eq 0 ]]; then
  echo "usage: $0 [--join OUT_DIR] COMMAND [ARGS...]" >&2
  exit 2
fi
export ROS_DISTRO=jazzy
if [[ "$1" == --join ]]; then
  [[ $# -ge 3 ]] || { echo "usage: $0 --join OUT_DIR COMMAND [ARGS...]" >&2; exit 2; }
  dir="$2"; shift 2
  [[ -f "$dir/netns.pid" ]] || { echo "netns.sh: --join: no running isolated launch in $dir (no netns.pid)" >&2; exit 2; }
  pid="$(cat "$dir/netns.pid")"
  [[ -e "/proc/$pid/ns/net" ]] || { echo "netns.sh: --join: the launch of $dir (pid $pid) is gone" >&2; exit 2; }
  export ROS_DOMAIN_ID="$(cat "$dir/netns.domain" 2>/dev/null || echo 0)"
  exec nsenter --net="/proc/$pid/ns/net" -- "$@"
fi
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
# util-linux 2.38's `unshare --kill-child` blocks SIGINT and SIGTERM in itself, so this shell
# stays the process the caller started (it does not exec unshare) and hands both signals on
# to the command, once. Job control (set -m) puts the command in a process group of its own,
# so a terminal's Ctrl-C reaches it through this shell only, and keeps SIGINT from being
# ignored in it (a non-interactive shell's background jobs ignore SIGINT otherwise).
# Whatever ends this shell, SIGKILL included, ends unshare (setpriv --pdeathsig), and
# unshare's end sends the command SIGTERM (--kill-child).
set -m
setpriv --pdeathsig KILL -- unshare --net --kill-child=SIGTERM -- bash -c '
  set -e
  ip link set lo up
  ip link set lo multicast on
  ip route add 224.0.0.0/4 dev lo
  exec "$@"
' netns "$@" &
child=$!
forward() { pkill "-$1" -P "$child" 2>/dev/null || true; }
trap 'forward TERM' TERM
trap 'forward INT' INT
while :; do
  status=0
  wait "$child" || status=$?
  kill -0 "$child" 2>/dev/null || break
done
exit "$status"
