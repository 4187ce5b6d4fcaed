#!/usr/bin/env bash
# The project's test command (README "Running the tests"): builds every binary in release
# mode, then runs every test of the workspace against them. Needs only the Rust toolchain.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
cargo test --release --workspace
