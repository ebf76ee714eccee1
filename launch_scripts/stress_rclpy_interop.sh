#!/usr/bin/env bash
# Stress check of the rclpy interoperability tests (not part of CI): runs the tests of
# tests/ros/rclpy_interop.rs (the `ros` suite filtered to them) RUNS times in a row, optionally beside LOAD busy loops
# that compete for the CPU, and prints the pass count. Stops at the first failure unless
# --keep-going, leaving that run's output in target/ros-tests/stress/run_K.log.
#
#   launch_scripts/stress_rclpy_interop.sh [--runs 20] [--load 2] [--keep-going]
#
# Needs root (the tests make their own network namespaces) and launch_scripts/setup.sh.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
RUNS=20 LOAD=2 KEEP_GOING=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --runs) RUNS="$2"; shift 2 ;;
    --load) LOAD="$2"; shift 2 ;;
    --keep-going) KEEP_GOING=1; shift ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) echo "stress_rclpy_interop.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
[[ "$RUNS" =~ ^[1-9][0-9]*$ ]] || { echo "--runs: expected a positive integer, got '$RUNS'" >&2; exit 2; }
[[ "$LOAD" =~ ^[0-9]+$ ]] || { echo "--load: expected a non-negative integer, got '$LOAD'" >&2; exit 2; }
cd "$ROOT"
export FORMATION_REQUIRE_RCLPY=1
cargo test --release --test ros rclpy_interop:: --no-run -q || exit 1
LOG_DIR="$ROOT/target/ros-tests/stress"
mkdir -p "$LOG_DIR"

hogs=()
stop_hogs() { ((${#hogs[@]})) && kill "${hogs[@]}" 2>/dev/null; wait 2>/dev/null; }
trap stop_hogs EXIT
for ((h = 0; h < LOAD; h++)); do
  (while :; do :; done) &
  hogs+=($!)
done

passed=0 failed=0
for ((k = 1; k <= RUNS; k++)); do
  log="$LOG_DIR/run_$k.log"
  start=$(date +%s)
  if cargo test --release --test ros rclpy_interop:: -q >"$log" 2>&1; then
    passed=$((passed + 1))
    echo "run $k: passed ($(($(date +%s) - start)) s)"
  else
    failed=$((failed + 1))
    echo "run $k: FAILED ($(($(date +%s) - start)) s), see $log"
    [[ $KEEP_GOING -eq 1 ]] || break
  fi
done
echo "rclpy interop stress (load $LOAD): $passed passed, $failed failed"
[[ $failed -eq 0 ]]
