#!/usr/bin/env bash
# Everything a fresh machine needs, idempotent: Debian packages, the Python venv with the
# ROS 2 Jazzy rclpy wheels and the built formation_msgs, and a release build of every node.
#
#   launch_scripts/setup.sh            (then see README for what to run)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

# libopenblas-dev, libgfortran-12-dev, pkg-config: LAPACK/BLAS for Clarabel's PSD cones
#   (linked from Debian, not downloaded at build time);
# cmake, g++: building the formation_msgs interface package for rclpy;
# iproute2, util-linux: the network namespaces that keep every DDS run on this machine;
# procps: pgrep/pkill, with which the fault tests find, freeze and kill node processes;
# fonts-dejavu-core: the text of the PNG figures (`world_node plot`, README "Outputs of a run").
# libssl-dev (with pkg-config): ros2-client's `security` feature (RustDDS's DDS Security
#   plugins link OpenSSL); openssl: launch_scripts/keystore.sh.
# patch: third_party/rustdds/regenerate.sh (the vendored RustDDS is a patch series).
PACKAGES=(libopenblas-dev libgfortran-12-dev pkg-config cmake g++ iproute2 util-linux procps iptables
  libssl-dev openssl fonts-dejavu-core patch)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  if [[ $(id -u) -ne 0 ]]; then
    echo "setup: missing Debian packages ${missing[*]}; run as root or install them" >&2
    exit 1
  fi
  echo "setup: installing ${missing[*]}" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi

"$ROOT/launch_scripts/setup_venv.sh" "$ROOT/.venv"

echo "setup: building the workspace (release)" >&2
cargo build --release --workspace --bins --quiet
echo "setup: ready" >&2
