#!/usr/bin/env bash
# The project's test command (README, .ci/run): set-up, then every test of the workspace
# in release mode. The rclpy interoperability tests must run, not skip: FORMATION_REQUIRE_RCLPY.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/launch_scripts/setup.sh"
export FORMATION_REQUIRE_RCLPY=1
cargo test --release --workspace "$@"
