#!/usr/bin/env bash
# The project's test command (README, .ci/run): set-up, then every test of the workspace
# in release mode. The rclpy interoperability tests must run, not skip: FORMATION_REQUIRE_RCLPY.
# Ends with one line totalling every test binary's result.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/launch_scripts/setup.sh"
export FORMATION_REQUIRE_RCLPY=1
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
status=0
cargo test --release --workspace --no-fail-fast "$@" 2>&1 | tee "$log" || status=$?
# The vendored RustDDS's own unit tests (the tests of its patches among them), with the
# `security` feature the nodes use (ros2-client's), so that the DDS Security code and its
# patches (7, 10, 11) are tested too: the crate is outside the workspace
# (third_party/rustdds/PATCHES.md), so it builds here on its own, with its own lock file and
# target directory.
(cd third_party/rustdds && CARGO_TARGET_DIR="$ROOT/target/rustdds" cargo test --release --lib --features security) 2>&1 |
  tee -a "$log" || status=$?
awk '/^test result:/ {
       for (i = 2; i <= NF; i++) {
         if ($i == "passed;") passed += $(i - 1)
         if ($i == "failed;") failed += $(i - 1)
       }
     }
     END { printf "tests: %d passed, %d failed\n", passed, failed }' "$log"
exit "$status"
