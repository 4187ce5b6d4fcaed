#!/usr/bin/env bash
# The project's test command (README.md, "The two commands"): builds every binary in release
# mode, runs every test of the workspace against them, then decodes every recording (the
# committed ones, a fresh launch's, a synthetic one with every channel) with the real Python
# MCAP readers. Needs the Rust toolchain and Python 3 with venv/pip (PyPI the first time);
# tests/setup.sh installs the Debian packages the tests need (a font, stress-ng).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tests/setup.sh
cargo build --release --workspace --bins
t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT
# every test, then one closing line for the whole run (cargo prints one per test binary)
status=0
cargo test --release --workspace 2>&1 | tee "$t/cargo-test.log" || status=$?
count() { grep -E '^test result:' "$t/cargo-test.log" | grep -oE "[0-9]+ $1" | awk '{s += $1} END {print s + 0}'; }
echo "== cargo test: $(count passed) passed, $(count failed) failed, $(count ignored) ignored"
[ "$status" -eq 0 ] || exit "$status"
echo "== the Python mcap readers decode every recording (tests/check_recordings.sh)"
./target/release/uwbnav launch --time-scale 10 --domain "checkfresh$$" --record "$t/fresh.mcap" >"$t/launch.out" 2>&1 \
  || { cat "$t/launch.out"; exit 1; }
cargo run --release -q -p uwbnav-system-tests --example synthetic_recording -- "$t/synthetic.mcap"
tuc=../shared/datasets/tuc-indoor-uwb
./target/release/uwbnav import --format tuc --input "$tuc/Indoor_UWB_Input.txt" --truth "$tuc/Indoor_UWB_GT.txt" -o "$t/tuc.mcap" >/dev/null
bash tests/check_recordings.sh recordings/*.mcap "$t/fresh.mcap" "$t/synthetic.mcap" "$t/tuc.mcap"
