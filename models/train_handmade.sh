#!/usr/bin/env bash
# The hand-made model that was the flight model until 2026-12-24 (git show 921ef12:models/flight/):
# dataset (sim-feeder), a chain of seven warm restarts picked one after another on the held-out
# set, export, evaluation. Kept to reproduce the figures measured with it (models/README.md);
# it writes into handmade/, not flight/ (models/train_all.sh makes today's flight model).
# Runs for about six hours on 2 cores; logs in runs/*.log. Re-running skips finished stages.
set -euo pipefail
cd "$(dirname "$0")"
PY=.venv/bin/python
FEEDER=../target/release/sim-feeder
if [ ! -x "$PY" ]; then python3 -m venv .venv && .venv/bin/pip install -r requirements.txt; fi
(cd .. && cargo build --release -p sim-feeder)
[ -f data/train/manifest.json ] || $FEEDER --quiet dataset --out data/train --singles 10000 --sequences 300 --sequence-length 40 --seed 1
[ -f data/eval/manifest.json ]  || $FEEDER --quiet dataset --out data/eval  --singles 1000  --sequences 60  --sequence-length 40 --seed 1001
# sequences for the flight LSTM that the frame model never sees (seed 3)
[ -f data/lstm/manifest.json ]  || $FEEDER --quiet dataset --out data/lstm  --singles 0     --sequences 400 --sequence-length 40 --seed 3
mkdir -p runs
stage() { # name, then the train arguments; DATA=folder trains on another dataset than data/train
  local name=$1; shift
  [ -f "runs/$name/train.json" ] || $PY -m navmodels.train "$@" --data "${DATA:-data/train}" --eval data/eval --out "runs/$name" 2>&1 | tee "runs/$name.log"
}
stage rgb       frame --modality rgb   --epochs "${RGB_EPOCHS:-24}"
# the committed fused run stopped after epoch 17 of its 24-epoch cosine schedule (see README)
stage fused     frame --modality fused --epochs "${FUSED_EPOCHS:-24}" --stop-after "${FUSED_STOP:-17}" --lr 1e-3 --init runs/rgb
# then a warm restart of the whole fused model: a fresh 28-epoch cosine schedule from its weights
stage fused2    frame --modality fused --epochs 28 --lr 5e-4 --seed 2 --resume runs/fused
# then three more with rotation weighted 3x, 10x and 20x (beta), on as many threads as they were
# run (thread count changes torch's summation order, so it is part of reproducing the weights)
stage fused3_b3 frame --modality fused --epochs 20 --lr 5e-4 --seed 3 --beta 3 --threads 1 --resume runs/fused2
stage fused4_b10 frame --modality fused --epochs 14 --lr 5e-4 --seed 4 --beta 10 --threads 1 --resume runs/fused3_b3
stage fused5_b20 frame --modality fused --epochs 10 --lr 5e-4 --seed 5 --beta 20 --threads 2 --resume runs/fused4_b10
# then two with turned cameras (navmodels/augment.py): rolls up to +-20 deg, pan and tilt up to +-1.5 deg
stage fused6_r20 frame --modality fused --epochs 18 --lr 5e-4 --seed 6 --beta 20 --threads 1 --roll-deg 20 --tilt-deg 1.5 --resume runs/fused5_b20
stage fused7_r20 frame --modality fused --epochs 10 --lr 3e-4 --seed 7 --beta 20 --threads 2 --roll-deg 20 --tilt-deg 1.5 --resume runs/fused6_r20
stage rgb_lstm  lstm  --frame runs/rgb
# the flight LSTM learns on the seed-3 sequences (and one turned copy of each), whose per-frame
# errors are those of new data; on the training frames the frame model is nearly exact
DATA=data/lstm stage fused7_r20_lstm_s3 lstm --frame runs/fused7_r20 --feature-noise 0.02 --threads 2 --turn-copies 1 --roll-deg 20 --tilt-deg 1.5 --epochs 25
# the target mesh for the node's refinement (DESIGN section 6): copied into handmade/, listed in [target]
$FEEDER --quiet target-model --out runs/target.ply --force
$PY -m navmodels.export --frame runs/fused7_r20 --recurrent runs/fused7_r20_lstm_s3 --target-ply runs/target.ply --out handmade
$PY -m navmodels.evaluate --flight handmade --eval data/eval --ablation-rgb runs/rgb runs/rgb_lstm --ablation-cnn runs/fused7_r20
