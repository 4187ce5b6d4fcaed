#!/usr/bin/env bash
# What the tests need beyond the Rust toolchain, gcc and Python, installed when missing
# (Debian packages; run as root, or with sudo available):
#   - fonts-dejavu-core: a TrueType font for the plots (plotters, ab_glyph), unless UWBNAV_FONT
#     names one;
#   - stress-ng: the load test (tests/tests/load.rs) keeps every core busy with it.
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
[ ${#need[@]} -eq 0 ] && exit 0
echo "== installing ${need[*]} (Debian packages the tests need)"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
if ! command -v apt-get >/dev/null; then
  echo "tests/setup.sh: no apt-get here; install ${need[*]} by hand" >&2
  exit 1
fi
($sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}") >/dev/null
