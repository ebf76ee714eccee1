#!/usr/bin/env bash
# Creates (or refreshes) the Python venv of the certifier's independent baseline
# (`certifier_node bench`, certifier/bench/cvxpy_baseline.py: cvxpy + SCS), apart from
# the rclpy venv so that cvxpy's NumPy never meets the Jazzy wheels'. Not needed by the tests.
#
# Usage: launch_scripts/setup_bench_venv.sh [VENV_DIR]      (default: .venv-bench at the root)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${1:-$ROOT/.venv-bench}"
PYTHON="${PYTHON:-python3}"
PKGS=(cvxpy==1.9.4 scs==3.3.2)

[[ -x "$VENV/bin/python" ]] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/pip" install --quiet --disable-pip-version-check "${PKGS[@]}"
"$VENV/bin/python" -c 'import cvxpy, scs; print("setup_bench_venv: ok: cvxpy", cvxpy.__version__, "scs", scs.__version__)'
