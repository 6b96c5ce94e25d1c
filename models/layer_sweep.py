"""Layer choices for tract: candidate RGB backbones with random weights, each exported to ONNX
and timed through tract (as nav-node loads it) and onnxruntime, one thread, same core.

  models/.venv/bin/python models/layer_sweep.py [--core 0] [--runs 300] [--repeats 3] [--out DIR]

Needs torch (the export) and the tract timer:
  cargo build --release -p nav-pipeline --example onnx_time
Prints, per candidate, parameters, MFLOP, p50 in each runtime (best of --repeats runs of --runs
frames, the machines being noisy) and the ratio tract / onnxruntime. Random weights: the time of
these graphs does not depend on their values. Input: the 2x2-pooled RGB image the node feeds.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch
from torch import nn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from navmodels.export import RgbPooled, count_flops  # noqa: E402
from navmodels.net import RGBBackbone  # noqa: E402
from side_by_side import ort_times  # noqa: E402

SHAPE = (1, 3, 140, 202)


def cbr(ci, co, k, s, p, groups=1):
    return [nn.Conv2d(ci, co, k, s, p, groups=groups), nn.ReLU()]


def head(layers, flat):
    return nn.Sequential(*layers, nn.Flatten(), nn.Linear(flat, 192), nn.ReLU())


def candidates():
    return {
        "v1: 5x5/2 16, 3x3/2 32-64-96-128": RgbPooled(RGBBackbone(arch="v1")),
        "p4: 4x4/4 patch stem 32, 3x3/2 64-128-160": RgbPooled(RGBBackbone(arch="p4")),
        "patch: 4x4/4 48, 2x2/2 96-160-256 (no overlap)": head(
            [*cbr(3, 48, 4, 4, 0), *cbr(48, 96, 2, 2, 0), *cbr(96, 160, 2, 2, 0), *cbr(160, 256, 2, 2, 0),
             *cbr(256, 48, 1, 1, 0)], 48 * 4 * 6),
        "mobile: 4x4/4 32, depthwise 3x3/2 + 1x1 64-128-256": head(
            [*cbr(3, 32, 4, 4, 0), nn.Conv2d(32, 32, 3, 2, 1, groups=32), *cbr(32, 64, 1, 1, 0),
             nn.Conv2d(64, 64, 3, 2, 1, groups=64), *cbr(64, 128, 1, 1, 0),
             nn.Conv2d(128, 128, 3, 2, 1, groups=128), *cbr(128, 256, 1, 1, 0), *cbr(256, 32, 1, 1, 0)], 32 * 35),
        "p2: 2x2/2 32, 2x2/2 64, 3x3/2 96-128-160": head(
            [*cbr(3, 32, 2, 2, 0), *cbr(32, 64, 2, 2, 0), *cbr(64, 96, 3, 2, 1), *cbr(96, 128, 3, 2, 1),
             *cbr(128, 160, 3, 2, 1), *cbr(160, 32, 1, 1, 0)], 32 * 35),
    }


def zeros(sess):
    return {sess.get_inputs()[0].name: np.zeros(SHAPE, np.float32)}


def ort_p50(path, runs):
    return float(np.median(ort_times(path, zeros, runs, warmup=20)))


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--core", type=int, default=0)
    p.add_argument("--runs", type=int, default=300)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--timer", default=os.path.join(root, "target", "release", "examples", "onnx_time"))
    p.add_argument("--out", help="keep the ONNX files here (default: a temporary folder)")
    a = p.parse_args()
    if not os.access(a.timer, os.X_OK):
        sys.exit(f"layer_sweep: {a.timer} not found: cargo build --release -p nav-pipeline --example onnx_time")
    os.sched_setaffinity(0, {a.core})  # the timer inherits it
    torch.manual_seed(0)
    torch.set_num_threads(1)
    out = a.out or tempfile.mkdtemp(prefix="layer_sweep_")
    os.makedirs(out, exist_ok=True)
    print(f"| candidate | parameters | MFLOP | onnxruntime p50 µs | tract p50 µs | tract / onnxruntime |")
    print(f"|---|---|---|---|---|---|")
    for i, (name, m) in enumerate(candidates().items()):
        m.eval()
        x = torch.zeros(SHAPE)
        path = os.path.join(out, f"candidate{i}.onnx")
        torch.onnx.export(m, x, path, opset_version=17, input_names=["rgb"], output_names=["f"], dynamo=False)
        flops = count_flops(m, x)
        o, t = [], []
        for _ in range(a.repeats):
            o.append(ort_p50(path, a.runs))
            r = subprocess.run([a.timer, path, ",".join(map(str, SHAPE)), str(a.runs)], check=True,
                               capture_output=True, text=True)
            t.append(json.loads(r.stdout)["p50_us"])
        params = sum(q.numel() for q in m.parameters())
        print(f"| {name} | {params} | {flops / 1e6:.1f} | {min(o):.0f} | {min(t):.0f} | {min(t) / min(o):.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
