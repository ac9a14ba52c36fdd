#!/usr/bin/env bash
# Sets everything up and runs the whole test suite: formatting, clippy with warnings as
# errors, then every test of every crate (unit, integration and end-to-end).
set -euo pipefail
cd "$(dirname "$0")/.."
# With every optional feature (LSL markers), so its code is linted and tested too.
export TAMER_LAB_FEATURES=lsl
scripts/setup.sh debug
echo "== cargo fmt --check"
cargo fmt --all --check
echo "== cargo clippy"
cargo clippy --locked --workspace --all-targets --features tamer-lab/lsl -- -D warnings
echo "== cargo test"
cargo test --locked --workspace --features tamer-lab/lsl
