#!/usr/bin/env bash
# Runs a command in a fresh network namespace that holds only loopback, with multicast
# routed on it, so DDS discovery works and nothing leaves (or enters) the namespace.
# Parallel runs in separate namespaces cannot hear each other. Needs root (or
# CAP_SYS_ADMIN) for `unshare -n`.
#
# Usage: launch_scripts/netns.sh COMMAND [ARGS...]
#
# Also sets ROS_DISTRO=jazzy and, unless already set, a ROS_DOMAIN_ID for this run.
set -euo pipefail
if [[ $# -eq 0 ]]; then
  echo "usage: $0 COMMAND [ARGS...]" >&2
  exit 2
fi
export ROS_DISTRO=jazzy
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
exec unshare --net --kill-child=SIGTERM -- bash -c '
  set -e
  ip link set lo up
  ip link set lo multicast on
  ip route add 224.0.0.0/4 dev lo
  exec "$@"
' netns "$@"
