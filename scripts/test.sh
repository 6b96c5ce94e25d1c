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
# `nav-node/histogram` so that the bench's plot is tested too (flight builds leave it out)
cargo test --workspace --release --features nav-node/histogram "$@"
# the pipeline, the recording reader and the node again with overflow checks and debug
# assertions in the workspace's code (profile `checked`): what would wrap silently panics here
cargo test --profile checked -p nav-pipeline -p nav-recording -p nav-node "$@"
"$NAV_PYTHON" models/check_flight.py
