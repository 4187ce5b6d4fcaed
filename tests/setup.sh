#!/usr/bin/env bash
# What the tests need beyond the Rust toolchain, gcc and Python, installed when missing
# (Debian packages; run as root, or with sudo available):
#   - fonts-dejavu-core: a TrueType font for the plots (plotters, ab_glyph), unless UWBNAV_FONT
#     names one;
#   - stress-ng: the load test (tests/tests/load.rs) keeps every core busy with it;
#   - adduser, systemd (systemd-analyze), file: the Debian package's test (tests/package.sh)
#     installs the package, verifies its unit and looks at its binaries;
#   - on amd64, for the arm64 test (tests/arm64.sh): gcc-aarch64-linux-gnu,
#     binutils-aarch64-linux-gnu and libc6-dev-arm64-cross (the cross build), qemu-user and
#     qemu-user-binfmt (running arm64 binaries here), and rustup's aarch64-unknown-linux-gnu
#     target;
# and, from PyPI, a venv at ${UWBNAV_ROS2_VENV:-~/.cache/uwbnav-ros2-venv} with Cyclone DDS's
# Python binding (cyclonedds 11.0.1, the DDS of ROS 2's rmw_cyclonedds): the ROS 2 robot the
# bridge's tests drive (tests/ros2_peer.py) and the messages' golden files are made with it.
# Called by tests/run.sh (the README's test command) and so by .ci/run.
set -euo pipefail
ros2_venv=${UWBNAV_ROS2_VENV:-$HOME/.cache/uwbnav-ros2-venv}
if ! "$ros2_venv/bin/python" -c "import cyclonedds" 2>/dev/null; then
  echo "== a venv with cyclonedds 11.0.1 at $ros2_venv (the ROS 2 tests' peer)"
  rm -rf "$ros2_venv"
  python3 -m venv "$ros2_venv"
  "$ros2_venv/bin/pip" install -q cyclonedds==11.0.1
fi
need=()
if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] && [ -z "${UWBNAV_FONT:-}" ]; then
  need+=(fonts-dejavu-core)
fi
command -v stress-ng >/dev/null || need+=(stress-ng)
command -v adduser >/dev/null || need+=(adduser)
command -v systemd-analyze >/dev/null || need+=(systemd)
command -v file >/dev/null || need+=(file)
arm64=""
[ "$(dpkg --print-architecture 2>/dev/null)" = amd64 ] && arm64=yes
if [ -n "$arm64" ]; then
  command -v aarch64-linux-gnu-gcc >/dev/null || need+=(gcc-aarch64-linux-gnu)
  command -v aarch64-linux-gnu-strip >/dev/null || need+=(binutils-aarch64-linux-gnu)
  [ -f /usr/aarch64-linux-gnu/include/stdio.h ] || need+=(libc6-dev-arm64-cross)
  command -v qemu-aarch64 >/dev/null || need+=(qemu-user)
  [ -f /usr/lib/binfmt.d/qemu-aarch64.conf ] || need+=(qemu-user-binfmt)
  if command -v rustup >/dev/null && ! rustup target list --installed | grep -qx aarch64-unknown-linux-gnu; then
    echo "== rustup target add aarch64-unknown-linux-gnu (the arm64 test's cross build)"
    rustup target add aarch64-unknown-linux-gnu >/dev/null
  fi
fi
[ ${#need[@]} -eq 0 ] && exit 0
echo "== installing ${need[*]} (Debian packages the tests need)"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
if ! command -v apt-get >/dev/null; then
  echo "tests/setup.sh: no apt-get here; install ${need[*]} by hand" >&2
  exit 1
fi
($sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}") >/dev/null
