#!/usr/bin/env bash
# Stress count of every DDS test (tests/ros/; not part of CI): runs them all RUNS times in
# a row, as CI does (the `ros` suite, two tests at a time), and prints, per test,
# how many runs passed, then one line with the totals. Every run's output stays in
# target/ros-tests/stress_dds/run_K.log.
#
#   launch_scripts/stress_dds_tests.sh [--runs 20]
#
# Needs root (the tests make their own network namespaces) and launch_scripts/setup.sh.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
RUNS=20
while [[ $# -gt 0 ]]; do
  case "$1" in
    --runs) RUNS="${2:-}"; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) echo "stress_dds_tests.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
[[ "$RUNS" =~ ^[1-9][0-9]*$ ]] || { echo "--runs: expected a positive integer, got '$RUNS'" >&2; exit 2; }
cd "$ROOT"
export FORMATION_REQUIRE_RCLPY=1
cargo test --release -p formation_system --test ros --no-run -q || exit 1
LOG_DIR="$ROOT/target/ros-tests/stress_dds"
rm -rf "$LOG_DIR" && mkdir -p "$LOG_DIR"
for ((k = 1; k <= RUNS; k++)); do
  cargo test --release -p formation_system --test ros --no-fail-fast >"$LOG_DIR/run_$k.log" 2>&1
  echo "run $k of $RUNS: $(grep -c '^test .* ok$' "$LOG_DIR/run_$k.log") passed, $(grep -c '^test .* FAILED$' "$LOG_DIR/run_$k.log") failed" >&2
done
# Per test: runs passed of runs made.
cat "$LOG_DIR"/run_*.log | awk -v runs="$RUNS" '
  /^test .* \.\.\. ok$/ { ok[$2]++; seen[$2] = 1 }
  /^test .* \.\.\. FAILED$/ { bad[$2]++; seen[$2] = 1 }
  END {
    for (t in seen) { printf "%-75s %d of %d\n", t, ok[t] + 0, runs; p += ok[t]; f += bad[t] }
    printf "DDS tests stress: %d runs, %d test passes, %d failures\n", runs, p, f
  }' | sort
