#!/usr/bin/env bash
# One recipe from a dataset config to a model folder, for your own target and camera:
# datasets (sim-feeder), one training schedule fixed per profile, export, evaluation on a held-out
# and an untouched set, nav-node.toml (navmodels/recipe.py; models/README.md "Your own target and
# camera"). Re-running skips finished stages.
#
#   models/train.sh --dataset-config models/targets/cubesat6u/dataset.toml --out models/cubesat6u [--profile quick|full]
#
# Creates models/.venv (torch, ~3 GB) on first use as train_all.sh does, and builds sim-feeder
# (cargo build --release -p sim-feeder) unless SIM_FEEDER names a binary to use.
set -euo pipefail
MODELS="$(cd "$(dirname "$0")" && pwd)"
PY="$MODELS/.venv/bin/python"
if [ ! -x "$PY" ]; then python3 -m venv "$MODELS/.venv" && "$MODELS/.venv/bin/pip" install -r "$MODELS/requirements.txt"; fi
if [ -n "${SIM_FEEDER:-}" ]; then
  FEEDER="$SIM_FEEDER"
else
  (cd "$MODELS/.." && cargo build --release -p sim-feeder)
  FEEDER="$MODELS/../target/release/sim-feeder"
fi
# paths on the command line stay relative to where it was started
PYTHONPATH="$MODELS${PYTHONPATH:+:$PYTHONPATH}" exec "$PY" -m navmodels.recipe --feeder "$FEEDER" "$@"
