#!/usr/bin/env bash
# Decode uwbnav recordings with Foxglove's Python readers (mcap, mcap-ros2-support from PyPI)
# and check their known values against the launch file they carry (tests/decode_recordings.py).
#
#   bash tests/check_recordings.sh FILE.mcap...
#
# The readers live in a venv at ${UWBNAV_VENV:-$HOME/.cache/uwbnav-venv}, created on first
# use. Exit 0 when every file decodes and every check holds, 1 otherwise, 2 on a usage or
# setup error.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
if [ "$#" -eq 0 ]; then
  echo "usage: $0 FILE.mcap..." >&2
  exit 2
fi
venv=${UWBNAV_VENV:-$HOME/.cache/uwbnav-venv}
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import mcap, mcap_ros2.decoder" 2>/dev/null; then
  echo "setting up the Python readers in $venv" >&2
  python3 -m venv "$venv" || { echo "cannot create a venv at $venv" >&2; exit 2; }
  "$venv/bin/pip" install -q mcap mcap-ros2-support >&2 \
    || { echo "pip install of mcap, mcap-ros2-support into $venv failed" >&2; exit 2; }
fi
exec "$venv/bin/python" "$here/decode_recordings.py" "$@"
