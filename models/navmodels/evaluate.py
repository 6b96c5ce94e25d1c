"""Evaluation of exported networks with onnxruntime, frame by frame as the node runs them, and
the CaDNET ablation; writes flight/manifest.toml and flight/evaluation.json.

  python -m navmodels.evaluate --flight flight --eval data/eval \
      --ablation-rgb runs/rgb runs/rgb_lstm --ablation-cnn runs/fused

Held-out sequences (new seeds, both backgrounds, the whole envelope): each sequence starts from
a zero LSTM state; scores are over all frames after the first 5 of each sequence; R is
projected to SO(3) before scoring (the node's gate does the same).

`--untouched DIR` scores the same way on a second held-out set on which nothing was chosen
(navmodels.recipe): [evaluation.untouched] in the manifest, "untouched" in evaluation.json.
"""

import argparse
import csv
import json
import os
import tempfile
import time

import numpy as np

from . import geometry
from .export import export_set, load_frame, provenance, session, write_manifest

SKIP = 5


def sequences(eval_root):
    root = os.path.join(eval_root, "sequences")
    for name in sorted(os.listdir(root)):
        d = os.path.join(root, name)
        with open(os.path.join(d, "labels.csv")) as f:
            rows = list(csv.DictReader(f))
        yield name, d, rows


def truth12(row):
    return [float(row[k]) for k in ["r11", "r21", "r31", "r12", "r22", "r32", "r13", "r23", "r33", "x", "y", "z"]]


def run_pipeline(folder, eval_root):
    """Per-frame estimates of every eval sequence through the ONNX files in `folder`."""
    s_rgb = session(os.path.join(folder, "rgb.onnx"))
    s_depth = session(os.path.join(folder, "depth.onnx")) if os.path.exists(os.path.join(folder, "depth.onnx")) else None
    rec_path = os.path.join(folder, "recurrent.onnx")
    s_rec = session(rec_path) if os.path.exists(rec_path) else None
    s_head = None if s_rec else session(os.path.join(folder, "frame_head.onnx"))
    hidden = s_rec.get_inputs()[1].shape[2] if s_rec else 0
    est, true, per_seq = [], [], []
    for name, d, rows in sequences(eval_root):
        h = np.zeros((1, 1, hidden), np.float32)
        c = np.zeros((1, 1, hidden), np.float32)
        seq_est = []
        for k, row in enumerate(rows):
            rgb, depth = load_frame(d, row)
            (f,) = s_rgb.run(None, {"rgb": rgb})
            if s_depth:
                (fd,) = s_depth.run(None, {"depth": depth})
                f = np.concatenate([f, fd], axis=1)
            if s_rec:
                pose, h, c = s_rec.run(None, {"features": f, "h": h, "c": c})
            else:
                (pose,) = s_head.run(None, {"features": f})
            if k >= SKIP:
                est.append(pose[0])
                true.append(truth12(row))
                seq_est.append(pose[0])
        per_seq.append((name, rows[0]["scenario"], rows[0]["background"], len(seq_est)))
    return np.array(est), np.array(true), per_seq


def by_group(est, true, per_seq, key):
    out, i = {}, 0
    groups = {}
    for name, scenario, background, n in per_seq:
        k = scenario if key == "scenario" else background
        groups.setdefault(k, []).extend(range(i, i + n))
        i += n
    for k, idx in sorted(groups.items()):
        m = geometry.summary(est[idx], true[idx])
        out[k] = {x: m[x] for x in ("frames", "e_q_mean_deg", "e_t_mean", "speed_score", "rmse_m")}
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--flight", required=True)
    p.add_argument("--eval", required=True)
    p.add_argument("--ablation-rgb", nargs=2, metavar=("FRAME_RUN", "LSTM_RUN"))
    p.add_argument("--ablation-cnn", metavar="FRAME_RUN")
    p.add_argument("--untouched", metavar="DIR", help="a second held-out dataset, scored like --eval")
    a = p.parse_args()
    t0 = time.time()
    est, true, per_seq = run_pipeline(a.flight, a.eval)
    flight = geometry.summary(est, true)
    results = {"flight": flight, "by_scenario": by_group(est, true, per_seq, "scenario"),
               "by_background": by_group(est, true, per_seq, "background"), "ablation": {}}
    with tempfile.TemporaryDirectory() as tmp:
        if a.ablation_rgb:
            d = os.path.join(tmp, "rgb_lstm")
            export_set(a.ablation_rgb[0], a.ablation_rgb[1], d)
            results["ablation"]["rgb_cnn_lstm"] = geometry.summary(*run_pipeline(d, a.eval)[:2])
        if a.ablation_cnn:
            d = os.path.join(tmp, "cnn")
            export_set(a.ablation_cnn, None, d)
            results["ablation"]["rgb_depth_cnn"] = geometry.summary(*run_pipeline(d, a.eval)[:2])
    results["ablation"]["full"] = flight
    if a.untouched:
        u_est, u_true, u_seq = run_pipeline(a.flight, a.untouched)
        results["untouched"] = {"flight": geometry.summary(u_est, u_true),
                                "by_scenario": by_group(u_est, u_true, u_seq, "scenario"),
                                "by_background": by_group(u_est, u_true, u_seq, "background")}
    with open(os.path.join(a.flight, "export.json")) as f:
        export = json.load(f)
    prov = provenance(a.flight, export)
    write_manifest(a.flight, export, results, prov)
    with open(os.path.join(a.flight, "evaluation.json"), "w") as f:
        json.dump(results, f, indent=1)
    print(json.dumps(results, indent=1))
    print(f"evaluated in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
