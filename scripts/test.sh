#!/usr/bin/env bash
# The test command (README): every test, on a fresh machine too.
# Installs what the tests need beyond cargo into target/test-venv (onnxruntime and numpy for the
# flight-model check, iceoryx2 for the Python consumer's end-to-end test; no torch).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/test-venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import iceoryx2, onnxruntime, numpy" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r models/requirements-check.txt iceoryx2==0.10.0
fi
export NAV_PYTHON="$PWD/$venv/bin/python"
export NAV_REQUIRE_PYTHON=1
# the build of scripts/build.sh (the main job's): what ./scripts/hil-demo.sh built is reused
./scripts/build.sh
# the pipeline, the recording reader and the node with overflow checks and debug assertions in
# the workspace's code: what would wrap silently in the flight build panics here. Set for the
# workspace's crates only, in the release profile, so the dependencies are the release build's
# (a profile of its own built every dependency a third time), but for the few whose features
# these three packages alone unify otherwise (iceoryx2, foxglove, toml, tungstenite: about a
# minute); the flight binary is not changed (target/release/nav-node is the plain build again
# after the next cargo command).
checked=()
for p in nav-msgs nav-ipc nav-stats nav-pipeline nav-recording nav-node; do
  checked+=(--config "profile.release.package.$p.overflow-checks=true"
            --config "profile.release.package.$p.debug-assertions=true")
done
cargo test --release -p nav-pipeline -p nav-recording -p nav-node --features nav-node/histogram "${checked[@]}" "$@"
# everything, as built (the last cargo command, so target/release/ holds the plain binaries)
cargo test --workspace --release --features nav-node/histogram "$@"
"$NAV_PYTHON" models/check_flight.py
