#!/usr/bin/env bash
# From nothing to models/flight/: the `full` recipe on the built-in mock-up (models/train.sh,
# models/targets/mockup/dataset.toml; datasets, one training schedule fixed in advance, export,
# evaluation on a held-out and an untouched set) into models/mockup/, whose weights, golden vectors
# and target the flight folder holds under the name "flight" (models/README.md, "The flight model").
# About 2.7 h on 2 cores; re-running skips finished stages (and continues a stopped one).
#
#   models/train_all.sh                                   # datasets and runs under models/data, models/runs
#   nohup models/train_all.sh > models/runs/train_all.log 2>&1 &
set -euo pipefail
MODELS="$(cd "$(dirname "$0")" && pwd)"
"$MODELS/train.sh" --dataset-config "$MODELS/targets/mockup/dataset.toml" --profile full --out "$MODELS/mockup" "$@"
"$MODELS/.venv/bin/python" - "$MODELS/mockup" "$MODELS/flight" <<'PY'
import os, shutil, sys
src, dst = sys.argv[1], sys.argv[2]
os.makedirs(dst, exist_ok=True)
# every file of the folder but the two that say which model it is (the flight configs are deploy's)
for f in sorted(os.listdir(src)):
    if f not in ("manifest.toml", "nav-node.toml"):
        shutil.copyfile(os.path.join(src, f), os.path.join(dst, f))
lines = open(os.path.join(src, "manifest.toml")).read().split("\n")
at = next(i for i, l in enumerate(lines) if l.startswith("name = "))
lines[at:at + 1] = [
    "# The full recipe's model for the mock-up (the same files as models/mockup; models/README.md,",
    "# \"The flight model\"). Until 2026-12-24 this folder held the hand-made model of models/train_handmade.sh.",
    'name = "flight"',
]
open(os.path.join(dst, "manifest.toml"), "w").write("\n".join(lines))
print(f"train_all: {dst} holds {src}'s model as \"flight\"")
PY
