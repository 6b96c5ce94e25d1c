#!/usr/bin/env bash
# The one build both README commands share (scripts/hil-demo.sh, scripts/test.sh): the whole
# workspace in release with its tests and examples and the bench plot's feature, so that the
# second command finds everything the first built. Cargo builds a dependency once per feature
# set: `cargo build -p nav-node -p sim-feeder` alone unifies other features than the test run
# does, and the tests then rebuilt most dependencies (7 to 15 minutes on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
exec cargo build --release --workspace --lib --bins --tests --examples --features nav-node/histogram "$@"
