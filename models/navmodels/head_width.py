"""Does CaDNET's wide output (a 1024-value regression of which the first 12 are used) help?

  python -m navmodels.head_width --frame runs/fused --data data/train --eval data/eval

On the frozen backbones of a trained frame model, trains the per-frame head twice from the same
seed and schedule, once 12 wide and once 1024 wide, and compares the held-out errors.
"""

import argparse
import json
import time

import numpy as np
import torch

from . import geometry
from .data import Dataset
from .net import FrameHead
from .train import depth_input, load_frame_model, pose_loss, rgb_input


def features(model, ds, idx, batch=128):
    out = []
    with torch.no_grad():
        for s in range(0, len(idx), batch):
            b = idx[s : s + batch]
            out.append(model.features(rgb_input(ds.rgb[b]), depth_input(ds.depth[b])))
    return torch.cat(out)


def train_head(width, f_train, y_train, f_eval, y_eval, epochs, seed):
    torch.manual_seed(seed)
    head = FrameHead(f_train.shape[1], width=width)
    opt = torch.optim.AdamW(head.parameters(), lr=1e-3, weight_decay=1e-4)
    rng = np.random.default_rng(seed)
    n, bs = len(f_train), 64
    steps = epochs * (n // bs)
    step = 0
    for _ in range(epochs):
        perm = rng.permutation(n)
        for s in range(n // bs):
            b = perm[s * bs : (s + 1) * bs]
            for g in opt.param_groups:
                g["lr"] = 1e-3 * 0.5 * (1 + np.cos(np.pi * step / steps))
            loss = pose_loss(head(f_train[b]), y_train[b], 1.0, 0.1)
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
    with torch.no_grad():
        pred = head(f_eval).numpy()
    m = geometry.summary(pred, y_eval.numpy())
    return {k: m[k] for k in ("e_q_mean_deg", "e_t_mean", "speed_score", "rmse_m")}, sum(p.numel() for p in head.parameters())


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frame", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--eval", required=True)
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
    torch.set_num_threads(2)
    t0 = time.time()
    model = load_frame_model(a.frame)
    train, ev = Dataset(a.data), Dataset(a.eval)
    ti = np.arange(len(train))
    ei = np.arange(len(ev))
    f_train, f_eval = features(model, train, ti), features(model, ev, ei)
    y_train, y_eval = torch.from_numpy(train.pose[ti]), torch.from_numpy(ev.pose[ei])
    results = {}
    for width in (12, 1024):
        m, params = train_head(width, f_train, y_train, f_eval, y_eval, a.epochs, a.seed)
        results[width] = dict(m, parameters=params)
        print(json.dumps({"width": width, **results[width]}), flush=True)
    print(f"head width comparison done in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
