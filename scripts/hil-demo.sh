#!/usr/bin/env bash
# The main job: an end-to-end HIL run on the built-in defaults. Renders the `approach` scenario
# (seed 1), starts nav-node with deploy/config/nav-node.toml and the committed flight model,
# replays in lockstep over iceoryx2 shared memory, scores the poses and writes
# runs/demo/{poses.csv,metrics.json,report.html}. Extra arguments go to `sim-feeder hil`
# (e.g. --max-e-q-deg 10 --min-valid-fraction 0.9).
set -euo pipefail
cd "$(dirname "$0")/.."
# the build the tests share (scripts/build.sh): ./scripts/test.sh after this compiles only its
# overflow-checked run
./scripts/build.sh
exec target/release/sim-feeder hil --scenario approach --seed 1 --out runs/demo "$@"
